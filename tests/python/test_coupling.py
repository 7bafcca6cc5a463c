"""The coupling adapter: the load FMU (`demfem package-load`), the co-simulation master
(examples/cosim_master.py) against the structure FMU driven directly, a Discard retry, the
two-way outputs, and a small Dask sweep (examples/sweep.py)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

import cosim_master as cm
from helpers import ROOT

SLAB = ROOT / "examples" / "scenes" / "slab.toml"


@pytest.fixture(scope="module")
def slab_fmu(tmp_path_factory) -> Path:
    return cm.package_structure(SLAB, tmp_path_factory.mktemp("slab") / "slab.fmu")


@pytest.fixture(scope="module")
def charge(tmp_path_factory):
    """Load FMU of 0.5 kg TNT, free air, 0.6 m above the slab's centre, and its field."""
    d = tmp_path_factory.mktemp("load")
    fmu = cm.package_load(SLAB, d / "load.fmu", 0.5, [0.6, 0.72], field_out=d / "field.toml")
    return fmu, tomllib.loads((d / "field.toml").read_text())


def history_pressure(h: dict, t: float) -> float:
    """p(t) of one history term of a field (Friedlander or triangle), in Python."""
    (kind, a), = h.items()
    tau = t - a.get("arrival", 0.0)
    if kind == "friedlander":
        if tau < 0 or tau > a["duration"]:
            return 0.0
        s = tau / a["duration"]
        return a["peak"] * (1 - s) * np.exp(-a["decay"] * s)
    if kind == "triangle":
        if tau < 0 or tau > a["duration"]:
            return 0.0
        return a["peak"] * (1 - tau / a["duration"])
    raise AssertionError(kind)


def field_pressure(field: dict, zone: str, t: float) -> float:
    z = next(z for z in field["zone"] if z["name"] == zone)
    return sum(k["weight"] * history_pressure(k["history"], t) for k in z["terms"])


def test_load_fmu_validates_simulates_and_matches_its_field(charge, slab_fmu):
    fmu, field = charge
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    outs = {v.name for v in md.modelVariables if v.causality == "output"}
    structure_inputs = {v.name for v in read_model_description(str(slab_fmu)).modelVariables if v.causality == "input"}
    assert structure_inputs == {"load.top.pressure"}
    assert structure_inputs <= outs, "named exactly like the structure FMU's inputs"
    r = simulate_fmu(str(fmu), stop_time=1e-3, output_interval=1e-5)
    # The FMU's output equals the field evaluated independently in Python, to round-off.
    for t, p in zip(r["time"], r["load.top.pressure"]):
        assert p == pytest.approx(field_pressure(field, "top", t), rel=1e-12, abs=1e-6)
    assert r["load.top.pressure"].max() > 1e6, "a 0.5 kg charge at 0.6 m loads the slab by MPa"
    # Impulse output: the time integral of the pressure (trapezoid on a 1 µs grid, 0.5 %).
    tt = np.linspace(0, 1e-3, 1001)
    pp = np.array([field_pressure(field, "top", t) for t in tt])
    assert r["load.top.impulse"][-1] == pytest.approx(np.trapezoid(pp, tt), rel=5e-3)


def test_gauge_csv_load_fmu(tmp_path, slab_fmu):
    csv = tmp_path / "g.csv"
    csv.write_text("x,y,z,t,p\n0.6,0.52,0,0,0\n0.6,0.52,0,1e-3,1e5\n0.6,0.32,0,0,0\n0.6,0.32,0,5e-4,2e5\n0.6,0.32,0,1e-3,0\n")
    fmu = cm.package_load(SLAB, tmp_path / "g.fmu", gauges=csv)
    assert validate_fmu(str(fmu)) == []
    r = simulate_fmu(str(fmu), stop_time=1e-3, output_interval=2.5e-4)
    # Inverse-distance weights 0.2 / 0.8 (see tests/blast_model.rs), linear in time.
    assert r["load.top.pressure"][1] == pytest.approx(0.2 * 2.5e4 + 0.8 * 1e5, rel=1e-12)


