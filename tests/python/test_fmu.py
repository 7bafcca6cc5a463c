"""The FMUs of the example scenes under FMPy: validation, simulation with a blast input,
agreement with the CLI, FMU states, intermediate update, errors."""

import ctypes
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from fmpy.fmi1 import FMICallException

from helpers import (
    FMI3_FUNCTIONS,
    VERIFY_SCENES,
    blast_parameters,
    friedlander,
    friedlander_input,
    output_vars,
    run_cli,
    scene_toml,
    slave,
    with_constant_histories,
)

SCENES = [s.stem for s in VERIFY_SCENES]
ERROR, DISCARD = 3, 2


def column(result, name: str) -> np.ndarray:
    """A CLI column from an FMPy result: the same name (every variable is a scalar)."""
    return result[name]


@pytest.mark.parametrize("scene", SCENES)
def test_validate_finds_no_problems(fmus, scene):
    assert validate_fmu(str(fmus[scene])) == []


@pytest.mark.parametrize("scene", SCENES)
def test_model_description_declares_the_contract(fmus, scene):
    md = read_model_description(str(fmus[scene]))
    cs = md.coSimulation
    assert cs.modelIdentifier == "demfem"
    assert cs.canHandleVariableCommunicationStepSize and cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert cs.providesIntermediateUpdate and cs.canReturnEarlyAfterIntermediateUpdate and not cs.hasEventMode
    sc = scene_toml(VERIFY_SCENES[SCENES.index(scene)])
    names = {v.name: v for v in md.modelVariables}
    for z in sc.get("zone", []):
        v = names[f"load.{z['name']}.pressure"]
        assert (v.causality, v.declaredType.unit, float(v.start)) == ("input", "Pa", 0.0)
    dim = sc["scene"]["dimension"]
    for m in sc.get("monitor", []):
        assert f"monitor.{m['name']}.displacement" not in names
        for axis in "xyz"[:dim]:
            v = names[f"monitor.{m['name']}.displacement.{axis}"]
            assert not v.dimensions and v.declaredType.unit == "m" and v.causality == "output"
        assert f"monitor.{m['name']}.displacement.z" not in names or dim == 3
    for n in ("fragments.count", "solver.substeps", "solver.particles", "solver.elements"):
        assert (names[n].type, names[n].variability) == ("UInt64", "discrete"), n
    assert float(names["solver.dtSafety"].min) > 0.0
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        if v.type == "Float64":
            assert v.declaredType is not None and v.declaredType.unit in units, v.name
    assert [v.name for v in output_vars(md)][:17] == [
        "damage.convertedFraction", "damage.brokenBondFraction", "damage.maxTrescaRatio",
        "fragments.count", "fragments.largestMass", "fragments.ejectedMass", "fragments.maxSpeed",
        "fragments.kineticEnergy", "energy.kinetic", "energy.strain", "energy.externalWork",
        "energy.dissipated", "energy.balanceError", "solver.substeps", "solver.dt",
        "solver.particles", "solver.elements",
    ]


def test_the_binary_exports_all_75_functions(fmus, tmp_path):
    from fmpy import extract

    d = Path(extract(str(fmus["box_pulse"]), str(tmp_path / "x")))
    lib = ctypes.CDLL(str(d / "binaries" / "x86_64-linux" / "demfem.so"))
    assert len(FMI3_FUNCTIONS) == 75
    missing = [f for f in FMI3_FUNCTIONS if not hasattr(lib, f)]
    assert missing == []


@pytest.mark.parametrize("scene", SCENES)
def test_a_friedlander_blast_gives_finite_outputs_in_range(fmus, scene):
    path = VERIFY_SCENES[SCENES.index(scene)]
    md = read_model_description(str(fmus[scene]))
    stop = float(md.defaultExperiment.stopTime)
    peak, duration = blast_parameters(path)
    sig = friedlander_input(md, peak, duration, stop)
    step = float(md.defaultExperiment.stepSize)
    r = simulate_fmu(str(fmus[scene]), input=sig, output_interval=step)
    assert len(r) == round(stop / step) + 1
    for v in output_vars(md):
        x = r[v.name]
        assert np.all(np.isfinite(x)), v.name
        if v.min is not None:
            assert np.all(x >= float(v.min)), (v.name, x.min())
        if v.max is not None:
            assert np.all(x <= float(v.max)), (v.name, x.max())
    assert np.all(np.abs(r["energy.balanceError"]) <= 0.05), "within the solver's energy guard"
    assert np.all(r["solver.substeps"][1:] >= 1)
    if sig is not None:
        assert r["energy.externalWork"][-1] > 0.0, "the blast did work"


