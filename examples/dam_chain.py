#!/usr/bin/env python3
"""Dam-safety scenario chain: charge scenario → load model → dam FMU → damage and fragment
metrics → a downstream indicator → a results table and a plot.

    .venv/bin/python examples/dam_chain.py                # dam.toml, 100 kg surface burst on the crest
    .venv/bin/python examples/dam_chain.py examples/scenes/slab.toml   # 0.5 kg 0.6 m above the slab
    .venv/bin/python examples/dam_chain.py SCENE.toml --charge 10 --position 0,30,0 --surface --out out/dam_chain

1. Scenario: TNT-equivalent mass, centre, free-air or surface burst.
2. Load model: `demfem package-load` (Kingery–Bulmash, one pressure history per load zone of
   the scene, area-weighted over the zone's faces) → load FMU.
3. Structure: the scene's FMU (`demfem package`), coupled to the load FMU by
   examples/cosim_master.py with intermediate update (pressures refreshed every subcycle).
4. Metrics: at the end, damage.convertedFraction, damage.brokenBondFraction,
   fragments.count/largestMass/ejectedMass/maxSpeed/kineticEnergy; over the run, the largest
   damage.maxTrescaRatio and the peak pressure applied.
5. Indicator (documented, deliberately simple; thresholds are options; `indicator()`):
   - `breach`  : with the FMU's spatial outputs, a zone's `load.<zone>.breach` set by the
                 blast (damage from the loaded face through the thickness under the zone);
                 where it was set at t = 0 already, or without them, the global rule:
                 convertedFraction ≥ --breach-fraction (default 0.05) AND
                 ejectedMass ≥ --breach-mass (default 1 % of the structure's mass, from the
                 scene's bodies: density × volume; 2D: × thickness) — material has both failed
                 and left the structure;
   - `damage`  : some element converted or some bond broke, below the breach thresholds;
   - `elastic` : nothing converted (max Tresca ratio below the switch ratio).
   All three count what the blast adds: the fractions and the ejected mass at t = 0 (a
   scene's `discrete_region`, converted before any load) are subtracted first.
   With the charge at the crest, this is a crest-breach flag. The FMU's metrics are global:
   the ejected mass is not filtered by position, so "near the crest" rests on where the
   charge is, not on where the fragments come from.
6. Output: OUT/scenario.csv (time series), OUT/summary.csv (one row), OUT/chain.png.
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import time as _time
import tomllib
from pathlib import Path

import cosim_master as cm  # the script's folder is on the path (python examples/dam_chain.py)

ROOT = Path(__file__).resolve().parents[1]
DAM = ROOT / "examples" / "scenes" / "dam.toml"
SLAB = ROOT / "examples" / "scenes" / "slab.toml"

SUMMARY = ["damage.convertedFraction", "damage.brokenBondFraction", "fragments.count", "fragments.largestMass",
           "fragments.ejectedMass", "fragments.maxSpeed", "fragments.kineticEnergy"]


# Each shipped scene's default charge (kg TNT), centre (m) and burst: the slab's 0.6 m above
# its mid-span (free air), the dam's car bomb with its centre 0.5 m above the crest centre
# (surface burst; see the header of dam.toml for how this compares with the scene's own load).
DEFAULTS = {
    "slab": (0.5, [0.6, 0.72], False),
    "dam": (100.0, [0.0, -1.5, 30.5], True),
}


def default_scene() -> Path:
    return DAM if DAM.exists() else SLAB


def same_file(a: Path, b: Path) -> bool:
    """Whether two paths name the same file, whatever their spelling (relative, absolute)."""
    try:
        return Path(a).resolve() == Path(b).resolve()
    except OSError:
        return False


def scene_defaults(scene: Path):
    """(charge, position, surface burst) for a shipped scene; None for any other scene."""
    for path in (SLAB, DAM):
        if same_file(scene, path):
            return DEFAULTS[path.stem]
    return None


def structure_mass(scene: Path) -> float:
    """Mass of the scene's bodies (kg) from their meshes' nominal volumes (generators with a
    size; Gmsh meshes and the arch dam from `demfem check`)."""
    sc = tomllib.loads(scene.read_text())
    dim = sc["scene"]["dimension"]
    t = sc["scene"].get("thickness", 1.0) if dim == 2 else 1.0
    rho = {m["name"]: m["density"] for m in sc.get("material", [])}
    total = 0.0
    for b in sc.get("body", []):
        m = b["mesh"]
        if m.get("generator") in ("rectangle", "box"):
            v = math.prod(m["size"])
            if "hole" in m:
                v -= math.prod(m["hole"][1])
        elif m.get("generator") == "annulus":
            v = math.pi * (m["outer_radius"] ** 2 - m["inner_radius"] ** 2)
        else:
            return checked_mass(scene)
        total += rho[b["material"]] * v * (t if dim == 2 else 1.0)
    return total


def checked_mass(scene: Path) -> float:
    """The model's mass as `demfem check` reports it (Gmsh meshes, the arch dam); NaN when the
    binary is missing or says nothing."""
    exe = ROOT / "target" / "release" / "demfem"
    try:
        out = subprocess.run([str(exe), "check", str(scene)], capture_output=True, text=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return float("nan")
    m = re.search(r"mass ([0-9.eE+-]+) kg", out)
    return float(m.group(1)) if m else float("nan")


def zone_names(m: dict) -> list[str]:
    """The load zones whose spatial damage outputs (`load.<zone>.breach`, issue 19.3) are in `m`."""
    return [k[len("load."):-len(".breach")] for k in m if k.startswith("load.") and k.endswith(".breach")]


def indicator(m: dict, breach_fraction: float, breach_mass: float, initial: dict | None = None) -> str:
    """The downstream class of the metrics `m` at the end of a run. `initial` holds the
    metrics at t = 0: what a scene converts before any load (`discrete_region`) or has broken
    already is not damage; only what the blast adds counts.

    With the FMU's spatial outputs (`load.<zone>.breach`, `damageDepth`): `breach` when some
    zone's through-thickness flag is set at the end and was not at t = 0 (damage from the
    loaded face through to the opposite free face, under the zone); when it was set at t = 0
    already (a pre-converted region spanning the thickness, as dam.toml's crest sphere), the
    flag cannot tell and the global rule below decides. Without them (older FMUs): `breach`
    when convertedFraction ≥ breach_fraction and ejectedMass ≥ breach_mass (global)."""
    base = initial or {}
    converted = m["damage.convertedFraction"] - base.get("damage.convertedFraction", 0.0)
    broken = m["damage.brokenBondFraction"] - base.get("damage.brokenBondFraction", 0.0)
    ejected = m["fragments.ejectedMass"] - base.get("fragments.ejectedMass", 0.0)
    zones = zone_names(m)
    spatial = [z for z in zones if base.get(f"load.{z}.breach", 0.0) < 0.5]
    if any(m[f"load.{z}.breach"] >= 0.5 for z in spatial):
        return "breach"
    if (not spatial) and converted >= breach_fraction and ejected >= breach_mass:
        return "breach"
    deeper = any(m[f"load.{z}.damageDepth"] > base.get(f"load.{z}.damageDepth", 0.0) for z in zones)
    # Fractions are sums of element volumes over a total: their round-off is ~1e-15.
    if converted > 1e-12 or broken > 1e-12 or deeper:
        return "damage"
    return "elastic"


def run_scenario(scene: Path, structure_fmu: Path, mass: float, position, surface: bool, workdir: Path,
                 stop: float | None = None, step: float | None = None, breach_fraction: float = 0.05,
                 breach_mass: float | None = None, clamp: bool = False) -> tuple[dict, "cm.Result"]:
    """One scenario of the chain; returns (summary row, co-simulation result). Raises on a
    bad scenario (e.g. a scaled distance out of the K-B range without --clamp)."""
    workdir.mkdir(parents=True, exist_ok=True)
    load = cm.package_load(scene, workdir / "load.fmu", mass, position, surface, clamp=clamp)
    if breach_mass is None:
        breach_mass = 0.01 * structure_mass(scene)
    return run_fmus(scene.stem, structure_fmu, load, mass, position, surface, stop, step,
                    breach_fraction, breach_mass)


def run_fmus(scene_name: str, structure_fmu: Path, load_fmu: Path, mass: float, position, surface: bool,
             stop: float | None, step: float | None, breach_fraction: float, breach_mass: float,
             set_charge: bool = False) -> tuple[dict, "cm.Result"]:
    """One scenario from the two FMUs alone (no scene, no demfem binary: what a sweep's
    worker runs). With `set_charge` the load FMU is a parameterised one and the charge goes in
    as its parameters charge.mass, charge.x|y|z, charge.burst; a charge it refuses (mass ≤ 0,
    inside the structure, scaled distance out of range) is a failed row with its reason."""
    t0 = _time.perf_counter()
    de = cm.read_model_description(str(structure_fmu)).defaultExperiment
    stop = stop or float(de.stopTime)
    step = step or float(de.stepSize)
    params = None
    if set_charge:
        p = list(position) + [0.0] * (3 - len(position))
        params = {"charge.mass": mass, "charge.x": p[0], "charge.y": p[1], "charge.z": p[2],
                  "charge.burst": 1 if surface else 0}
    res = cm.cosimulate(structure_fmu, load_fmu, stop, step, intermediate=True, load_parameters=params)
    row = {
        "scene": scene_name, "charge_kg": mass, "x": position[0], "y": position[1],
        "z": position[2] if len(position) > 2 else 0.0, "burst": "surface" if surface else "free_air",
        "stop_s": stop, "step_s": step,
    }
    if not res.rows:
        row.update(status="failed", message=res.failure or "no output", discards=res.discards,
                   wall_s=_time.perf_counter() - t0)
        return row, res
    last = dict(zip(res.columns, res.rows[-1]))
    first = dict(zip(res.columns, res.rows[0]))  # the state at t = 0, before any load
    arr = res.array()
    pcols = [i for i, c in enumerate(res.columns) if c.startswith("applied.")]
    row.update({
        "t_reached_s": last["time"],
        "peak_pressure_Pa": float(arr[:, pcols].max()) if pcols else 0.0,
        "max_tresca_ratio": float(arr[:, res.columns.index("damage.maxTrescaRatio")].max()),
    })
    row.update({k: last[k] for k in SUMMARY})
    row["initial_convertedFraction"] = first["damage.convertedFraction"]
    row["added_convertedFraction"] = last["damage.convertedFraction"] - first["damage.convertedFraction"]
    zones = zone_names(last)
    if zones:
        row["damage_depth_m"] = max(last[f"load.{z}.damageDepth"] for z in zones)
        row["initial_damage_depth_m"] = max(first[f"load.{z}.damageDepth"] for z in zones)
        row["damaged_volume_m3"] = sum(last[f"load.{z}.damagedVolume"] for z in zones)
        row["breach_zones"] = " ".join(z for z in zones if last[f"load.{z}.breach"] >= 0.5
                                       and first[f"load.{z}.breach"] < 0.5)
    row["indicator"] = (indicator(last, breach_fraction, breach_mass, first) if not math.isnan(breach_mass)
                        else "unknown")
    row["discards"] = res.discards
    row["status"] = "ok" if res.failure is None else "failed"
    row["message"] = res.failure or ""
    row["wall_s"] = _time.perf_counter() - t0
    return row, res


def write_table(rows: list[dict], path: Path):
    cols = list(rows[0].keys())
    for r in rows[1:]:
        cols += [k for k in r if k not in cols]
    with open(path, "w") as f:
        f.write(",".join(cols) + "\n")
        for r in rows:
            f.write(",".join(_fmt(r.get(c, "")) for c in cols) + "\n")


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v)
    s = " | ".join(x.strip() for x in str(v).splitlines() if x.strip())  # one line per row
    return '"' + s.replace('"', "'") + '"' if "," in s else s


def plot(res: "cm.Result", row: dict, path: Path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t = res.column("time") * 1e3
    fig, ax = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for c in res.columns:
        if c.startswith("applied."):
            ax[0].plot(t, res.column(c) / 1e6, label=c.removeprefix("applied."))
    ax[0].set_ylabel("pressure (MPa)")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, res.column("damage.convertedFraction"), label="converted fraction")
    ax[1].plot(t, res.column("damage.maxTrescaRatio"), label="max Tresca ratio")
    ax[1].legend(fontsize=8)
    ax[2].plot(t, res.column("fragments.ejectedMass"), label="ejected mass (kg)")
    ax[2].plot(t, res.column("fragments.count"), label="fragments")
    ax[2].legend(fontsize=8)
    ax[2].set_xlabel("time (ms)")
    fig.suptitle(f"{row['scene']}: {row['charge_kg']} kg TNT at ({row['x']}, {row['y']}, {row['z']}), "
                 f"{row['burst']} -> {row['indicator']}")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", type=Path, default=None, help="scene (default: dam.toml if present, else slab.toml)")
    ap.add_argument("--charge", type=float, default=None,
                    help="TNT-equivalent mass (kg); default: the scene's (slab 0.5, dam 100)")
    ap.add_argument("--position", default=None,
                    help="charge centre X,Y[,Z] (m); default: the scene's (slab: 0.6 m above its centre, "
                         "dam: on its crest centre)")
    ap.add_argument("--surface", action="store_true", default=None,
                    help="hemispherical surface burst (default: the scene's; free air for other scenes)")
    ap.add_argument("--stop", type=float, help="stop time (s)")
    ap.add_argument("--step", type=float, help="communication step (s)")
    ap.add_argument("--breach-fraction", type=float, default=0.05)
    ap.add_argument("--breach-mass", type=float, help="kg (default: 1 %% of the structure's mass)")
    ap.add_argument("--clamp", action="store_true", help="clamp out-of-range scaled distances (with a warning)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "dam_chain")
    a = ap.parse_args(argv)
    scene = a.scene or default_scene()
    if not scene.is_file():
        ap.error(f"scene {scene}: no such file")
    defaults = scene_defaults(scene)
    if defaults is None and (a.position is None or a.charge is None):
        ap.error(f"scene {scene}: --charge and --position are required for scenes other than "
                 f"{SLAB.name} and {DAM.name}")
    charge = a.charge if a.charge is not None else defaults[0]
    pos = [float(x) for x in a.position.split(",")] if a.position is not None else defaults[1]
    surface = a.surface if a.surface is not None else (defaults[2] if defaults else False)
    a.out.mkdir(parents=True, exist_ok=True)
    structure = cm.package_structure(scene, a.out / f"{scene.stem}.fmu")
    row, res = run_scenario(scene, structure, charge, pos, surface, a.out, a.stop, a.step,
                            a.breach_fraction, a.breach_mass, a.clamp)
    res.write_csv(a.out / "scenario.csv")
    write_table([row], a.out / "summary.csv")
    plot(res, row, a.out / "chain.png")
    w = max(len(k) for k in row)
    for k, v in row.items():
        print(f"{k:<{w}}  {v}")
    print(f"-> {a.out / 'summary.csv'}, {a.out / 'scenario.csv'}, {a.out / 'chain.png'}")
    return 0 if row["status"] == "ok" else 1


if __name__ == "__main__":
    sys.exit(main())
