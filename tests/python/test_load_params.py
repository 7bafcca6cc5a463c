"""Issue 19.1: one parameterised load FMU per sweep. A charge field's load FMU carries the
charge as parameters (`charge.mass`, `charge.x|y|z`, `charge.burst`), start values the charge
it was packaged with; on leaving initialization it makes the zones' histories again from them,
so one archive serves every scenario of a sweep. Bad values are refused at
fmi3ExitInitializationMode with the reason in the log.

Facts checked:
- with its start values it gives the outputs of the same charge baked in (the old FMU) — exactly,
  it is the same field; set to another charge it gives the outputs of that charge's own FMU to
  round-off (1e-12 relative: the same quadrature and K-B evaluation, only the order of the
  stored vertices differs from the world's, so sums may round differently);
- mass ≤ 0, a centre inside the slab, a scaled distance beyond the fits (no --clamp) are each
  refused with a message naming the cause, and the instance stays in initialization mode.
Cost: a few package-load calls on the slab (< 1 s each) and 50 output reads.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

import cosim_master as cm
from helpers import ROOT, slave

SLAB = ROOT / "examples" / "scenes" / "slab.toml"
STOP = 1e-3


def trace(fmu, params: dict | None = None, n: int = 50) -> np.ndarray:
    """The load FMU's outputs at n + 1 points of [0, STOP], with `params` set before
    initialization (Float64 charge.*, UInt64 charge.burst)."""
    with slave(fmu) as s:
        for name, x in (params or {}).items():
            if s.types[name] == "UInt64":
                s.fmu.setUInt64([s.vr[name]], [int(x)])
            else:
                s.fmu.setFloat64([s.vr[name]], [float(x)])
        s.init(STOP)
        rows = [s.outputs()]
        h = STOP / n
        for k in range(n):
            s.step(k * h, h)
            rows.append(s.outputs())
    return np.array(rows)


def test_the_parameters_are_declared_with_the_packaged_charge_as_start(tmp_path):
    fmu = cm.package_load(SLAB, tmp_path / "l.fmu", 0.5, [0.6, 0.72], surface=True)
    md = cm.read_model_description(str(fmu))
    v = {x.name: x for x in md.modelVariables}
    for name, start in (("charge.mass", 0.5), ("charge.x", 0.6), ("charge.y", 0.72), ("charge.z", 0.0),
                        ("charge.burst", 1)):
        assert v[name].causality == "parameter" and v[name].variability == "fixed", name
        assert float(v[name].start) == start, name


def test_start_values_give_the_baked_outputs_and_another_charge_gives_its_own(tmp_path):
    base = cm.package_load(SLAB, tmp_path / "base.fmu", 0.5, [0.6, 0.72])
    # The old way: one FMU per scenario with the charge baked in.
    other = cm.package_load(SLAB, tmp_path / "other.fmu", 1.0, [0.3, 0.8], surface=True)
    a = trace(base)
    assert a[:, 0].max() > 1e5  # the pulse is seen (peak ≈ 2.8 MPa)
    b = trace(base, {"charge.mass": 1.0, "charge.x": 0.3, "charge.y": 0.8, "charge.burst": 1})
    ref = trace(other)
    assert np.allclose(b, ref, rtol=1e-12, atol=0.0), np.abs(b - ref).max()
    # Setting the start values explicitly is the packaged charge.
    c = trace(base, {"charge.mass": 0.5, "charge.x": 0.6, "charge.y": 0.72, "charge.burst": 0})
    assert np.array_equal(c, a)
    assert not np.allclose(b, a)


@pytest.mark.parametrize("params,why", [
    ({"charge.mass": 0.0}, "charge.mass = 0 kg"),
    ({"charge.mass": -1.0}, "must be finite and > 0"),
    ({"charge.y": 0.06}, "inside the structure"),
    ({"charge.y": 60.0}, "outside the Kingery-Bulmash free-air range"),
])
def test_bad_charge_parameters_are_refused_at_exit_initialization(tmp_path, params, why):
    fmu = cm.package_load(SLAB, tmp_path / "l.fmu", 0.5, [0.6, 0.72])
    with slave(fmu) as s:
        for name, x in params.items():
            s.fmu.setFloat64([s.vr[name]], [x])
        s.fmu.enterInitializationMode(startTime=0.0, stopTime=STOP)
        with pytest.raises(FMICallException):
            s.fmu.exitInitializationMode()
        assert "fmi3ExitInitializationMode" in s.log_text() and why in s.log_text(), s.log_text()
        # Refused, not broken: a good charge lets the same instance leave initialization.
        s.fmu.setFloat64([s.vr["charge.mass"], s.vr["charge.y"]], [0.5, 0.72])
        s.fmu.exitInitializationMode()
        assert s.get("load.top.pressure") == 0.0  # before the arrival


def test_burst_out_of_range_is_refused_when_set(tmp_path):
    fmu = cm.package_load(SLAB, tmp_path / "l.fmu", 0.5, [0.6, 0.72])
    with slave(fmu) as s:
        with pytest.raises(FMICallException):
            s.fmu.setUInt64([s.vr["charge.burst"]], [2])
        assert "charge.burst: 2 is outside its range [0, 1]" in s.log_text()


def test_package_load_refuses_a_charge_inside_the_structure(tmp_path):
    with pytest.raises(RuntimeError, match="inside the structure"):
        cm.package_load(SLAB, tmp_path / "l.fmu", 0.5, [0.6, 0.06])
