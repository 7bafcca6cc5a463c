# demfem — the README's two set-up commands are `make demo` (the main job) and `make test`.
# Both build once in release. `make test` runs the lint, every default Rust test and the FMPy
# tests; slow validation cases are `#[ignore]`d and run with `make validate`.

VENV := .venv
PY := $(VENV)/bin/python
CARGO ?= cargo
SCENE ?= examples/scenes/wall.toml

.PHONY: demo test lint rust-test python-test validate bench venv study sweep figures cases-fmu

# Main job: package the default scene as an FMU, drive it with FMPy through a blast pressure
# history, print the damage and fragment metrics and save a plot (out/fmpy_blast/).
demo: venv
	$(CARGO) build --release
	$(PY) examples/fmpy_blast.py $(SCENE)

test: lint rust-test python-test

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --release --all-targets -- -D warnings

rust-test:
	$(CARGO) build --release
	$(CARGO) test --release

python-test: venv
	$(CARGO) build --release
	$(PY) -m pytest tests/python -q

validate:
	$(CARGO) test --release -- --ignored --nocapture

bench:
	$(CARGO) build --release
	./target/release/demfem bench --threads 1
	./target/release/demfem bench --threads 2

# Work–precision study (docs/accuracy.md, docs/figures/wp_*.png), ≈ 15 min on one core.
study: venv
	$(CARGO) build --release
	$(PY) examples/study/work_precision.py --plots

# The dam-safety chain over a grid of charges on Dask, on 1 then 2 workers (speed-up).
sweep: venv
	$(CARGO) build --release
	$(PY) examples/sweep.py --masses 0.25,0.5,1.0,2.0 --positions "0.6,0.72;0.3,0.72" --stop 2e-2 --compare-workers 1,2

# The paper's three cases (wall, tunnel, dam) run with the CLI into out/cases/<case>, then
# docs/figures/<case>_frames.png and <case>_metrics.png from their output.
CASES ?= wall tunnel dam
figures: venv
	$(CARGO) build --release
	for c in $(CASES); do ./target/release/demfem run examples/scenes/$$c.toml --out out/cases/$$c --quiet || exit 1; done
	$(PY) examples/figures.py out/cases docs/figures $(CASES)

# The full-length FMU-vs-CLI runs of the tunnel and dam (the default python-test runs short copies).
cases-fmu: venv
	$(CARGO) build --release
	$(PY) -m pytest tests/python/test_cases.py -q -s -m slow

venv: $(VENV)/.done
$(VENV)/.done: tests/python/requirements.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r tests/python/requirements.txt
	touch $@
