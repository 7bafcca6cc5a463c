#!/usr/bin/env python3
"""Drive the demfem FMU of a scene with FMPy through its blast pressure history (the scene's own
history of its first zone, of whatever kind, or a Friedlander pulse given by options):
build the FMU (`demfem package`), simulate it with the pressure on every load zone, print the
damage and fragment metrics over time and save a plot of them.

    .venv/bin/python examples/fmpy_blast.py                        # the wall scene, its own blast
    .venv/bin/python examples/fmpy_blast.py SCENE.toml --peak 600e6 --duration 1e-4 --out out/blast.png

FMPy holds each input constant over a communication step (it sets it at the left point), so
the step must be small against the pulse duration: by default it is the scene's output
interval, refined to at most a twentieth of the pulse.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_SCENE = ROOT / "examples" / "scenes" / "wall.toml"

DAMAGE = ["damage.convertedFraction", "damage.brokenBondFraction", "damage.maxTrescaRatio"]
FRAGMENTS = ["fragments.count", "fragments.largestMass", "fragments.ejectedMass", "fragments.maxSpeed",
             "fragments.kineticEnergy"]
ENERGY = ["energy.kinetic", "energy.strain", "energy.externalWork", "energy.dissipated"]


def friedlander(t, peak, duration, decay, arrival):
    """p(t) = peak (1 - τ/t_d) exp(-b τ/t_d), τ = t - t_a in [0, t_d]; 0 elsewhere (Pa)."""
    tau = np.asarray(t, dtype=float) - arrival
    s = tau / duration
    return np.where((tau >= 0) & (tau <= duration), peak * (1 - s) * np.exp(-decay * s), 0.0)


def pressure(kind: str, h: dict, t) -> np.ndarray:
    """p(t) (Pa) of a scene history of `kind` (the shapes of src/load/mod.rs: friedlander,
    triangle with its rise, step, cos_bell, table)."""
    t = np.asarray(t, dtype=float)
    if kind == "friedlander":
        return friedlander(t, h["peak"], h["duration"], h.get("decay", 0.0), h.get("arrival", 0.0))
    if kind == "triangle":
        tau, rise, d = t - h.get("arrival", 0.0), h.get("rise", 0.0), h["duration"]
        up = np.where(rise > 0, h["peak"] * tau / (rise if rise > 0 else 1.0), h["peak"])
        down = h["peak"] * (1 - (tau - rise) / d)
        return np.where(tau < 0, 0.0, np.where(tau < rise, up, np.where(tau <= rise + d, down, 0.0)))
    if kind == "step":
        return np.where(t >= h.get("arrival", 0.0), h["value"], 0.0)
    if kind == "cos_bell":
        tau, w = t - h.get("arrival", 0.0), h["width"]
        return np.where((tau >= 0) & (tau <= w), h["peak"] * 0.5 * (1 - np.cos(2 * np.pi * tau / w)), 0.0)
    if kind == "table":
        pts = np.asarray(h["points"], dtype=float)
        inside = (t >= pts[0, 0]) & (t <= pts[-1, 0])
        return np.where(inside, np.interp(t, pts[:, 0], pts[:, 1]), 0.0)
    raise ValueError(f"unknown history kind {kind!r}")


def breakpoints(kind: str, h: dict, stop: float) -> tuple[float, float, list[float]]:
    """(start, end, kinks) of a history: where it leaves zero, where it ends, its corners."""
    a = h.get("arrival", 0.0)
    if kind == "friedlander":
        return a, a + h["duration"], [a, a + h["duration"]]
    if kind == "triangle":
        r = h.get("rise", 0.0)
        return a, a + r + h["duration"], [a, a + r, a + r + h["duration"]]
    if kind == "cos_bell":
        return a, a + h["width"], [a, a + h["width"]]
    if kind == "table":
        ts = [p[0] for p in h["points"]]
        return ts[0], ts[-1], ts
    return a, stop, [a]


def scene_blast(scene: dict) -> tuple[str, dict]:
    """The history of the scene's first zone that has one, as (kind, parameters); a
    Friedlander pulse of 1 MPa over a tenth of the run when no zone has one."""
    for z in scene.get("zone", []):
        for kind, h in z.get("history", {}).items():
            return kind, dict(h)
    return "friedlander", {"peak": 1e6, "duration": scene["scene"]["end_time"] / 10, "decay": 1.0, "arrival": 0.0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", type=Path, default=DEFAULT_SCENE, help="scene file (TOML)")
    ap.add_argument("--peak", type=float, help="peak overpressure (Pa); default: the scene's blast")
    ap.add_argument("--duration", type=float, help="positive-phase duration (s)")
    ap.add_argument("--decay", type=float, help="Friedlander decay coefficient")
    ap.add_argument("--arrival", type=float, help="arrival time (s)")
    ap.add_argument("--stop", type=float, help="stop time (s); default: the scene's end_time")
    ap.add_argument("--step", type=float, help="communication step (s)")
    ap.add_argument("--demfem", type=Path, default=ROOT / "target" / "release" / "demfem", help="the demfem binary")
    ap.add_argument("--fmu", type=Path, help="FMU to build (default fmu/build/<scene>.fmu)")
    ap.add_argument("--out", type=Path, help="plot (PNG; default out/fmpy_blast/<scene>.png)")
    ap.add_argument("--rows", type=int, default=12, help="rows of the printed table")
    a = ap.parse_args(argv)

    from fmpy import read_model_description, simulate_fmu

    scene = tomllib.loads(a.scene.read_text())
    name = scene["scene"]["name"]
    fmu = a.fmu or ROOT / "fmu" / "build" / f"{name}.fmu"
    if not a.demfem.exists():
        print(f"error: {a.demfem} not found: run `cargo build --release` first", file=sys.stderr)
        return 2
    r = subprocess.run([str(a.demfem), "package", str(a.scene), "-o", str(fmu)], capture_output=True, text=True)
    if r.returncode != 0:
        print(r.stderr, file=sys.stderr, end="")
        return 2
    print(r.stdout, end="")

    md = read_model_description(str(fmu))
    kind, blast = scene_blast(scene)
    given = {k: getattr(a, k) for k in ("peak", "duration", "decay", "arrival") if getattr(a, k) is not None}
    if given:
        # Options give a Friedlander pulse; what they leave out comes from the scene's history.
        base = {"peak": blast.get("peak", blast.get("value", 1e6)),
                "duration": blast.get("duration", blast.get("width", scene["scene"]["end_time"] / 10)),
                "decay": blast.get("decay", 1.0), "arrival": blast.get("arrival", 0.0)}
        kind, blast = "friedlander", dict(base, **given)
    stop = a.stop or scene["scene"]["end_time"]
    start, end, kinks = breakpoints(kind, blast, stop)
    step = a.step or min(scene["scene"]["output_interval"], max(end - start, 1e-12) / 20)
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        print(f"note: scene {name} has no load zone; running without input")
    eps = 1e-9 * max(end - start, step)
    t = np.concatenate([[0.0], kinks, [k - eps for k in kinks if k - eps > 0],
                        np.linspace(start, min(end, stop), 400), [stop * 1.01]])
    t = np.unique(t[t >= 0])
    sig = np.zeros(len(t), dtype=[("time", float)] + [(i, float) for i in inputs])
    sig["time"] = t
    p = pressure(kind, blast, t)
    for i in inputs:
        sig[i] = p
    impulse = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))
    print(f"{kind} blast on {', '.join(inputs) or '(no zone)'}: "
          + ", ".join(f"{k} {v:.4g}" for k, v in blast.items() if isinstance(v, (int, float)))
          + f"; impulse {impulse:.4g} Pa s; communication step {step:.4g} s to {stop:.4g} s")

    wall = time.perf_counter()
    res = simulate_fmu(str(fmu), stop_time=stop, output_interval=step, input=sig if inputs else None)
    wall = time.perf_counter() - wall

    cols = DAMAGE + FRAGMENTS + ["energy.kinetic"]
    print(f"\n{'time (s)':>10} {'p (Pa)':>10} " + " ".join(f"{c[:13] if c.startswith('energy') else c.split('.', 1)[1][:13]:>13}" for c in cols))
    idx = np.unique(np.linspace(0, len(res) - 1, a.rows).round().astype(int))
    for i in idx:
        p_i = np.interp(res["time"][i], sig["time"], sig[inputs[0]]) if inputs else 0.0
        print(f"{res['time'][i]:10.3e} {p_i:10.4g} " + " ".join(f"{res[c][i]:13.6g}" for c in cols))
    print(f"\n{len(res) - 1} communication steps, {int(res['solver.substeps'][1:].sum())} subcycles, "
          f"wall time {wall:.2f} s; final energy balance error {res['energy.balanceError'][-1]:.3e}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    tt = res["time"] * 1e3
    for i in inputs:
        ax[0].plot(tt, res[i] / 1e6 if i in res.dtype.names else np.interp(res["time"], sig["time"], sig[i]) / 1e6,
                   drawstyle="steps-post", label=f"{i} (held)")
    ax[0].plot(t * 1e3, p / 1e6, "k:", lw=0.8, label=kind)
    ax[0].set_ylabel("pressure (MPa)")
    for c in DAMAGE:
        ax[1].plot(tt, res[c], label=c)
    ax[1].set_ylabel("damage (1)")
    for c, unit in zip(FRAGMENTS, ["", " (kg)", " (kg)", " (m/s)", " (J)"]):
        ax[2].plot(tt, res[c], label=c + unit)
    ax[2].set_ylabel("fragments")
    for c in ENERGY:
        ax[3].plot(tt, res[c], label=c)
    ax[3].set_ylabel("energy (J)")
    ax[3].set_xlabel("time (ms)")
    for x in ax:
        x.grid(alpha=0.3)
        x.legend(fontsize=8, loc="best")
    fig.suptitle(f"demfem FMU '{name}' under a {kind} blast (FMPy)")
    fig.tight_layout()
    out = a.out or ROOT / "out" / "fmpy_blast" / f"{name}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    print(f"plot: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
