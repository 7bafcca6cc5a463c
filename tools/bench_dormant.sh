#!/usr/bin/env bash
# Cost of an adaptive body that never converts, against the same body as plain FEM
# (issue 14 item 2): CPU time (user + system) and peak RSS (`/usr/bin/time -v`) of `demfem run` on
#   - bar: a steel-like strip 1 m × 0.01 m, 400 × 4 cells, particle radius h/2 = 1.25 mm,
#     strengths 1e12 Pa (never converts), a cos-bell end load, 1 ms (~5 transits);
#   - dam: examples/scenes/dam.toml with its `discrete_region` removed and the Tresca strength
#     raised to 1e12 Pa (never converts), against the same scene with method = "fem".
# Each pair runs side by side (fem, adaptive, fem, adaptive, … REPEAT times; the minimum
# CPU time and the largest RSS are kept), one thread (`--threads 1`), in a scratch folder.
# Usage: tools/bench_dormant.sh [DEMFEM] [REPEAT]   (default target/release/demfem, 3)
set -euo pipefail
BIN=${1:-target/release/demfem}
REPEAT=${2:-3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
TMP=$(mktemp -d /tmp/bench_dormant.XXXXXX)
# KEEP=1 keeps the scenes and outputs (printed folder).
if [ -n "${KEEP:-}" ]; then echo "scratch: $TMP"; else trap 'rm -rf "$TMP"' EXIT; fi

bar() { # method
    local extra=""
    [ "$1" = adaptive ] && extra="particle_radius = 0.00125"
    cat <<EOF
[scene]
name = "bar_$1"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = 1.0e-3
output_interval = 1.0e-5
vtk_interval = 0.0

[[material]]
name = "concrete"
density = 2400.0
young = 30e9
poisson = 0.2
tresca_strength = 1e12
tensile_strength = 1e12
shear_strength = 1e12

[[body]]
name = "bar"
material = "concrete"
method = "$1"
$extra
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [1.0, 0.01], cells = [400, 4] }

[[zone]]
name = "end"
body = "bar"
faces = { group = "left" }
history = { cos_bell = { peak = 10e6, width = 4.0e-5 } }

[[support]]
body = "bar"
faces = { group = "right" }

[[monitor]]
name = "mid"
point = [0.5, 0.0]
EOF
}

dam() { # method
    python3 - "$ROOT/examples/scenes/dam.toml" "$1" <<'EOF'
import re, sys
text = open(sys.argv[1]).read()
text = re.sub(r'(?m)^discrete_region\s*=.*\n', '', text)
text = re.sub(r'(?m)^tresca_strength\s*=.*$', 'tresca_strength = 1e12', text)
text = re.sub(r'(?m)^vtk_interval\s*=.*$', 'vtk_interval = 0.0', text)
if sys.argv[2] == 'fem':
    text = re.sub(r'(?m)^method\s*=\s*"adaptive"', 'method = "fem"', text)
    text = re.sub(r'(?m)^particle_radius\s*=.*\n', '', text)
    text = re.sub(r'(?m)^particle_mass\s*=.*\n', '', text)
    text = re.sub(r'(?m)^lattice_constant\s*=.*\n', '', text)
print(text)
EOF
}

measure() { # scene-file → "CPU-seconds kB" (user + system: the machine is shared, wall time is noisy)
    /usr/bin/time -v "$BIN" run "$1" --out "$TMP/out" --quiet --threads 1 >/dev/null 2>"$TMP/time.txt"
    local s kb
    s=$(awk -F': ' '/User time|System time/ {v += $2} END {print v}' "$TMP/time.txt")
    kb=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$TMP/time.txt")
    echo "$s $kb"
}

for case in bar dam; do
    "$case" fem >"$TMP/${case}_fem.toml"
    "$case" adaptive >"$TMP/${case}_adaptive.toml"
    best_f=1e9; best_a=1e9; rss_f=0; rss_a=0
    for _ in $(seq "$REPEAT"); do
        read -r s kb < <(measure "$TMP/${case}_fem.toml")
        best_f=$(python3 -c "print(min($best_f, $s))"); rss_f=$((kb > rss_f ? kb : rss_f))
        read -r s kb < <(measure "$TMP/${case}_adaptive.toml")
        best_a=$(python3 -c "print(min($best_a, $s))"); rss_a=$((kb > rss_a ? kb : rss_a))
    done
    python3 -c "
f, a, rf, ra = $best_f, $best_a, $rss_f, $rss_a
print(f'$case: fem {f:.2f} s {rf / 1024:.1f} MB | adaptive {a:.2f} s {ra / 1024:.1f} MB | ratio time {a / f:.3f}, peak RSS {ra / rf:.3f}')
"
done