@pytest.mark.parametrize("scene", SCENES)
def test_the_fmu_equals_the_cli_for_the_same_pressure_history(fmus, scene, tmp_path):
    # Design of the comparison: FMPy holds each input over a communication step and sets it at
    # the left point, while the CLI applies the average of its history over each subcycle's
    # window. A history that is constant from t = 0 is seen identically by both. With a
    # power-of-two pressure even the CLI's average (p·b − p·a)/(b − a) is exactly p, and both
    # take the same communication points (k · output_interval), so the outputs must agree
    # bit for bit, not only to round-off.
    p = 2.0**22  # 4.19 MPa
    path = VERIFY_SCENES[SCENES.index(scene)]
    cli = run_cli(with_constant_histories(path, p, tmp_path / path.name), tmp_path / "out")
    md = read_model_description(str(fmus[scene]))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    sig = None
    if inputs:
        sig = np.array([(0.0,) + (p,) * len(inputs), (1.0,) + (p,) * len(inputs)],
                       dtype=[("time", float)] + [(n, float) for n in inputs])
    r = simulate_fmu(str(fmus[scene]), input=sig, output_interval=float(md.defaultExperiment.stepSize))
    assert len(r) == len(cli)
    np.testing.assert_array_equal(r["time"], cli["time"])
    for name in cli.dtype.names[1:]:
        np.testing.assert_array_equal(column(r, name), cli[name], err_msg=name)
    if inputs:
        assert cli["energy.externalWork"][-1] > 0.0


def _run(s, ks, t, h, record=True):
    rows = []
    for k in ks:
        s.set_pressures(1e6 * (1 + k))
        early, t = s.step(t, h)
        assert not early
        if record:
            rows.append(s.outputs())
    return t, rows


@pytest.mark.parametrize("scene", SCENES)
def test_state_save_restore_and_serialization_repeat_bit_for_bit(fmus, scene):
    md = read_model_description(str(fmus[scene]))
    h = float(md.defaultExperiment.stepSize)
    with slave(fmus[scene]) as a:
        a.init()
        t0, _ = _run(a, range(3), 0.0, h, record=False)
        state = a.fmu.getFMUState()
        blob = a.fmu.serializeFMUState(state)
        t1, first = _run(a, range(3, 8), t0, h)
        a.fmu.setFMUState(state)
        assert a.get("time") == t0
        t2, again = _run(a, range(3, 8), t0, h)
        assert t2 == t1
        np.testing.assert_array_equal(np.array(again).view(np.uint64), np.array(first).view(np.uint64))
        a.fmu.freeFMUState(state)
    with slave(fmus[scene]) as b:
        b.init()
        state = b.fmu.deserializeFMUState(blob)
        assert b.fmu.serializeFMUState(state) == blob
        b.fmu.setFMUState(state)
        _, third = _run(b, range(3, 8), t0, h)
        np.testing.assert_array_equal(np.array(third).view(np.uint64), np.array(first).view(np.uint64))
        b.fmu.freeFMUState(state)
    print(f"{scene}: serialized FMU state {len(blob)} bytes")


@pytest.mark.parametrize("scene", SCENES)
def test_intermediate_update_is_called_at_every_subcycle(fmus, scene):
    path = VERIFY_SCENES[SCENES.index(scene)]
    peak, duration = blast_parameters(path)
    calls: list[float] = []
    holder = {}

    def update(env, t, set_requested, get_allowed, finished, can_return_early, early_requested, early_time):
        calls.append(t)
        # Refresh the pressure inside the step: the pulse is followed, not held.
        holder["s"].set_pressures(float(friedlander(t, peak, duration)))

    with slave(fmus[scene], intermediate=update) as s:
        holder["s"] = s
        s.init()
        h = 5 * float(s.md.defaultExperiment.stepSize)
        t = 0.0
        for _ in range(4):
            before = len(calls)
            _, last = s.step(t, h)
            n = len(calls) - before
            assert n == s.get("solver.substeps") and n >= 1
            inside = calls[before:]
            assert inside[0] == t and all(t <= x < t + h for x in inside)
            assert all(b > a for a, b in zip(inside, inside[1:]))
            t = last
        if s.inputs:
            assert s.fmu.getFloat64(s.inputs[:1])[0] == float(friedlander(calls[-1], peak, duration))


def test_early_return_is_honoured(fmus):
    calls = []

    def update(env, t, set_requested, get_allowed, finished, can_return_early, early_requested, early_time):
        calls.append(t)
        if len(calls) == 3 and can_return_early:
            early_requested[0] = True
            early_time[0] = t

    with slave(fmus["bar_wave"], intermediate=update, early_return=True) as s:
        s.init()
        early, last = s.step(0.0, 1e-5)
        assert early and last == calls[2] and 0.0 < last < 1e-5
        assert s.get("solver.substeps") == 2 and s.get("time") == last
        early, end = s.step(last, 1e-5 - last)
        assert not early and abs(end - 1e-5) < 1e-18


