"""The paper's cases (examples/scenes/tunnel.toml, dam.toml) as FMUs under FMPy's simulate_fmu.

Default run: short copies of the scenes (tunnel 0.32 ms: the box breaks; dam 1 ms: the crest's
discrete region grows), a few seconds each. `-m slow` (make cases-fmu) runs the full scenes.

Two checks per scene:
- the FMU equals the CLI bit for bit for the same pressure history. The history is a constant
  power-of-two pressure from t = 0, the one history FMPy (input set at the left point of each
  communication step and held) and the CLI (the history averaged over each subcycle's window)
  see identically (see test_fmu.py);
- the scene's own blast, the 600 MPa triangle, given to FMPy as a table: damage > 0 and
  |energy.balanceError| ≤ 0.05 (docs/design.md / docs/verification.md FEM-EN-2's hard limit), and the
  outputs equal the CLI's to round-off. FMPy holds an input over a communication step, the
  CLI averages its history over each subcycle's window [t − Δt/2, t + Δt/2]. So FMPy gets
  communication steps h ≤ t_d/20 (below the stable step: one subcycle per step), the table
  holds on step k the triangle's mean over [t_k − h/2, t_k + h/2], and the CLI runs the same
  scene with the fixed step `solver.dt = h`: the same loads at the same times.
"""

import math
import re
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from helpers import ROOT, package, run_cli, scene_toml

# FMU–CLI agreement under the blast table (relative to each column's largest value): round-off
# of the load averages, amplified at most a few thousand times by the run.
TOL = 1e-9

CASES = {
    # scene: (short end time, constant test pressure)
    "tunnel": (3.2e-4, 2.0**22),
    "dam": (1.0e-3, 2.0**27),
}


def scene_copy(name: str, out: Path, end: float, history: str | None = None,
               dt: float | None = None) -> Path:
    text = (ROOT / "examples" / "scenes" / f"{name}.toml").read_text()
    text, n = re.subn(r"^end_time\s*=.*$", f"end_time = {end!r}", text, flags=re.M)
    assert n == 1
    if dt is not None:
        text, n = re.subn(r"^\[solver\]$", f"[solver]\ndt = {dt!r}", text, flags=re.M)
        assert n == 1
    if history is not None:
        text, n = re.subn(r"^history\s*=.*$", f"history = {history}", text, flags=re.M)
        assert n == 1
    out.write_text(text)
    return out


def triangle_table(peak: float, duration: float, h: float, stop: float, name: str) -> np.ndarray:
    """FMPy input: on each communication step [t_k, t_k + h] the mean of the triangle
    p = peak (1 − t/t_d) on [0, t_d] over [t_k − h/2, t_k + h/2], the window the CLI averages
    over for its force at t_k when its step is h (piecewise constant: each level is repeated at
    the end of its step, and the next level starts at the same time)."""
    def cumulative(t):
        t = np.clip(t, 0.0, duration)
        return peak * (t - t * t / (2.0 * duration))

    n = int(np.ceil(duration / h)) + 1
    rows = []
    for k in range(n):
        a, b = k * h, (k + 1) * h
        mean = (cumulative(a + 0.5 * h) - cumulative(a - 0.5 * h)) / (min(a + 0.5 * h, b) - max(a - 0.5 * h, 0.0))
        rows += [(a, mean), (b, mean)]
    rows.append((rows[-1][0], 0.0))
    rows.append((stop * 1.01, 0.0))
    sig = np.zeros(len(rows), dtype=[("time", float), (name, float)])
    sig["time"] = [r[0] for r in rows]
    sig[name] = [r[1] for r in rows]
    return sig


