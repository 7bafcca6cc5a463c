"""Issue 19.4: two-way coupling of the wall's box (examples/scenes/wall.toml) with a
quasi-static gas model with venting (examples/gas_cavity.py), against the one-way run.

Facts checked (0.3 ms, 15 communication steps of 20 µs):
- two-way, the gas volume at every communication point is V0 − A·u_n from the structure's
  load.cavity.normalDisplacement (the coupling's contract; 1e-12 relative: round-off);
- the walls move (V leaves V0 by more than 0.1 %) and the two-way gas pressure is the one-way
  one (V = V0) times (V0/V)^γ at every point — the adiabat — up to the vent's small effect
  (0.1 %: the masses differ by the venting of slightly different pressures over 0.3 ms); at
  the largest volume it is lower;
- step control: with --max-dv 2e-3 the master rejects steps (both the FMU state and the gas
  state restored, the step halved) and still reaches the stop time, and no accepted step
  changes the volume by more than the bound.
Cost: three runs of ~80 subcycles of the wall scene, a few seconds.
"""

from __future__ import annotations

import numpy as np

import cosim_master as cm
import gas_cavity as gc

STOP, STEP = 3e-4, 2e-5


def test_two_way_gas_feels_the_walls_and_step_control_holds(tmp_path):
    fmu = cm.package_structure(gc.WALL, tmp_path / "wall.fmu")
    v0, area, zone = gc.cavity(gc.WALL)
    two = gc.run(fmu, gc.WALL, STOP, STEP, charge=0.1, vent=0.005, two_way=True)
    one = gc.run(fmu, gc.WALL, STOP, STEP, charge=0.1, vent=0.005, two_way=False)
    for r in (two, one):
        assert r.failure is None, r.failure
        assert abs(r.rows[-1][0] - STOP) < 1e-12
    u = two.column(f"load.{zone}.normalDisplacement")
    v = two.column("volume")
    assert np.allclose(v, v0 - area * u, rtol=1e-12, atol=0.0)
    # The walls move (the shock throws them out, then they ring): V leaves V0 by > 0.1 %.
    assert np.abs(v / v0 - 1.0).max() > 1e-3, v
    # At every communication point the two-way gas pressure is the one-way one times
    # (V0/V)^γ, up to the vented mass's difference (< 0.1 % here).
    p2, p1 = two.column("gas_pressure") + gc.P_ATM, one.column("gas_pressure") + gc.P_ATM
    gas2 = p2 - gc.P_ATM
    gas1 = p1 - gc.P_ATM
    assert np.allclose(gas2 / gas1, (v0 / v) ** 1.4, rtol=1e-3, atol=0.0)
    assert np.all(one.column("volume") == v0)
    # Two-way differs from one-way where it matters: the pressure at the largest volume.
    k = int(np.argmax(v))
    assert gas2[k] < gas1[k] * (1 - 1e-3)
    tight = gc.run(fmu, gc.WALL, STOP, STEP, charge=0.1, vent=0.005, two_way=True, max_dv=2e-3, min_step=STEP / 256)
    assert tight.failure is None, tight.failure
    assert tight.rejections > 0
    vt = tight.column("volume")
    assert abs(tight.rows[-1][0] - STOP) < 1e-12
    assert np.all(np.abs(np.diff(vt)) <= 2e-3 * vt[:-1] * (1 + 1e-12))
    # Retried steps leave no trace: replaying the accepted steps of the tight run, without any
    # rejection, gives the same bits (the rejected attempts were undone by fmi3SetFMUState and
    # the gas model's own saved state). (The end state against the coarse run is no oracle:
    # the box's bonds break at thresholds, and halving the step twice moves the end volume by
    # 16 % of its largest change.)
    times = tight.column("time")
    replay = gc.run(fmu, gc.WALL, STOP, STEP, charge=0.1, vent=0.005, two_way=True, schedule=list(np.diff(times)))
    assert replay.failure is None, replay.failure
    assert replay.rejections == 0
    assert np.array_equal(replay.column("time"), times)
    assert np.array_equal(replay.column("volume"), vt)
    assert np.array_equal(replay.column("gas_pressure"), tight.column("gas_pressure"))