def test_a_bad_scene_fails_at_exit_initialization_with_its_message(broken_fmu):
    with slave(broken_fmu) as s:
        s.fmu.enterInitializationMode()
        with pytest.raises(FMICallException) as e:
            s.fmu.exitInitializationMode()
        assert e.value.status == ERROR
        errors = [m for st, c, m in s.log if st == ERROR and c == "logStatusError"]
        assert any("fmi3ExitInitializationMode" in m and "scene.toml: zone[0].faces: selects no boundary face of the body" in m
                   for m in errors), s.log_text()
    with pytest.raises(FMICallException):
        simulate_fmu(str(broken_fmu), logger=lambda *a: None)


def test_a_bad_parameter_fails_at_exit_initialization_with_its_message(fmus):
    with slave(fmus["lattice_wave"]) as s:
        # Below its declared min (1e-3, FMI has no exclusive bound): refused at once.
        with pytest.raises(FMICallException):
            s.fmu.setFloat64([s.vr["solver.dtSafety"]], [0.0])
        # In its declared range, refused by the scene when it is built.
        s.fmu.setFloat64([s.vr["material.concrete.tensileStrength"]], [0.0])
        s.fmu.enterInitializationMode()
        with pytest.raises(FMICallException):
            s.fmu.exitInitializationMode()
        assert "tensile_strength: expected a finite number > 0, got 0" in s.log_text()


@pytest.mark.parametrize("good", [-1.0, -5e4, -101325.0, 0.0, 3e6])
def test_a_finite_gauge_pressure_down_to_vacuum_is_applied(fmus, good):
    with slave(fmus["box_pulse"]) as s:
        s.init()
        vr = s.vr["load.top.pressure"]
        s.fmu.setFloat64([vr], [good])
        assert s.fmu.getFloat64([vr]) == [good]
        t = 0.0
        for _ in range(2):  # the work of a subcycle is booked at the next one
            _, t = s.step(t, 1e-5)
        work, un = s.get("energy.externalWork"), s.get("load.top.normalDisplacement")
        # Pressure pushes the face in (un < 0), suction pulls it out (un > 0); either does work.
        assert np.isfinite(work) and (work > 0.0) == (good != 0.0), work
        assert np.sign(un) == -np.sign(good), un


@pytest.mark.parametrize("bad", [-101325.5, float("nan"), float("inf"), float("-inf")])
def test_a_non_finite_or_sub_vacuum_pressure_is_refused_and_the_fmu_stays_usable(fmus, bad):
    with slave(fmus["box_pulse"]) as s:
        s.init()
        vr = s.vr["load.top.pressure"]
        s.fmu.setFloat64([vr], [2e6])
        with pytest.raises(FMICallException) as e:
            s.fmu.setFloat64([vr], [bad])
        assert e.value.status == ERROR
        assert ("load.top.pressure: " in s.log_text() and "refused: an input pressure is a gauge pressure, "
                "finite and >= -ambient = -101325 Pa; the input keeps its previous value") in s.log_text()
        # Not in the Error state: the held value is untouched and the FMU steps on.
        assert s.fmu.getFloat64([vr]) == [2e6]
        early, t = s.step(0.0, 1e-5)
        assert not early and t == 1e-5


def test_a_wrong_n_values_is_refused_and_the_fmu_stays_usable(fmus):
    with slave(fmus["box_pulse"]) as s:
        s.init()
        vr = s.vr["load.top.pressure"]
        with pytest.raises(FMICallException) as e:
            s.fmu.getFloat64([vr], 2)
        assert e.value.status == ERROR and "nValues = 2 but the 1 value references hold 1 values" in s.log_text()
        s.fmu.setFloat64([vr], [1e6])
        early, t = s.step(0.0, 1e-5)
        assert not early and s.fmu.getFloat64([vr]) == [1e6]


def test_readme_and_fmu_documentation_state_the_same_input_rules():
    import re

    from helpers import ROOT

    def para(text, head):
        flat = re.sub(r"<[^>]+>|\*\*|`", "", text)
        flat = " ".join(flat.split())
        i = flat.index(head)
        return flat[i:flat.index("(it stays usable).", i)]

    readme = (ROOT / "README.md").read_text()
    doc = (ROOT / "fmu/documentation/index.html").read_text()
    for head in ("Input pressures.", "Wrong nValues."):
        assert para(readme, head) == para(doc, head), head


def test_a_step_past_the_stop_time_or_off_the_time_is_an_error(fmus):
    with slave(fmus["bar_wave"]) as s:
        s.init(stop=4e-6)
        s.step(0.0, 2e-6)
        with pytest.raises(FMICallException):
            s.step(1e-6, 2e-6)
        assert "is not the time of the FMU" in s.log_text()
        s.fmu.reset()
        s.init(stop=4e-6)
        with pytest.raises(FMICallException):
            s.step(0.0, 5e-6)
        assert "beyond the stop time" in s.log_text()


def test_the_license_list_is_current_with_cargo_metadata():
    import subprocess
    import sys

    from helpers import ROOT

    r = subprocess.run([sys.executable, str(ROOT / "tools/gen_licenses.py"), "--check"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
