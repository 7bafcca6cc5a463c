#!/usr/bin/env bash
# Instruction counts per subcycle, FMU vs CLI, from callgrind (independent of the machine's
# load, unlike CPU or wall time): runs benches/fmu_overhead.rs once per scene and per
# subcycles-per-step under valgrind --tool=callgrind, then takes the inclusive counts of its
# cli() minus two build_only() (run's own and the CPU-time correction) and of fmu() minus one.
#   tools/fmu_overhead_callgrind.sh [SCENE.toml ...]   (default: box_pulse, lattice_wave)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo bench --bench fmu_overhead --no-run 2>/dev/null
bin=$(ls -t target/release/deps/fmu_overhead-* | grep -v '\.d$' | head -1)
scenes=("$@")
[ ${#scenes[@]} -gt 0 ] || scenes=(examples/scenes/verify/box_pulse.toml examples/scenes/verify/lattice_wave.toml)
work=$(mktemp -d)
echo "| scene | subcycles/step | CLI instructions/subcycle | FMU instructions/subcycle | FMU/CLI |"
echo "|---|---|---|---|---|"
for s in "${scenes[@]}"; do
  for n in 1 10 100; do
    out="$work/cg.out"
    DEMFEM_BENCH_SERIAL=1 RAYON_NUM_THREADS=1 DEMFEM_BENCH_N=$n DEMFEM_BENCH_REPEATS=1 DEMFEM_BENCH_SUBCYCLES=${SUBCYCLES:-300} \
      valgrind --tool=callgrind --callgrind-out-file="$out" "$bin" "$s" > "$work/table" 2>/dev/null
    callgrind_annotate --inclusive=yes --threshold=100 "$out" 2>/dev/null > "$work/ann"
    incl() { grep -E "fmu_overhead::$1 " "$work/ann" | head -1 | awk '{gsub(",","",$1); print $1}'; }
    b=$(incl build_only); c=$(incl cli); f=$(incl fmu)
    k=$(python3 -c "print(max(3, ${SUBCYCLES:-300} // $n) * $n)")
    python3 - "$s" "$n" "$b" "$c" "$f" "$k" <<'PY'
import sys, pathlib
s, n, b, c, f, k = sys.argv[1], int(sys.argv[2]), *map(int, sys.argv[3:6]), int(sys.argv[6])
# cli() holds run() (one build inside) and one more build (its CPU-time correction).
cli, fmu = (c - 2 * b) / k, (f - b) / k
print(f"| {pathlib.Path(s).stem} | {n} | {cli:,.0f} | {fmu:,.0f} | {fmu / cli:.4f} |")
PY
  done
done
rm -rf "$work"
