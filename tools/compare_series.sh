#!/usr/bin/env bash
# Runs the wall, tunnel and dam scenes with a demfem binary and compares each series.csv byte for
# byte against a baseline folder holding <case>/series.csv (the restructure's bit-identical check).
#
#   tools/compare_series.sh BINARY BASELINE_DIR [OUT_DIR]
#
# With BASELINE_DIR missing it is created from BINARY (record a baseline). Single-threaded force
# loops (--threads 1) so the comparison does not depend on the machine's core count.
set -euo pipefail
bin=${1:?usage: compare_series.sh BINARY BASELINE_DIR [OUT_DIR]}
base=${2:?usage: compare_series.sh BINARY BASELINE_DIR [OUT_DIR]}
out=${3:-$(mktemp -d)}
mkdir -p "$out"
root=$(cd "$(dirname "$0")/.." && pwd)
record=0
[ -d "$base" ] || { record=1; mkdir -p "$base"; }
status=0
for case in wall tunnel dam; do
    dir=$out/$case
    [ $record = 1 ] && dir=$base/$case
    "$bin" run "$root/examples/scenes/$case.toml" --out "$dir" --quiet --threads 1 >"$dir.log" 2>&1 || {
        echo "$case: run failed (exit $?), see $dir.log"; status=1; continue; }
    if [ $record = 1 ]; then
        echo "$case: recorded $(wc -l <"$dir/series.csv") rows"
    elif cmp -s "$base/$case/series.csv" "$dir/series.csv"; then
        echo "$case: identical ($(wc -l <"$dir/series.csv") rows)"
    else
        echo "$case: DIFFERENT"; cmp "$base/$case/series.csv" "$dir/series.csv" | head -1 || true
        status=1
    fi
done
exit $status