def check_case(name: str, end: float, pressure: float, tmp_path: Path, tol_fracture: float = TOL):
    # 1. Same history, bit for bit.
    scene = scene_copy(name, tmp_path / f"{name}_const.toml", end, f"{{ step = {{ value = {pressure!r} }} }}")
    cli = run_cli(scene, tmp_path / "cli_const")
    fmu = package(scene, tmp_path / f"{name}.fmu")
    md = read_model_description(str(fmu))
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    assert inputs == [f"load.{scene_toml(scene)['zone'][0]['name']}.pressure"]
    sig = np.array([(0.0, pressure), (1.0, pressure)], dtype=[("time", float), (inputs[0], float)])
    r = simulate_fmu(str(fmu), input=sig, output_interval=float(md.defaultExperiment.stepSize))
    assert len(r) == len(cli)
    np.testing.assert_array_equal(r["time"], cli["time"])
    for col in cli.dtype.names[1:]:
        got = r[col[:-3]][:, int(col[-2]) - 1] if col.endswith("]") else r[col]
        np.testing.assert_array_equal(got, cli[col], err_msg=col)
    damage = cli["damage.convertedFraction"][-1] + cli["damage.brokenBondFraction"][-1]
    assert damage > cli["damage.convertedFraction"][0], f"{name}: no damage beyond the initial state"
    assert np.all(np.abs(cli["energy.balanceError"]) <= 0.05)

    # 2. The scene's own blast as an FMPy input table.
    hist = next(iter(scene_toml(ROOT / "examples" / "scenes" / f"{name}.toml")["zone"][0]["history"].items()))
    assert hist[0] == "triangle"
    peak, duration = hist[1]["peak"], hist[1]["duration"]
    # Communication steps of a twentieth of the pulse (docs/verification.md §4.5: Δt ≤ t_d/20),
    # below the stable step, so the FMU takes one subcycle of h per step; the CLI takes the
    # same fixed step.
    dt_out = scene_toml(ROOT / "examples" / "scenes" / f"{name}.toml")["scene"]["output_interval"]
    h = dt_out / math.ceil(dt_out / (duration / 20.0))
    fmu = package(scene_copy(name, tmp_path / f"{name}_blast.toml", end), tmp_path / f"{name}_blast.fmu")
    cli = run_cli(scene_copy(name, tmp_path / f"{name}_blast_dt.toml", end, dt=h), tmp_path / "cli_blast")
    sig = triangle_table(peak, duration, h, end, inputs[0])
    r = simulate_fmu(str(fmu), input=sig, output_interval=h, stop_time=end)
    damage = r["damage.convertedFraction"][-1] + r["damage.brokenBondFraction"][-1]
    assert damage > r["damage.convertedFraction"][0], f"{name}: no damage from the blast"
    assert np.all(np.isfinite(r["energy.balanceError"]))
    assert np.max(np.abs(r["energy.balanceError"])) <= 0.05
    # The same rows: the FMU's at the CLI's output times.
    idx = np.searchsorted(r["time"], cli["time"] - 1e-12)
    np.testing.assert_allclose(r["time"][idx], cli["time"], rtol=1e-12, atol=1e-15)
    diffs = {}
    for col in ("energy.externalWork", "energy.kinetic", "damage.convertedFraction",
                "damage.brokenBondFraction", "fragments.ejectedMass"):
        a, b = r[col][idx], cli[col]
        diffs[col] = float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))
    print(f"{name}: max relative FMU–CLI difference over the run: " +
          ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()))
    # The loads are equal up to the round-off of two averaging formulas (Python's and the
    # CLI's), the steps are the same: the work of the loads agrees to round-off, and so does
    # everything else until fracture thresholds (bond strengths, the conversion trigger) turn
    # round-off into a different crack path (`tol_fracture`).
    assert diffs["energy.externalWork"] <= TOL, diffs
    assert all(v <= tol_fracture for v in diffs.values()), diffs


@pytest.mark.parametrize("name", sorted(CASES))
def test_case_fmu_equals_cli_short(name, tmp_path):
    end, p = CASES[name]
    check_case(name, end, p, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_case_fmu_equals_cli_full(name, tmp_path):
    end = scene_toml(ROOT / "examples" / "scenes" / f"{name}.toml")["scene"]["end_time"]
    # Over the full runs the fragments of the tunnel's box hit the lining (from 1 ms): the crack
    # paths of the two runs part from round-off on, and the damage outputs differ by a few
    # per cent (measured: 2.1 % in convertedFraction at most); the dam's stay at round-off.
    check_case(name, end, CASES[name][1], tmp_path, tol_fracture=0.05)
