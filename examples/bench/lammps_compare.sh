#!/usr/bin/env bash
# demfem against LAMMPS on the granular fcc benchmark of issue 7, one run, both codes on one
# thread and on two: examples/bench/in.granular_fcc (LAMMPS) and
# examples/scenes/bench/granular_fcc.toml (demfem), 32000 spheres, 192000 contacts, 1000 steps.
#
#   examples/bench/lammps_compare.sh [REPEATS]      (default 3; `make lammps` installs LAMMPS)
#
# Each configuration runs REPEATS times, the codes interleaved, and the median is kept.
# Times: the loop's wall time as each code reports it (LAMMPS "Loop time", demfem "wall time"
# of its time loop; set-up excluded in both), and for one thread also the CPU time of the
# whole process minus that of a 0-step run (robust when other jobs share the machine). Two
# threads: LAMMPS has no OpenMP package in Debian's build, so it runs as 2 MPI ranks; demfem
# with --threads 2 (rayon). Prints the speed ratios demfem/LAMMPS and the contact counts.
set -euo pipefail
cd "$(dirname "$0")/../.."
REPEATS=${1:-3}
LMP=${LMP:-lmp}
DEMFEM=./target/release/demfem
IN=examples/bench/in.granular_fcc
SCENE=examples/scenes/bench/granular_fcc.toml
command -v "$LMP" >/dev/null || { echo "error: $LMP not found: run 'make lammps' (apt-get install -y lammps)" >&2; exit 2; }
cargo build --release -q
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
sed 's/^run 1000/run 0/' "$IN" > "$WORK/in0"
sed 's/end_time = 1.0e-3/end_time = 1.0e-6/; s/output_interval = 1.0e-3/output_interval = 1.0e-6/' "$SCENE" > "$WORK/zero.toml"

# CPU seconds (user + sys) of a command and its children (getrusage), its output to a file.
cpu() { # cpu OUTFILE CMD... -> prints CPU seconds of CMD, its stdout in OUTFILE
  local out=$1; shift
  python3 - "$out" "$@" <<'PY'
import os, resource, subprocess, sys
out = open(sys.argv[1], "w")
subprocess.run(sys.argv[2:], stdout=out, stderr=subprocess.STDOUT, check=True)
r = resource.getrusage(resource.RUSAGE_CHILDREN)
print(f"{r.ru_utime + r.ru_stime:.3f}")
PY
}
lmp_run() { # lmp_run THREADS INPUT OUT -> CPU s
  if [ "$1" = 1 ]; then
    OMP_NUM_THREADS=1 cpu "$3" "$LMP" -in "$2" -log none -echo none
  else
    OMP_NUM_THREADS=1 cpu "$3" mpirun --allow-run-as-root --oversubscribe -np "$1" "$LMP" -in "$2" -log none -echo none
  fi
}
dem_run() { # dem_run THREADS SCENE OUT -> CPU s
  cpu "$3" "$DEMFEM" run "$2" --threads "$1" --quiet --out "$WORK/out"
}
median() { sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }

echo "load average: $(cut -d' ' -f1-3 /proc/loadavg) on $(nproc) cores"
for t in 1 2; do
  : > "$WORK/lw$t"; : > "$WORK/dw$t"; : > "$WORK/lc$t"; : > "$WORK/dc$t"
  for r in $(seq "$REPEATS"); do
    c=$(lmp_run $t "$IN" "$WORK/lmp.txt")
    grep -m1 "^Loop time" "$WORK/lmp.txt" | awk '{print $4}' >> "$WORK/lw$t"
    echo "$c" >> "$WORK/lc$t"
    c=$(dem_run $t "$SCENE" "$WORK/dem.txt")
    awk '/^wall time/ {print $3}' "$WORK/dem.txt" >> "$WORK/dw$t"
    echo "$c" >> "$WORK/dc$t"
  done
  if [ $t = 1 ]; then
    l0=$(lmp_run 1 "$WORK/in0" "$WORK/lmp0.txt"); d0=$(dem_run 1 "$WORK/zero.toml" "$WORK/dem0.txt")
    LC=$(median < "$WORK/lc1"); DC=$(median < "$WORK/dc1")
    LCPU=$(awk -v a="$LC" -v b="$l0" 'BEGIN {print a - b}')
    DCPU=$(awk -v a="$DC" -v b="$d0" 'BEGIN {print a - b}')
  fi
done
# Contacts: LAMMPS sums contact/atom (each contact counted by both spheres).
LCONT=$(awk '$1 == 1000 {print $4 / 2}' "$WORK/lmp.txt")
DCONT=$(awk '/^contacts/ {print $2}' "$WORK/dem.txt")
LW1=$(median < "$WORK/lw1"); DW1=$(median < "$WORK/dw1")
LW2=$(median < "$WORK/lw2"); DW2=$(median < "$WORK/dw2")
r() { awk -v a="$1" -v b="$2" 'BEGIN {printf "%.3f", a / b}'; }
printf '\n%-34s %12s %12s %16s\n' "1000 steps, 32000 spheres" "LAMMPS" "demfem" "demfem/LAMMPS"
printf '%-34s %12s %12s %16s\n' "contacts at the end" "$LCONT" "$DCONT" ""
printf '%-34s %12s %12s %16s\n' "1 thread, loop wall time (s)" "$LW1" "$DW1" "speed $(r "$LW1" "$DW1")"
printf '%-34s %12.3f %12.3f %16s\n' "1 thread, loop CPU time (s)" "$LCPU" "$DCPU" "speed $(r "$LCPU" "$DCPU")"
printf '%-34s %12s %12s %16s\n' "2 threads, loop wall time (s)" "$LW2" "$DW2" "speed $(r "$LW2" "$DW2")"
printf '%-34s %12s %12s\n' "speed-up 2 threads / 1 (wall)" "$(r "$LW1" "$LW2")" "$(r "$DW1" "$DW2")"
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
