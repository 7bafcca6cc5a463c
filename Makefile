# demfem — the README's two set-up commands are `make demo` (the main job) and `make test`.
# Both build once in release. `make test` runs the lint, every default Rust test and the FMPy
# tests; slow validation cases are `#[ignore]`d and run with `make validate`.

VENV := .venv
PY := $(VENV)/bin/python
CARGO ?= cargo
SCENE ?= examples/scenes/wall.toml

.PHONY: demo test lint rust-test python-test validate bench bench-lammps lammps venv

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

# Criterion kernel benches, the 1e3–1e6 scaling bench and the LAMMPS comparison
# (docs/performance.md). `make bench-lammps` runs only the comparison.
bench: lammps
	$(CARGO) build --release
	./target/release/demfem bench --threads 1
	./target/release/demfem bench --threads 2
	$(CARGO) bench --bench kernels
	$(CARGO) bench --bench scaling
	$(CARGO) bench --bench contact_kernel
	examples/bench/lammps_compare.sh

bench-lammps: lammps
	examples/bench/lammps_compare.sh

# LAMMPS (Debian package, with Open MPI for the two-rank run) for the comparison.
lammps:
	@command -v lmp >/dev/null || { \
		if [ "$$(id -u)" = 0 ]; then apt-get install -y lammps; else sudo apt-get install -y lammps; fi; }

venv: $(VENV)/.done
$(VENV)/.done: tests/python/requirements.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r tests/python/requirements.txt
	touch $@
