#!/usr/bin/env python3
"""Soak run (issue 8, `make soak`): `demfem run tests/scenes/soak/elastic_soak.toml` for ~10⁶
subcycles, its resident set size sampled from /proc every 0.2 s, then checked:

- subcycles ≥ 10⁶ (from the run's summary);
- energy drift: max |energy.balanceError| over every row of series.csv ≤ 1 % (the elastic
  scene under constant loads conserves W_kin + W_int − W_ext exactly up to round-off and the
  small bond damping, which the account books as dissipated);
- flat memory: the RSS at the end exceeds the RSS at 10 % of the run by at most 1 MB (a leak of
  even one byte per subcycle would add 1 MB).

Standard library only. Prints the numbers; exit code 1 when a check fails.
"""

import csv
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DEMFEM = ROOT / "target" / "release" / "demfem"
SCENE = ROOT / "tests" / "scenes" / "soak" / "elastic_soak.toml"


def rss_kb(pid: int) -> int | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def main() -> int:
    out = ROOT / "out" / "soak"
    t0 = time.monotonic()
    p = subprocess.Popen([str(DEMFEM), "run", str(SCENE), "--out", str(out), "--quiet"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    samples: list[tuple[float, int]] = []
    while p.poll() is None:
        r = rss_kb(p.pid)
        if r is not None:
            samples.append((time.monotonic() - t0, r))
        time.sleep(0.2)
    summary = p.stdout.read()
    print(summary.strip())
    if p.returncode != 0:
        print(f"demfem run failed with exit code {p.returncode}")
        return 1
    substeps = int(next(l.split()[1] for l in summary.splitlines() if l.startswith("substeps")))
    with open(out / "series.csv") as f:
        rows = list(csv.DictReader(f))
    drift = max(abs(float(r["energy.balanceError"])) for r in rows)
    wall = samples[-1][0] if samples else 0.0
    early = [r for t, r in samples if t >= 0.1 * wall]
    rss_10, rss_end, rss_max = early[0], samples[-1][1], max(r for _, r in samples)
    growth = rss_end - rss_10
    print(f"subcycles {substeps}, rows {len(rows)}, wall {wall:.1f} s")
    print(f"energy drift max |energy.balanceError| = {drift:.3e} (bound 1e-2)")
    print(f"RSS at 10 % of the run {rss_10} kB, at the end {rss_end} kB, peak {rss_max} kB, "
          f"growth {growth} kB over {len(samples)} samples (bound 1024 kB)")
    ok = substeps >= 1_000_000 and drift <= 1e-2 and growth <= 1024
    print("soak: OK" if ok else "soak: FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
