#!/usr/bin/env bash
# Issue 14 item 1: the adaptive scenes on one core, this tree against commit 4c23a94 (before the
# local conversion bookkeeping), both built and run by this script, side by side.
# Usage: tools/bench_conversion.sh [scene ...]   (default: tunnel wall dam)
# Prints per scene: wall time and conversion stage time of both, the ratio old/new, and the final
# summary metrics of both (converted fraction, damage, energy balance).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
base=4c23a94
old="${BENCH_OLD_DIR:-/tmp/demfem-bench-$base}"
out="${BENCH_OUT:-/tmp/demfem-bench-out}"
scenes=("$@")
[ ${#scenes[@]} -eq 0 ] && scenes=(tunnel wall dam)
if [ ! -d "$old" ]; then
  git -C "$here" worktree add --detach "$old" "$base"
fi
# Each tree with its own target directory.
(cd "$old" && nice cargo build --release --quiet)
(cd "$here" && nice cargo build --release --quiet)
mkdir -p "$out"
summary() { # summary file, series.csv -> the summary lines and final metrics that matter
  grep -E "wall time|substeps|stage times|energy balance|centroid" "$1" || true
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) h[i] = $i; next } { for (i = 1; i <= NF; i++) v[i] = $i }
    END { for (i = 1; i <= length(h); i++) if (h[i] ~ /^(damage\.|fragments\.ejectedMass|energy\.balanceError)/) printf "%s=%s ", h[i], v[i]; print "" }' "$2"
}
for s in "${scenes[@]}"; do
  scene="$here/examples/scenes/$s.toml"
  for tag in old new; do
    bin="$old/target/release/demfem"; [ "$tag" = new ] && bin="$here/target/release/demfem"
    "$bin" run "$scene" --threads 1 --quiet --out "$out/$s-$tag" > "$out/$s-$tag.txt" 2>&1
  done
  t_old=$(awk '/wall time/ {print $3}' "$out/$s-old.txt")
  t_new=$(awk '/wall time/ {print $3}' "$out/$s-new.txt")
  echo "== $s: old $t_old s, new $t_new s, old/new $(awk -v a="$t_old" -v b="$t_new" 'BEGIN {printf "%.2f", a / b}')"
  echo "-- old ($base)"; summary "$out/$s-old.txt" "$out/$s-old/series.csv"
  echo "-- new ($(git -C "$here" rev-parse --short HEAD))"; summary "$out/$s-new.txt" "$out/$s-new/series.csv"
done
