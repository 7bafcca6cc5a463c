#!/usr/bin/env python3
"""Two-way coupling with a gas model (issue 19.4): a confined explosion in the box of
examples/scenes/wall.toml, where the cavity's pressure is the scene's shock pulse plus a
quasi-static gas pressure that feels the walls move and vents.

    .venv/bin/python examples/gas_cavity.py                       # two-way vs one-way, 0.5 ms
    .venv/bin/python examples/gas_cavity.py --stop 1e-3 --charge 0.2 --vent 0.01 --out out/gas

The gas (in this master, no third FMU): ideal gas, adiabatic, in the cavity of volume
V = V0 − A·u_n (A the zone's area, u_n = load.cavity.normalDisplacement, positive along the
structure's outward normal, i.e. into the cavity: walls pushed out make u_n < 0 and V grow);
V0 = A_cav × thickness from the scene (the box's hole). Its pressure is p = p_ref (m/m0)^γ
(V0/V)^γ with p_ref = (γ − 1) Q W / V0 the quasi-static pressure of the charge's detonation
energy (Q = 4.52 MJ/kg TNT) spread over the cavity at t = 0, and it vents through an opening
of area A_v: choked flow ṁ = C_d A_v √(γ ρ p) (2/(γ+1))^((γ+1)/(2(γ−1))) while p/p_atm > 1.89,
subsonic (the isentropic nozzle formula) below. The structure gets the gauge pressure
p_shock(t) + p − p_atm, p_shock the scene's own history (the triangle pulse of wall.toml).

Coupling: explicit, with the structure's intermediate update: inside a communication step the
gas is advanced to each subcycle time with V extrapolated from the last communication point by
load.cavity.normalVelocity, and the pressure refreshed. One-way (`--one-way`, and the
comparison): V = V0 for ever (the gas does not see the walls move).

Step control: before each step the master saves the structure's FMU state and the gas state;
a step is rejected — both restored, the step halved — when the structure returns fmi3Discard
or when the gas volume changed by more than --max-dv (relative) over it, and grown back after.
The run reports the rejections; results.csv has time, V, the gas pressure, the outputs.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

import cosim_master as cm

ROOT = Path(__file__).resolve().parents[1]
WALL = ROOT / "examples" / "scenes" / "wall.toml"
Q_TNT = 4.52e6  # J/kg
P_ATM = 101_325.0


@dataclass
class Gas:
    """The cavity gas: mass ratio m/m0 (the state) and its constants."""
    v0: float
    p_ref: float
    vent: float
    gamma: float = 1.4
    cd: float = 0.6
    m: float = 1.0  # m/m0

    def pressure(self, v: float) -> float:
        """Absolute pressure (Pa) at volume v: p_ref (m/m0)^γ (V0/V)^γ, plus the ambient air."""
        return self.p_ref * (self.m * self.v0 / v) ** self.gamma + P_ATM

    def advance(self, v: float, dt: float, substeps: int = 8):
        """Venting over dt at volume v (explicit Euler on ln m, small substeps)."""
        if self.vent <= 0.0 or dt <= 0.0:
            return
        g = self.gamma
        for _ in range(substeps):
            p = self.pressure(v)
            # ρ = ρ_ref (m/m0)(V0/V), ρ_ref = W/V0 = p_ref/((γ−1) Q) the products' density at
            # t = 0; c = √(γ p/ρ); ṁ/m = C_d A_v c φ/V (φ the choked or subsonic flux factor).
            rho = self.p_ref / ((g - 1.0) * Q_TNT) * self.m * self.v0 / v
            c = math.sqrt(g * p / rho)
            ratio = p / P_ATM
            if ratio > ((g + 1) / 2) ** (g / (g - 1)):
                flux = (2 / (g + 1)) ** ((g + 1) / (2 * (g - 1)))
            elif ratio > 1.0:
                pr = 1.0 / ratio
                flux = math.sqrt(2 / (g - 1) * (pr ** (2 / g) - pr ** ((g + 1) / g)))
            else:
                return
            mdot_over_m = self.cd * self.vent * c * flux / v
            self.m *= math.exp(-mdot_over_m * dt / substeps)


@dataclass
class Run:
    columns: list[str]
    rows: list[list[float]] = field(default_factory=list)
    rejections: int = 0
    discards: int = 0
    failure: str | None = None

    def column(self, name: str) -> np.ndarray:
        return np.array([r[self.columns.index(name)] for r in self.rows])


def cavity(scene: Path) -> tuple[float, float, str]:
    """(V0 m³, zone area m², zone name) of the box's hole in a wall-like scene."""
    sc = tomllib.loads(scene.read_text())
    t = sc["scene"].get("thickness", 1.0)
    zone = sc["zone"][0]
    body = next(b for b in sc["body"] if b["name"] == zone["body"])
    (hx, hy) = body["mesh"]["hole"][1]
    return hx * hy * t, 2 * (hx + hy) * t, zone["name"]


def shock(scene: Path):
    """The scene's own history of its first zone (triangle or Friedlander), as p(t)."""
    h = tomllib.loads(scene.read_text())["zone"][0]["history"]
    (kind, v), = h.items()
    a = v.get("arrival", 0.0)
    if kind == "triangle":
        return lambda t: v["peak"] * max(0.0, 1.0 - (t - a) / v["duration"]) if t >= a else 0.0
    if kind == "friedlander":
        return lambda t: (v["peak"] * (1 - (t - a) / v["duration"]) * math.exp(-v["decay"] * (t - a) / v["duration"])
                          if 0.0 <= t - a <= v["duration"] else 0.0)
    raise ValueError(f"{scene}: history {kind} not supported here")


