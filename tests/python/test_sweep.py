"""Issue 21: the sweep (examples/sweep.py) computes something. On the slab (the scene of
`make sweep`), 2 workers, 1 ms of each scenario: for each charge position the peak zone
pressure and the damage the blast adds do not decrease with the charge mass, and the grid
spans at least two indicator classes.

Why these are physical facts: at a fixed position, every Kingery-Bulmash quantity at a facet
grows with W (Z = R/W^(1/3) falls, and P, i fall monotonically with Z), so the zone pressure
does; a larger load on the same structure over the same time converts at least the elements a
smaller one converts (the loads are proportional in space up to arrival-time shifts, which
are earlier for the larger charge). The grid 0.1/0.5/1 kg spans the slab's range: 0.1 kg
keeps it elastic (max Tresca ratio ≈ 0.2), 1 kg converts ≈ 7-10 % of it.
Cost: 6 scenarios of ~0.5 s on a LocalCluster of 2 workers (~15 s with the cluster's start).
"""

from __future__ import annotations

import dam_chain
import sweep
from helpers import ROOT

SLAB = ROOT / "examples" / "scenes" / "slab.toml"
MASSES = [0.1, 0.5, 1.0]
POSITIONS = [[0.6, 0.72], [0.3, 0.72]]


def test_sweep_outcome_grows_with_the_charge(tmp_path):
    rows, _ = sweep.run_sweep(SLAB, tmp_path, MASSES, POSITIONS, workers=2, stop=1e-3, step=2e-5)
    assert len(rows) == len(MASSES) * len(POSITIONS)
    assert all(r["status"] == "ok" for r in rows), [r["message"] for r in rows]
    for p in POSITIONS:
        line = sorted((r for r in rows if [r["x"], r["y"]] == p), key=lambda r: r["charge_kg"])
        assert [r["charge_kg"] for r in line] == MASSES
        peaks = [r["peak_pressure_Pa"] for r in line]
        added = [r["added_convertedFraction"] for r in line]
        broken = [r["damage.brokenBondFraction"] for r in line]
        print(p, [r["indicator"] for r in line], peaks, added, broken)
        # Strictly for the pressure (K-B is strictly monotone in Z); the damage may stay equal.
        assert all(b > a for a, b in zip(peaks, peaks[1:])), peaks
        assert all(b >= a for a, b in zip(added, added[1:])), added
        assert all(b >= a for a, b in zip(broken, broken[1:])), broken
        # Issue 19.3: the damage depth under the zone does not fall with the charge either
        # (0 at 0.1 and 0.5 kg — at 0.5 kg only support elements convert — and the whole
        # 0.12 m thickness, a breach, at 1 kg).
        depth = [r["damage_depth_m"] for r in line]
        assert all(b >= a for a, b in zip(depth, depth[1:])), depth
        assert depth[-1] > 0.0
        # The slab starts intact: what it converts is what the blast adds.
        assert all(r["initial_convertedFraction"] == 0.0 for r in line)
    classes = {r["indicator"] for r in rows}
    assert len(classes) >= 2, classes


def test_the_indicator_discounts_what_a_scene_converts_at_t0():
    """A scene's discrete_region (dam.toml converts 1.4 % at t = 0) is not damage: with no
    change over the run the indicator is elastic; what the blast adds decides."""
    start = {"damage.convertedFraction": 0.01397, "damage.brokenBondFraction": 0.0,
             "fragments.ejectedMass": 0.0}
    assert dam_chain.indicator(dict(start), 0.05, 1e3, start) == "elastic"
    more = dict(start, **{"damage.convertedFraction": 0.02})
    assert dam_chain.indicator(more, 0.05, 1e3, start) == "damage"
    # Without the t = 0 state the pre-converted region would read as damage (the bug).
    assert dam_chain.indicator(dict(start), 0.05, 1e3) == "damage"