def test_master_without_intermediate_update_equals_fmpy_driving_the_structure(charge, slab_fmu):
    """Held inputs: the master's coupled run = FMPy's simulate_fmu of the structure FMU with the
    load FMU's output table as input (sampled at the same communication points)."""
    fmu, _ = charge
    h, stop = 2e-5, 6e-4
    res = cm.cosimulate(slab_fmu, fmu, stop, h, intermediate=False)
    assert res.failure is None and res.discards == 0
    lr = simulate_fmu(str(fmu), stop_time=stop, output_interval=h)
    assert np.allclose(lr["time"], res.column("time"), rtol=0, atol=1e-15)
    # The master applied exactly the load FMU's values (the last point excepted: FMPy snaps its
    # last communication point to the stop time, an ulp away; no step starts from it).
    assert np.array_equal(lr["load.top.pressure"][:-1], res.column("applied.load.top.pressure")[:-1])
    sig = np.zeros(len(lr), dtype=[("time", float), ("load.top.pressure", float)])
    sig["time"], sig["load.top.pressure"] = res.column("time"), lr["load.top.pressure"]
    direct = simulate_fmu(str(slab_fmu), stop_time=stop, output_interval=h, input=sig)
    for name in ("damage.maxTrescaRatio", "energy.externalWork", "monitor.mid.displacement.y",
                 "load.top.normalDisplacement", "load.top.normalVelocity"):
        a, b = direct[name], res.column(name)
        # Bit-equal; the last step excepted, whose length FMPy computes from its snapped
        # stop time (an ulp apart): there round-off, 1e-12.
        bad = np.nonzero(a[:-1] != b[:-1])[0]
        assert len(bad) == 0, f"{name}: rows {bad} differ by {a[bad] - b[bad]}"
        assert a[-1] == pytest.approx(b[-1], rel=1e-12, abs=1e-300)
    assert res.column("energy.externalWork")[-1] > 0


def test_master_with_intermediate_update_equals_the_structure_driven_directly(charge, slab_fmu):
    """Intermediate update: in every subcycle the master refreshes the pressure from the load
    FMU at the subcycle's time. Driving the structure directly with the field's pressure
    computed in Python at the same times gives the same run, to round-off (the load FMU's
    time is reached by steps, Python's exp differs from Rust's by an ulp): 1e-9 relative."""
    fmu, field = charge
    h, stop = 1e-4, 6e-4
    res = cm.cosimulate(slab_fmu, fmu, stop, h, intermediate=True)
    assert res.failure is None
    assert res.callbacks > 5 * res.steps, "several subcycles per communication step"

    holder = {}

    def update(env, t, *args):
        holder["s"].set(["load.top.pressure"], [field_pressure(field, "top", t)])

    s = cm.Component(slab_fmu, "direct", intermediate=update)
    holder["s"] = s
    s_cols = list(s.outputs)
    try:
        s.init(0.0, stop)
        rows = [s.get(s.outputs)]
        t = 0.0
        while t < stop - 1e-15:
            s.set(["load.top.pressure"], [field_pressure(field, "top", t)])
            t = s.step(t, min(h, stop - t))
            rows.append(s.get(s.outputs))
    finally:
        s.free()
    direct = np.array(rows)
    mine = res.array()[:, 1:1 + direct.shape[1]]
    scale = np.maximum(np.abs(direct).max(axis=0), 1e-300)
    # The balance error is itself round-off (~1e-16): relative to its own size the two runs'
    # ulp-level pressure differences (thousands of quadrature terms summed) are O(1), so it is
    # compared on its absolute scale, 1e-12 (four orders above round-off, 1e10 below the 0.05 guard).
    b = s_cols.index("energy.balanceError")
    scale[b] = 1e-3
    err = np.abs(mine - direct).max(axis=0) / scale
    assert err.max() < 1e-9, [(c, e) for c, e in zip(res.columns[1:], err) if e > 1e-9]
    # And it is not the held-input run: refreshing matters for a pulse shorter than the step.
    held = cm.cosimulate(slab_fmu, fmu, stop, h, intermediate=False)
    w = res.columns.index("energy.externalWork")
    assert abs(held.array()[-1, w] / res.array()[-1, w] - 1) > 0.05


