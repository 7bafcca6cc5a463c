# demfem — the README's two set-up commands are `make demo` (the main job) and `make test`.
# Both build once in release. `make test` runs the lint, every default Rust test and the FMPy
# tests; slow validation cases are `#[ignore]`d and run with `make validate`.

VENV := .venv
PY := $(VENV)/bin/python
CARGO ?= cargo
SCENE ?= examples/scenes/wall.toml

.PHONY: readme-numbers demo test lint rust-test python-test importers fmi-sim fmusim linux-2.17 aarch64-linux x86_64-windows validate oracles bench bench-lammps lammps venv study showcase sweep figures cases-fmu fuzz leak soak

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

python-test: venv linux-2.17
	$(CARGO) build --release
	$(PY) -m pytest tests/python -q

# The FMUs through fmi-sim and fmusim as well (tests/python/test_importers.py, markers fmi_sim
# and fmusim): not in `make test`, because both need system packages a bare machine lacks
# (libclang for fmi-sim's bindgen; libxml2, minizip and SUNDIALS for fmusim) and
# installing them needs root. A fresh fmi-sim build (201 crates) took 610 s user + 36 s system
# CPU, 18 min wall on the shared 2-core machine (`cargo install fmi-sim --version 0.7.0
# --locked`); fmusim a few seconds of CPU.
importers: venv fmi-sim fmusim
	$(CARGO) build --release
	FMI_SIM=$(FMI_SIM) FMUSIM=$(FMUSIM) $(PY) -m pytest tests/python/test_importers.py -q -m "fmi_sim or fmusim"

# fmusim, the Reference-FMUs' importer, compiled from that repository's last version of it
# against the distribution's libxml2, minizip and SUNDIALS (tools/build_fmusim.sh).
FMUSIM := $(CURDIR)/.tools/bin/fmusim
fmusim: $(FMUSIM)
$(FMUSIM):
	tools/build_fmusim.sh $(REFERENCE_FMUS_GIT)

# The x86_64-linux FMU binary for glibc >= 2.17 (`demfem package --platforms x86_64-linux`
# ships it): cargo-zigbuild with zig, both from PyPI into the venv; only the host's Rust std
# is needed. tests/python/test_importers.py checks its symbols and glibc versions.
linux-2.17: venv
	$(PY) -m pip install -q ziglang==0.17.0 cargo-zigbuild==0.24.0
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(CARGO) zigbuild --release --lib --target x86_64-unknown-linux-gnu.2.17

# The aarch64-linux binary (glibc >= 2.17), cross-built the same way with the target's Rust std
# (rustup); then `demfem package SCENE --platforms x86_64-linux,aarch64-linux`. Built and
# checked here (75 fmi3 exports, GLIBC_2.17 at most); not run (no aarch64 machine).
aarch64-linux: venv
	rustup target add aarch64-unknown-linux-gnu
	$(PY) -m pip install -q ziglang==0.17.0 cargo-zigbuild==0.24.0
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(CARGO) zigbuild --release --lib --target aarch64-unknown-linux-gnu.2.17

# The x86_64-windows binary (demfem.dll, MinGW ABI through zig), cross-built the same way; built
# and checked here (75 fmi3 exports, system DLLs and the UCRT only); not run (no Windows).
x86_64-windows: venv
	rustup target add x86_64-pc-windows-gnu
	$(PY) -m pip install -q ziglang==0.17.0 cargo-zigbuild==0.24.0
	PATH=$(CURDIR)/$(VENV)/bin:$$PATH $(CARGO) zigbuild --release --lib --target x86_64-pc-windows-gnu

# fmi-sim (the rust-fmi project's simulator), a second FMI 3.0 importer for tests/python/
# test_importers.py, installed into .tools/ (not on PATH). It is a test tool: its fmi-sys
# runs bindgen and so needs libclang, installed here when missing; demfem itself does not.
FMI_SIM_VERSION ?= 0.7.0
FMI_SIM := $(CURDIR)/.tools/bin/fmi-sim
fmi-sim: $(FMI_SIM)
$(FMI_SIM):
	@dpkg -s libclang-dev >/dev/null 2>&1 || { \
		if [ "$$(id -u)" = 0 ]; then apt-get update -qq && apt-get install -y -qq libclang-dev; \
		else sudo apt-get update -qq && sudo apt-get install -y -qq libclang-dev; fi; }
	$(CARGO) install fmi-sim --version $(FMI_SIM_VERSION) --locked --root $(CURDIR)/.tools --target-dir $(CURDIR)/target/tools

validate:
	$(CARGO) test --release -- --ignored --nocapture

