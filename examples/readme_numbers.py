#!/usr/bin/env python3
"""Regenerates the README's measured tables that a script can measure (`make readme-numbers`):
each table sits between `<!-- readme-numbers:NAME -->` and `<!-- /readme-numbers -->` in
README.md and is replaced in place; everything else is left alone.

    .venv/bin/python examples/readme_numbers.py            # rewrite README.md
    .venv/bin/python examples/readme_numbers.py --check    # exit 1 if README.md would change

Tables:
- `verify-balance`: the final |energy.balanceError| of each verification scene
  (`demfem run examples/scenes/verify/<name>.toml`), from the run's summary line.
- `sweep`: `make sweep`'s grid (the slab, SWEEP_MASSES × SWEEP_POSITIONS of the Makefile, 5 ms),
  run by `examples/sweep.py --compare-workers 1,2`: one row per scenario from the two runs'
  sweep.csv, then the whole sweep's wall times and speed-up and the machine's load average.

    .venv/bin/python examples/readme_numbers.py --only sweep   # one table
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMFEM = ROOT / "target" / "release" / "demfem"
README = ROOT / "README.md"


def final_balance(scene: Path) -> float:
    with tempfile.TemporaryDirectory() as d:
        r = subprocess.run([str(DEMFEM), "run", str(scene), "--out", d, "--quiet"], capture_output=True, text=True)
    text = r.stdout + r.stderr
    m = re.search(r"energy balance\s+final\s+([-+0-9.eE]+)", text)
    if r.returncode != 0 or m is None:
        raise RuntimeError(f"demfem run {scene} failed or printed no balance:\n{text}")
    return float(m.group(1))


def verify_balance() -> str:
    rows = ["| scene | final balance |", "|---|---|"]
    for s in sorted((ROOT / "examples" / "scenes" / "verify").glob("*.toml")):
        rows.append(f"| {s.stem} | {abs(final_balance(s)):.1e} |")
    return "\n".join(rows)


# make sweep's grid (kept in step with the Makefile's SWEEP_* defaults).
SWEEP_SCENE = ROOT / "examples" / "scenes" / "slab.toml"
SWEEP_MASSES = "0.1,0.3,0.5,1.0"
SWEEP_POSITIONS = "0.6,0.72;0.3,0.72"
SWEEP_STOP = "5e-3"


def _g(v: str, digits: int = 3) -> str:
    """A csv number for the table: 0 as 0, else `digits` significant digits."""
    try:
        x = float(v)
    except ValueError:
        return v
    return "0" if x == 0 else f"{x:.{digits}g}"


def sweep() -> str:
    import csv
    import os

    with tempfile.TemporaryDirectory() as d:
        load0 = os.getloadavg()[0]
        r = subprocess.run(
            [sys.executable, str(ROOT / "examples" / "sweep.py"), str(SWEEP_SCENE), "--masses", SWEEP_MASSES,
             "--positions", SWEEP_POSITIONS, "--stop", SWEEP_STOP, "--compare-workers", "1,2", "--out", d],
            capture_output=True, text=True)
        load1 = os.getloadavg()[0]
        if r.returncode != 0:
            raise RuntimeError(f"sweep.py failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
        walls = {int(n): float(w) for n, w in re.findall(r"workers (\d+): ([0-9.]+) s, speed-up", r.stdout)}
        runs = {n: list(csv.DictReader(open(Path(d) / f"workers{n}" / "sweep.csv"))) for n in (1, 2)}
    two = {row["case"]: row for row in runs[2]}
    out = ["| case | charge (kg) | position (m) | indicator | added converted | damage depth (m) | broken bonds "
           "| ejected (kg) | max speed (m/s) | peak p (MPa) | wall, 1 worker (s) | wall, 2 workers (s) |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in sorted(runs[1], key=lambda x: int(x["case"])):
        o = two.get(row["case"], {})
        out.append("| " + " | ".join([
            row["case"], _g(row["charge_kg"]), f"({_g(row['x'])}, {_g(row['y'])})", row.get("indicator", ""),
            _g(row.get("added_convertedFraction", "")), _g(row.get("damage_depth_m", "")),
            _g(row.get("damage.brokenBondFraction", "")), _g(row.get("fragments.ejectedMass", ""), 4),
            _g(row.get("fragments.maxSpeed", "")), _g(str(float(row["peak_pressure_Pa"]) / 1e6)),
            f"{float(row['wall_s']):.2f}", f"{float(o['wall_s']):.2f}" if o else "",
        ]) + " |")
    n = len(runs[1])
    out.append("")
    out.append(f"Whole sweep: {walls[1]:.1f} s on 1 worker ({3600 * n / walls[1]:.0f} scenarios/h), "
               f"{walls[2]:.1f} s on 2 ({3600 * n / walls[2]:.0f} scenarios/h), speed-up {walls[1] / walls[2]:.2f}; "
               f"load average {load0:.1f} before and {load1:.1f} after the run (2 cores).")
    return "\n".join(out)


TABLES = {"verify-balance": verify_balance, "sweep": sweep}


def regenerate(text: str, only=None) -> str:
    for name, make in TABLES.items():
        if only and name not in only:
            continue
        pat = re.compile(rf"(<!-- readme-numbers:{re.escape(name)} -->\n).*?(\n<!-- /readme-numbers -->)", re.S)
        if not pat.search(text):
            raise SystemExit(f"README.md has no block <!-- readme-numbers:{name} --> … <!-- /readme-numbers -->")
        table = make()
        text = pat.sub(lambda m: m.group(1) + table + m.group(2), text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if README.md is not up to date")
    ap.add_argument("--only", help=f"comma-separated tables to regenerate ({', '.join(TABLES)}); default all")
    a = ap.parse_args(argv)
    only = set(a.only.split(",")) if a.only else None
    if only and only - set(TABLES):
        ap.error(f"unknown table(s) {', '.join(sorted(only - set(TABLES)))}; known: {', '.join(TABLES)}")
    old = README.read_text()
    new = regenerate(old, only)
    if a.check:
        if new != old:
            print("README.md tables differ from a fresh measurement", file=sys.stderr)
            return 1
        return 0
    README.write_text(new)
    print(f"{README}: {'updated' if new != old else 'unchanged'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
