#!/usr/bin/env python3
"""Regenerates the README's measured tables that a script can measure (`make readme-numbers`):
each table sits between `<!-- readme-numbers:NAME -->` and `<!-- /readme-numbers -->` in
README.md and is replaced in place; everything else is left alone.

    .venv/bin/python examples/readme_numbers.py            # rewrite README.md
    .venv/bin/python examples/readme_numbers.py --check    # exit 1 if README.md would change

Tables:
- `verify-balance`: the final |energy.balanceError| of each verification scene
  (`demfem run examples/scenes/verify/<name>.toml`), from the run's summary line.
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


TABLES = {"verify-balance": verify_balance}


def regenerate(text: str) -> str:
    for name, make in TABLES.items():
        pat = re.compile(rf"(<!-- readme-numbers:{re.escape(name)} -->\n).*?(\n<!-- /readme-numbers -->)", re.S)
        if not pat.search(text):
            raise SystemExit(f"README.md has no block <!-- readme-numbers:{name} --> … <!-- /readme-numbers -->")
        table = make()
        text = pat.sub(lambda m: m.group(1) + table + m.group(2), text)
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if README.md is not up to date")
    a = ap.parse_args(argv)
    old = README.read_text()
    new = regenerate(old)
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