# docs/oracles.md from the ORACLE lines the tests print: the default tests, merged into the
# existing table (rows of the ignored validation tests are kept from their last run).
# `make oracles ORACLE_ARGS=--include-ignored` re-measures everything (≈ `make validate`).
ORACLE_ARGS ?=
oracles:
	$(CARGO) build --release
	$(CARGO) test --release -- $(ORACLE_ARGS) --nocapture --test-threads 1 > target/oracles.log 2>&1; \
	  st=$$?; python3 tools/oracle_table.py --merge target/oracles.log -o docs/oracles.md; \
	  grep "^test result: FAILED\|^failures:$$\|panicked" target/oracles.log; exit $$st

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

# Work–precision study (docs/accuracy.md, docs/figures/wp_*.png), ≈ 15 min on one core.
study: venv
	$(CARGO) build --release
	$(PY) examples/study/work_precision.py --plots

# The showcase of the study (docs/accuracy.md "Showcase"): dam and longwall, adaptive against full
# DEM, one repeat per point; writes out/showcase/ and docs/figures/wp_{dam,longwall}*.png.
showcase: venv
	$(CARGO) build --release
	$(PY) examples/study/work_precision.py --problems dam,longwall --triggers rankine,tresca --jobs 2 --out out/showcase --plots

# The dam-safety chain over a grid of charges on Dask, on 1 then 2 workers (speed-up): the slab
# (examples/scenes/slab.toml, the cheapest scene) with charges of 0.1–1 kg TNT 0.6 m above its
# mid-span and quarter-span, 5 ms each (elastic → damage → breach).
SWEEP_SCENE ?= examples/scenes/slab.toml
SWEEP_MASSES ?= 0.1,0.3,0.5,1.0
SWEEP_POSITIONS ?= 0.6,0.72;0.3,0.72
SWEEP_STOP ?= 5e-3
sweep: venv
	$(CARGO) build --release
	$(PY) examples/sweep.py $(SWEEP_SCENE) --masses $(SWEEP_MASSES) --positions "$(SWEEP_POSITIONS)" --stop $(SWEEP_STOP) --compare-workers 1,2

# The README's script-measured tables (between <!-- readme-numbers:NAME --> markers), rewritten.
readme-numbers: venv
	$(CARGO) build --release
	$(PY) examples/readme_numbers.py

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

# Reliability (issue 8, docs/reliability.md); none of these is part of `make test`.
# `make fuzz`: every cargo-fuzz target for FUZZ_SECONDS each (nightly toolchain, cargo-fuzz;
# both installed when missing). New inputs go to fuzz/work/ (ignored), crashes to
# fuzz/artifacts/; fuzz/corpus/ (kept in the repo) is read, not written.
FUZZ_SECONDS ?= 300
FUZZ_TARGETS ?= scene gmsh state
fuzz:
	command -v cargo-fuzz >/dev/null || $(CARGO) install cargo-fuzz --locked
	rustup toolchain list | grep -q '^nightly' || rustup toolchain install nightly --profile minimal
	cd fuzz && for t in $(FUZZ_TARGETS); do \
	  mkdir -p work/$$t && \
	  $(CARGO) +nightly fuzz run $$t work/$$t corpus/$$t regressions/$$t -- \
	    -max_total_time=$(FUZZ_SECONDS) -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
	    -print_final_stats=1 || exit 1; \
	done

# `make leak`: LEAK_CYCLES instantiate/initialize/step/state/free cycles of the FMU of
# LEAK_SCENE in one process under valgrind; fails on any definitely or indirectly lost block.
LEAK_CYCLES ?= 1000
LEAK_SCENE ?= examples/scenes/verify/bar_wave.toml
leak:
	$(CARGO) build --release
	command -v valgrind >/dev/null || (apt-get update -qq && apt-get install -y -qq valgrind)
	rm -rf target/leak && mkdir -p target/leak/fmu
	./target/release/demfem package $(LEAK_SCENE) -o target/leak/leak.fmu
	cd target/leak/fmu && python3 -m zipfile -e ../leak.fmu .
	cc -O2 -g -Wall -Wextra -o target/leak/fmu_cycles tests/leak/fmu_cycles.c -ldl
	valgrind --leak-check=full --show-leak-kinds=definite,indirect \
	  --errors-for-leak-kinds=definite,indirect --error-exitcode=9 \
	  target/leak/fmu_cycles target/leak/fmu $(LEAK_CYCLES) 5 2e-6 1e6 100

# `make soak`: ~10⁶ subcycles of tests/scenes/soak/elastic_soak.toml with the CLI (energy drift,
# RSS), then the same through one FMU instance (19000 steps of 10 µs, RSS and balance printed).
soak:
	$(CARGO) build --release
	python3 tests/soak/soak.py
	rm -rf target/soak && mkdir -p target/soak/fmu
	./target/release/demfem package tests/scenes/soak/elastic_soak.toml -o target/soak/soak.fmu
	cd target/soak/fmu && python3 -m zipfile -e ../soak.fmu .
	cc -O2 -Wall -Wextra -o target/soak/fmu_cycles tests/leak/fmu_cycles.c -ldl
	target/soak/fmu_cycles target/soak/fmu 1 19000 1e-5 1e5 1900