def test_a_discarded_step_is_retried_from_the_restored_state(tmp_path, slab_fmu):
    """A 100 GPa pressure from t = 0.201 ms makes the structure FMU unstable: a guard (energy
    balance or overlap) returns fmi3Discard. The master restores both FMUs' states and halves the step; a step
    short enough succeeds and continues bit-equally to a run that never failed; when even
    the smallest step is discarded, the run stops with the FMU's reason recorded."""
    csv = tmp_path / "spike.csv"
    csv.write_text("x,y,z,t,p\n0.6,0.5,0,0,0\n0.6,0.5,0,2.0e-4,0\n0.6,0.5,0,2.01e-4,1e11\n0.6,0.5,0,1e-3,1e11\n")
    fmu = cm.package_load(SLAB, tmp_path / "spike.fmu", gauges=csv)
    res = cm.cosimulate(slab_fmu, fmu, 6e-4, 1e-4, intermediate=True)
    assert res.discards >= 2
    assert res.retries[0] == (pytest.approx(2e-4), pytest.approx(5e-5))
    # The guard that acts is the energy balance or the overlap guard (particles driven into
    # each other by 100 GPa), whichever trips first; either names its cause.
    assert res.failure is not None and "fmi3Discard" in res.failure
    assert "energy" in res.failure or "overlap" in res.failure, res.failure
    times = res.column("time")
    assert times[2] == pytest.approx(2e-4) and len(times) >= 4, "a retried step succeeded"
    # Replay the successful steps without any failure: bit-equal rows.
    steps = np.diff(times)
    holder = {}
    load = cm.Component(fmu, "load")

    def update(env, t, *args):
        load.advance_to(t)
        holder["s"].set(["load.top.pressure"], load.get(["load.top.pressure"]))

    s = cm.Component(slab_fmu, "direct", intermediate=update)
    holder["s"] = s
    try:
        load.init(0.0, 6e-4)
        s.init(0.0, 6e-4)
        t = 0.0
        for k, hk in enumerate(steps):
            s.set(["load.top.pressure"], load.get(["load.top.pressure"]))
            t = s.step(t, hk)
            load.advance_to(t)
            row = s.get(s.outputs)
            assert np.array_equal(row, res.array()[k + 1, 1:1 + len(row)]), f"row at t = {t}"
    finally:
        s.free()
        load.free()


def test_ssd_connection_file_round_trips(charge, slab_fmu, tmp_path):
    fmu, _ = charge
    a, b = cm.Component(fmu, "load"), cm.Component(slab_fmu, "structure")
    try:
        conns = cm.connections_by_name(a, b)
    finally:
        a.free()
        b.free()
    assert conns == [("load", "load.top.pressure", "structure", "load.top.pressure")]
    ssd = cm.write_ssd(tmp_path / "SystemStructure.ssd", slab_fmu, fmu, conns, 1e-3, 1e-4)
    assert cm.read_ssd(ssd) == conns


def test_a_small_dask_sweep_records_every_scenario(tmp_path):
    """2 workers, 2 scenarios: two rows in grid order; a distributed row equals the same
    scenario run serially. A grid with a position out of the K-B range, or one far outside the
    scene, is refused before anything runs, with the scene and the positions named."""
    import dam_chain
    import sweep

    with pytest.raises(sweep.GridError) as e:
        sweep.run_sweep(SLAB, tmp_path / "bad", [0.5], [[0.6, 0.72], [0.6, 40.0], [5.0, 0.72]],
                        workers=2, stop=3e-4, step=2e-5)
    msg = str(e.value)
    assert str(SLAB) in msg and "(0.6, 40.0)" in msg and "outside the Kingery-Bulmash" in msg, msg
    assert "(5.0, 0.72)" in msg and "bounding box" in msg, msg
    assert "(0.6, 0.72)" not in msg, msg
    with pytest.raises(sweep.GridError, match="3 coordinates for a 2D scene"):
        sweep.run_sweep(SLAB, tmp_path / "bad3", [0.5], [[0.6, 0.72, 0.0]], workers=2, stop=3e-4)
    assert not (tmp_path / "bad" / "slab.fmu").exists(), "refused before packaging"

    rows, wall = sweep.run_sweep(SLAB, tmp_path, [0.5], [[0.6, 0.72], [0.3, 0.72]],
                                 workers=2, stop=3e-4, step=2e-5)
    assert [r["case"] for r in rows] == [0, 1]
    assert [r["status"] for r in rows] == ["ok", "ok"]
    for r in rows:
        assert r["t_reached_s"] == pytest.approx(3e-4) and r["peak_pressure_Pa"] > 1e6
        assert r["indicator"] in ("elastic", "damage", "breach") and r["wall_s"] > 0
    paths = sweep.write(rows, tmp_path)
    text = paths[0].read_text().splitlines()
    assert len(text) == 3 and text[0].startswith("case,scene,scene_hash,structure_token,load_token,charge_kg")
    structure = tmp_path / "slab.fmu"
    serial, _ = dam_chain.run_scenario(SLAB, structure, 0.5, [0.3, 0.72], False, tmp_path / "serial", 3e-4, 2e-5)
    for k in dam_chain.SUMMARY + ["peak_pressure_Pa", "max_tresca_ratio", "indicator"]:
        assert rows[1][k] == serial[k], k
