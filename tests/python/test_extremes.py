"""FMU extremes of the stability matrix (issue 7, docs/stability.md): a communication step of
10⁴ stable steps, and NaN, negative and enormous pressure inputs. Each either runs with finite
outputs or is refused with fmi3Discard/fmi3Error and a logged cause; no output is ever NaN, and
after a refusal the FMU goes on from the state it had before the call."""

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from helpers import slave

ERROR, DISCARD = 3, 2


def finite(s) -> bool:
    return bool(np.all(np.isfinite(s.outputs())))


def test_a_communication_step_of_1e4_stable_steps(fmus):
    """bar_wave (100 elements): one doStep of 10⁴ element steps. The stepper splits it into
    n = ⌈h/Δt_stable⌉ equal subcycles, so solver.substeps must be 10⁴ (+1 for the round-up) and
    the subcycle h/n must not exceed the stable step of a short step; the step must be OK with
    a balanced energy account (the bar's pulse has long left the 1 m bar: it rings between the
    loaded and the fixed end)."""
    with slave(fmus["bar_wave"], logging=True) as s:
        s.init()
        # A step of many stable steps: its subcycle h/⌈h/Δt⌉ is the stable step to within 1/n.
        t0 = 1e-4
        s.step(0.0, t0)
        dt = s.get("solver.dt")
        assert 0.0 < dt < 1e-5 and s.get("solver.substeps") > 10
        s.set_pressures(1e6)
        h = 1e4 * dt
        s.step(t0, h)
        n = s.get("solver.substeps")
        # ⌈h/Δt⌉ = 10⁴ at the start; the stable step is recomputed every subcycle (the bulk
        # viscosity and the deformed elements lower it a little), and the rest is re-split.
        assert 1e4 <= n <= 1.1e4, n
        assert s.get("solver.dt") <= dt * (1 + 1e-9)
        assert finite(s)
        assert abs(s.get("energy.balanceError")) <= 0.01, s.get("energy.balanceError")
        assert s.get("energy.externalWork") > 0.0


@pytest.mark.parametrize("bad", [float("nan"), -1.0e6, float("-inf")])
def test_nan_or_negative_pressure_mid_run_is_refused_and_the_run_goes_on(fmus, bad):
    with slave(fmus["bar_wave"], logging=True) as s:
        s.init()
        s.set_pressures(5e6)
        s.step(0.0, 1e-5)
        before = s.outputs()
        state = s.fmu.getFMUState()
        with pytest.raises(FMICallException) as e:
            s.set_pressures(bad)
        assert e.value.status == ERROR
        assert "refused: an input pressure is a gauge pressure, finite and >= -ambient" in s.log_text()
        # The refusal leaves the instance in step mode with the outputs of before (no
        # SetFMUState needed), and the run goes on with a valid pressure.
        s.fmu.freeFMUState(state)
        assert np.array_equal(s.outputs(), before) and finite(s)
        s.set_pressures(5e6)
        s.step(1e-5, 1e-5)
        assert finite(s) and s.get("energy.externalWork") > 0.0


@pytest.mark.parametrize("p", [1e30, 1e300])
def test_an_enormous_pressure_is_discarded_with_its_cause(fmus, p):
    """1e30 Pa on the bar's end: the displacement per step exceeds the element size by orders
    of magnitude. The step must come back as fmi3Discard (energy/finite guards) naming the
    cause, with the state of before the call (outputs bit-equal, solver.dt the one of before),
    and a sane pressure must then step on from there exactly as a run that never saw the bad
    pressure (bit-equal outputs). 1e300 Pa overflows the work terms to inf: the same."""
    with slave(fmus["bar_wave"], logging=True) as s:
        s.init()
        s.set_pressures(1e6)
        s.step(0.0, 2e-6)
        before = s.outputs()
        dt_before = s.get("solver.dt")
        s.set_pressures(p)
        with pytest.raises(FMICallException) as e:
            s.step(2e-6, 2e-5)
        assert e.value.status == DISCARD, e.value.status
        log = s.log_text()
        assert any(w in log for w in ("non-finite", "energy balance", "growing")), log
        out = s.outputs()
        assert np.all(np.isfinite(out))
        assert np.array_equal(out, before)
        assert s.get("solver.dt") == dt_before
        s.set_pressures(1e6)
        s.step(2e-6, 2e-6)
        assert finite(s)
        after = s.outputs()
    # Reference: the same two steps without the refused one in between.
    with slave(fmus["bar_wave"]) as r:
        r.init()
        r.set_pressures(1e6)
        r.step(0.0, 2e-6)
        r.step(2e-6, 2e-6)
        assert np.array_equal(after, r.outputs())


def test_a_large_but_physical_overpressure_steps_or_stops_cleanly(fmus):
    """6 GPa (10× the paper's peak, STB-3) on the 3D block for 0.1 ms in steps of 2 µs. The
    block is linear small-strain FEM: nothing in it limits the load, so every step must be OK
    (no guard may trip on a stable linear run) with finite outputs and the energy account
    within FEM-EN-2's 1 % report threshold (docs/verification.md §1.6) at every step. Linearity is
    the oracle for the response: the same run at 6 MPa gives outputs 1000× smaller, except
    for the bulk viscosity's quadratic term (a shock device that acts in compression), so the
    monitored displacement must scale by 1000 within 5 %."""

    def run(p):
        with slave(fmus["box_pulse"], logging=True) as s:
            s.init()
            s.set_pressures(p)
            t, h = 0.0, 2e-6
            for _ in range(50):
                s.step(t, h)
                assert finite(s)
                assert abs(s.get("energy.balanceError")) <= 0.01, (t, s.get("energy.balanceError"))
                t += h
            return s.get("monitor.top.displacement.z")

    big, small = run(6e9), run(6e6)
    print(f"ORACLE STB-3 test_extremes::6GPa_linearity tol=5e-2 value={abs(big / (1000.0 * small) - 1.0):.2e}")
    assert small != 0.0
    assert abs(big / (1000.0 * small) - 1.0) <= 0.05, (big, small)


def test_a_dem_overpressure_beyond_the_contact_model_is_discarded(fmus):
    """6 GPa on the bonded lattice strip (r = 5 mm, E = 30 GPa): the surface particles are
    driven into each other past δ/(r_i + r_j) = 0.2 within a few µs. The overlap guard must
    discard that step naming the pair, with the outputs of before the call."""
    with slave(fmus["lattice_wave"], logging=True) as s:
        s.init()
        s.set_pressures(6e9)
        t, h = 0.0, 1e-6
        for _ in range(100):
            before = s.outputs()
            try:
                s.step(t, h)
            except FMICallException as e:
                assert e.status == DISCARD
                assert "overlap" in s.log_text() and "beyond 0.2" in s.log_text(), s.log_text()
                assert np.array_equal(s.outputs(), before) and finite(s)
                return
            assert finite(s)
            t += h
        pytest.fail("6 GPa on a DEM strip ran 100 µs without tripping the overlap guard")