def run(structure_fmu: Path, scene: Path, stop: float, step: float, charge: float, vent: float,
        two_way: bool = True, max_dv: float = 0.02, min_step: float | None = None,
        schedule: list[float] | None = None) -> Run:
    """Couples the gas cavity with the structure FMU from 0 to `stop` on the communication grid
    `step`, rejecting (and halving) steps whose volume change exceeds `max_dv`. With `schedule`
    the steps are taken as given, in order, and never rejected (to replay a run's accepted
    steps)."""
    v0, area, zone = cavity(scene)
    p_shock = shock(scene)
    gas = Gas(v0=v0, p_ref=(1.4 - 1.0) * Q_TNT * charge / v0, vent=vent)
    min_step = step / 64 if min_step is None else min_step
    state = {"t0": 0.0, "v0": v0, "dvdt": 0.0, "error": None}
    pin = f"load.{zone}.pressure"
    un, vn = f"load.{zone}.normalDisplacement", f"load.{zone}.normalVelocity"

    def volume(t: float) -> float:
        return state["v0"] + state["dvdt"] * (t - state["t0"]) if two_way else v0

    def gauge(t: float) -> float:
        return p_shock(t) + gas.pressure(volume(t)) - P_ATM

    last = {"t": 0.0}

    def update(env, t, set_requested, get_allowed, finished, can_return_early, early_requested, early_time):
        try:
            gas.advance(volume(t), t - last["t"])
            last["t"] = t
            s.set([pin], [gauge(t)])
        except Exception as e:  # never across the C callback
            state["error"] = e

    s = cm.Component(structure_fmu, "structure", intermediate=update)
    res = Run(columns=["time", "volume", "gas_pressure", "applied"] + s.outputs)
    try:
        s.init(0.0, stop)
        s.set([pin], [gauge(0.0)])
        res.rows.append([0.0, v0, gas.pressure(v0) - P_ATM, gauge(0.0)] + s.get(s.outputs))
        t, h_try, k = 0.0, step, 0
        while t < stop - 1e-12 * stop:
            grid = min((k + 1) * step, stop)
            h = grid - t if grid - t <= h_try * (1 + 1e-9) else h_try
            if schedule is not None:
                h = schedule[len(res.rows) - 1]
            saved = (s.fmu.getFMUState(), gas.m, dict(state), last["t"])
            rejected = False
            try:
                s.step(t, h)
                if state["error"] is not None:
                    raise cm.CosimError(f"gas model failed inside the step: {state['error']}")
                u, v = s.get([un, vn])
                v_new = v0 - area * u
                if schedule is None and two_way and abs(v_new - state["v0"]) > max_dv * state["v0"]:
                    rejected = True
            except FMICallException as e:
                if e.status != cm.DISCARD:
                    raise cm.CosimError(f"structure FMU failed at t = {t} s: {e}")
                res.discards += 1
                rejected = True
            if rejected:
                s.fmu.setFMUState(saved[0])
                gas.m, last["t"] = saved[1], saved[3]
                state.update(saved[2])
                s.fmu.freeFMUState(saved[0])
                res.rejections += 1
                if h / 2 < min_step:
                    raise cm.CosimError(f"step rejected at t = {t} s even with h = {h} s")
                h_try = h / 2
                continue
            s.fmu.freeFMUState(saved[0])
            gas.advance(volume(t + h), t + h - last["t"])
            last["t"] = t = t + h
            if abs(t - grid) <= 1e-12 * stop or (schedule is not None and t >= grid - 1e-12 * stop):
                t, k = grid, k + 1
            state.update(t0=t, v0=v_new, dvdt=-area * v)
            res.rows.append([t, volume(t), gas.pressure(volume(t)) - P_ATM, gauge(t)] + s.get(s.outputs))
            h_try = min(2 * h, step)
    except cm.CosimError as e:
        res.failure = str(e)
    finally:
        s.free()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", type=Path, default=WALL)
    ap.add_argument("--stop", type=float, default=5e-4)
    ap.add_argument("--step", type=float, default=2e-5)
    ap.add_argument("--charge", type=float, default=0.1, help="TNT mass whose energy fills the cavity (kg)")
    ap.add_argument("--vent", type=float, default=0.005, help="vent area (m²)")
    ap.add_argument("--max-dv", type=float, default=0.02, help="largest relative volume change per step")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "gas_cavity")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    fmu = cm.package_structure(a.scene, a.out / f"{a.scene.stem}.fmu")
    runs = {}
    for name, two in (("two_way", True), ("one_way", False)):
        r = runs[name] = run(fmu, a.scene, a.stop, a.step, a.charge, a.vent, two, a.max_dv)
        with open(a.out / f"{name}.csv", "w") as f:
            f.write(",".join(r.columns) + "\n")
            for row in r.rows:
                f.write(",".join(repr(float(x)) for x in row) + "\n")
        zone = cavity(a.scene)[2]
        print(f"{name}: t = {r.rows[-1][0]:.4g} s, V = {r.rows[-1][1]:.5g} m³, gas gauge pressure "
              f"{r.rows[-1][2] / 1e6:.4g} MPa, normal displacement {r.column(f'load.{zone}.normalDisplacement')[-1]:.4g} m, "
              f"fragments {r.column('fragments.count')[-1]:.0f}, rejections {r.rejections} (discards {r.discards})"
              + (f", FAILED: {r.failure}" if r.failure else ""))
    return 0 if all(r.failure is None for r in runs.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
