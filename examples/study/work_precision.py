#!/usr/bin/env python3
"""Work–precision study (VERIFICATION.md §6): error against run time for pure FEM, full DEM and
adaptive DEM/FEM on four problems, each at several resolutions.

    python3 examples/study/work_precision.py [--quick] [--problems bar,lattice,spall,wall]
                                             [--repeats 3] [--out out/study] [--plots]
                                             [--triggers tresca,rankine]
    python3 examples/study/work_precision.py --problems dam,longwall --plots   # the showcase

For every (problem, method, resolution) the script writes a scene into OUT/scenes/, runs
`target/release/demfem run SCENE --out DIR --quiet` (release build, default thread count of the
scene: `parallel = false` is set so timings are one core), reads the wall time of the time loop
from the run summary (median of --repeats runs; the loop includes writing series.csv rows, VTK
frames are off) and series.csv, and computes the problem's error. Cost is reported two ways:
wall time, and a hardware-independent work count W = Σ_rows substeps × (elements + particles)
(entity-steps, from series.csv). Slopes are least-squares fits of log(error) on log(cost).

Problems and error measures:
* bar: steel strip 1 m long, one row of right triangles of size h × h, ν = 0 (an exact 1D bar),
  cos-bell pressure (100 MPa, 40 µs) on the left end, fixed right end. Error: relative L2 over
  [0, 200 µs] of the x-displacement history at x = 0.5 m against d'Alembert,
  u(x, t) = I(t − x/c)/(ρc), c = √(E/ρ), I the pulse's impulse (the reflection reaches x = 0.5
  only after 297 µs). Methods: fem; adaptive (never converts: the strength is not reached).
  Theory (WP-1): error ∝ h², cost ∝ h⁻², slope −1.
* lattice: concrete strip 1 m × 0.1 m, ν = 0 (hex lattice with k_s = k_n, an exact 1D bar in
  plane stress), cos-bell pressure (10 MPa, 100 µs) on the left end, free otherwise; the monitor
  sits on a lattice site of a middle row near x = 0.5 m. Error: relative L2 over [0, 260 µs] of
  the x-displacement there against d'Alembert with c = √(E/ρ). Methods: dem (r = h/2), fem
  (triangles h), adaptive (never converts). Cost ∝ r⁻³ (2D strip of fixed height),
  error ∝ r² if the lattice converges at second order: slope −2/3 (WP-2).
* spall: a bonded DEM strip 2 m × 0.1 m (ν = 0), triangular pulse σ0 = 20 MPa with a rise of
  20 µs and a decay over 200 µs (λ = cτ ≈ 0.7 m), tensile strength σ_t = σ0/2 (bonds calibrated
  on the lattice). Metrics: scab velocity (fragments.maxSpeed at the end) against the analytic
  (2σ0 − σ_t)/(ρc); ejected mass against the scab mass ρ·x_s·H·t, x_s = σ_t λ/(2σ0). Methods:
  dem, adaptive (FEM strip that converts where the trigger reaches 0.9 of its strength:
  `--triggers` picks `solver.trigger`, default tresca, σ_f = σ0; rankine fires at 0.9 σ_t).
* wall: the wall scene (examples/scenes/wall.toml) with the wall's particle radius r and element
  size 2r refined (the box is kept at r = 10 mm, so the problem's box fragments are the same at
  every resolution). Methods: dem (wall body method = "dem") and adaptive. Reference: the finest
  full-DEM run. Error: relative L2 over [0, 4 ms] of the displacement vector history of
  monitor wall_mid; the final fragment count, ejected mass, broken-bond and converted fractions
  are tabulated beside it.

The showcase (issue 14 item 3: scenes where damage is local), both against the finest full-DEM
run, with four errors each (SHOWCASE_METRICS): the relative L2 of a far-field monitor's
displacement vector history, and the relative errors of the final ejected mass
(fragments.ejectedMass), damaged mass (damage.damagedMass: the particles with at least one broken
bond, for both methods; damaged volume = damaged mass / ρ, one material) and mass-weighted mean
fragment mass (fragments.meanMass = Σm²/Σm over the detached pieces: a one-number summary of the
fragment-mass distribution). Speed-up at equal error per metric: interp_cost_at_error on the
full-DEM curve at each adaptive run's error. The showcase's time axis is the process CPU time
of each run (`cpu`: user + sys from os.wait4; every run is `--threads 1`), which the load of a
shared machine disturbs far less than the wall clock; `--triggers rankine,tresca` gives one
adaptive curve per trigger ('adaptive (rankine)', 'adaptive'), `--jobs N` runs N points side
by side, `--reuse` keeps the points already run in OUT/runs. These runs use one repeat by default (they take
seconds to minutes; --repeats sets it).
* dam: examples/scenes/dam.toml (10 ms) with its cell counts [24, 3, 12] × f and particle
  radius 0.4 m / f, f = 1, 4/3, 5/3, reference full DEM at f = 2 (r = 0.2 m). Full DEM: the body's
  method = "dem" and no discrete_region. Far-field monitor: crest_quarter (15 m along the crest
  from the charge).
* longwall: a masonry wall 4 m long × 1 m high (elevation, plane stress, 0.25 m thick, the
  wall scene's masonry), fixed base, a contact charge on 0.3 m of its top at mid-length
  (triangle 20 MPa, 50 µs), 3 ms; element size 2r, r = 25, 16.7, 12.5, 8.33 mm, reference full
  DEM r = 6.25 mm. Far-field monitor: top of the wall at x = 3.5 m (1.5 m from the charge).
"""
import argparse
import csv
import json
import math
import os
import re
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = ROOT / "target" / "release" / "demfem"


REUSE = False  # --reuse: a point whose OUT/runs/NAME/run.json holds the same scene text is not re-run


def run_scene(text, name, out, repeats):
    """Writes the scene, runs it `repeats` times; returns (series rows, median wall, work,
    summary, scene path). The summary also holds `cpu`: the median process CPU time (user + sys,
    s) of `demfem run` (set-up included), read with os.wait4, which the load of other processes
    on a shared machine disturbs far less than the wall clock (runs use `--threads 1`)."""
    sd = out / "scenes"
    sd.mkdir(parents=True, exist_ok=True)
    path = sd / f"{name}.toml"
    path.write_text(text)
    rd = out / "runs" / name
    cache = rd / "run.json"
    if REUSE and cache.exists() and (rd / "series.csv").exists():
        c = json.loads(cache.read_text())
        if c.get("scene") == text:
            walls, cpus, summ = c["walls"], c["cpus"], c["summ"]
        else:
            c = None
    else:
        c = None
    if c is None:
        walls, cpus, summ = [], [], {}
        for _ in range(repeats):
            logs = out / "logs"
            logs.mkdir(parents=True, exist_ok=True)
            with open(logs / f"{name}.out", "w+") as fo, open(logs / f"{name}.err", "w+") as fe:
                p = subprocess.Popen([str(BIN), "run", str(path), "--out", str(rd), "--quiet", "--threads", "1"],
                                     stdout=fo, stderr=fe)
                _, status, ru = os.wait4(p.pid, 0)
                p.returncode = os.waitstatus_to_exitcode(status)
                fo.seek(0)
                fe.seek(0)
                so, se = fo.read(), fe.read()
            if p.returncode != 0:
                raise RuntimeError(f"{name}: demfem run failed ({p.returncode}):\n{so}\n{se}")
            m = re.search(r"wall time\s+([0-9.eE+-]+) s", so)
            walls.append(float(m.group(1)))
            cpus.append(ru.ru_utime + ru.ru_stime)
            for key in ("substeps", "particles", "elements"):
                summ[key] = int(re.search(key + r"\s+(\d+)", so).group(1))
        cache.write_text(json.dumps({"scene": text, "walls": walls, "cpus": cpus, "summ": summ}))
    summ = dict(summ, cpu=statistics.median(cpus))
    rows = list(csv.DictReader(open(rd / "series.csv")))
    rows = [{k: float(v) for k, v in r.items()} for r in rows]
    work = sum(r["solver.substeps"] * (r["solver.elements"] + r["solver.particles"]) for r in rows)
    return rows, statistics.median(walls), work, summ, path


def fit_slope(xs, ys):
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    sxx = sum((a - mx) ** 2 for a in lx)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sxx


def rel_l2(t, q, qref):
    num = sum((a - b) ** 2 for a, b in zip(q, qref))
    den = sum(b ** 2 for b in qref)
    return math.sqrt(num / den)


def cos_bell_impulse(peak, width, tau):
    tau = min(max(tau, 0.0), width)
    w = 2 * math.pi / width
    return peak * 0.5 * (tau - math.sin(w * tau) / w)


# ---------------------------------------------------------------------------------------------
# bar

BAR_E, BAR_RHO, BAR_PEAK, BAR_WIDTH, BAR_T = 200e9, 7850.0, 100e6, 4.0e-5, 2.0e-4


def bar_scene(method, n):
    h = 1.0 / n
    extra = ""
    if method == "adaptive":
        extra = f"particle_radius = {h / 2}\n"
    strength = 'tresca_strength = 1e12\ntensile_strength = 1e12\nshear_strength = 1e12\n'
    return f"""[scene]
name = "wp_bar_{method}_{n}"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = {BAR_T}
output_interval = 4.0e-6
vtk_interval = 0.0

[solver]
dt_safety = 0.9
parallel = false
bulk_viscosity = {{ linear = 0.0, quadratic = 0.0 }}

[[material]]
name = "steel"
density = {BAR_RHO}
young = {BAR_E}
poisson = 0.0
{strength}
[[body]]
name = "bar"
material = "steel"
method = "{method}"
{extra}mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [1.0, {h}], cells = [{n}, 1] }}

[[zone]]
name = "end"
body = "bar"
faces = {{ group = "left" }}
history = {{ cos_bell = {{ peak = {BAR_PEAK}, width = {BAR_WIDTH} }} }}

[[support]]
body = "bar"
faces = {{ group = "right" }}

[[monitor]]
name = "mid"
point = [0.5, 0.0]
"""


def bar_error(rows, x=0.5):
    c = math.sqrt(BAR_E / BAR_RHO)
    t = [r["time"] for r in rows]
    q = [r["monitor.mid.displacement.x"] for r in rows]
    ref = [cos_bell_impulse(BAR_PEAK, BAR_WIDTH, s - x / c) / (BAR_RHO * c) for s in t]
    return rel_l2(t, q, ref)


# ---------------------------------------------------------------------------------------------
# lattice

LAT_E, LAT_RHO, LAT_PEAK, LAT_WIDTH, LAT_T, LAT_H = 30e9, 2400.0, 10e6, 1.0e-4, 2.6e-4, 0.1


def lattice_site(r):
    """A site of the hex packing (src/dem/packing.rs: rows at y = r + j·d√3/2, even rows at
    x = r + i·d) on an even middle row, nearest to x = 0.5."""
    d = 2 * r
    dy = d * math.sqrt(3) / 2
    ny = math.floor((LAT_H - 2 * r) / dy) + 1
    j = 2 * round((ny - 1) / 4)
    i = round((0.5 - r) / d)
    return r + i * d, r + j * dy


def lattice_scene(method, r):
    h = 2 * r
    n = round(1.0 / h)
    m = round(LAT_H / h)
    x, y = lattice_site(r)
    if method != "dem":
        x, y = 0.5, 0.5 * LAT_H
    extra = "" if method == "fem" else f"particle_radius = {r}\n"
    return f"""[scene]
name = "wp_lattice_{method}_{n}"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = {LAT_T}
output_interval = 5.0e-6
vtk_interval = 0.0

[solver]
parallel = false
bulk_viscosity = {{ linear = 0.0, quadratic = 0.0 }}

[[material]]
name = "concrete"
density = {LAT_RHO}
young = {LAT_E}
poisson = 0.0
tresca_strength = 1e12
tensile_strength = 1e12
shear_strength = 1e12
friction = 0.5
damping_ratio = 0.0

[[body]]
name = "strip"
material = "concrete"
method = "{method}"
{extra}mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [1.0, {LAT_H}], cells = [{n}, {m}] }}

[[zone]]
name = "end"
body = "strip"
faces = {{ group = "left" }}
history = {{ cos_bell = {{ peak = {LAT_PEAK}, width = {LAT_WIDTH} }} }}

[[monitor]]
name = "mid"
point = [{x!r}, {y!r}]
""", x


def lattice_error(rows, x):
    c = math.sqrt(LAT_E / LAT_RHO)
    t = [r["time"] for r in rows]
    q = [r["monitor.mid.displacement.x"] for r in rows]
    ref = [cos_bell_impulse(LAT_PEAK, LAT_WIDTH, s - x / c) / (LAT_RHO * c) for s in t]
    return rel_l2(t, q, ref)


# ---------------------------------------------------------------------------------------------
# spall

SP_E, SP_RHO, SP_S0, SP_RISE, SP_DUR, SP_L, SP_H, SP_T = 30e9, 2400.0, 20e6, 2.0e-5, 2.2e-4, 2.0, 0.1, 1.0e-3
SP_ST = 0.5 * SP_S0


def spall_scene(method, r, trigger="tresca"):
    h = 2 * r
    n = round(SP_L / h)
    m = round(SP_H / h)
    # mohr_coulomb needs a friction angle (30°, a concrete-like value); the others ignore it.
    phi = "friction_angle = 30.0" if trigger == "mohr_coulomb" else ""
    return f"""[scene]
name = "wp_spall_{method}_{n}"
dimension = 2
thickness = 0.01
plane = "stress"
end_time = {SP_T}
output_interval = 5.0e-6
vtk_interval = 0.0

[solver]
parallel = false
trigger = "{trigger}"

[fragments]
min_particles = 2

[[material]]
name = "concrete"
density = {SP_RHO}
young = {SP_E}
poisson = 0.0
tresca_strength = {2 * SP_ST}
tensile_strength = {SP_ST}
shear_strength = {4 * SP_ST}
friction = 0.5
damping_ratio = 0.0
{phi}

[[body]]
name = "strip"
material = "concrete"
method = "{method}"
particle_radius = {r}
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [{SP_L}, {SP_H}], cells = [{n}, {m}] }}

[[zone]]
name = "end"
body = "strip"
faces = {{ group = "left" }}
history = {{ triangle = {{ peak = {SP_S0}, duration = {SP_DUR}, rise = {SP_RISE} }} }}

[[monitor]]
name = "end"
point = [{SP_L}, {SP_H / 2}]
"""


def spall_metrics(rows):
    c = math.sqrt(SP_E / SP_RHO)
    lam = c * (SP_DUR - SP_RISE)
    v_th = (2 * SP_S0 - SP_ST) / (SP_RHO * c)
    xs = SP_ST * lam / (2 * SP_S0)
    m_th = SP_RHO * xs * SP_H * 0.01
    last = rows[-1]
    return {
        "v_scab": last["fragments.maxSpeed"], "v_theory": v_th,
        "ejected": last["fragments.ejectedMass"], "m_theory": m_th,
        "count": last["fragments.count"],
        "err_v": abs(last["fragments.maxSpeed"] / v_th - 1),
        "err_m": abs(last["fragments.ejectedMass"] / m_th - 1),
    }


# ---------------------------------------------------------------------------------------------
# wall

def wall_scene(method, r):
    text = (ROOT / "examples" / "scenes" / "wall.toml").read_text()
    h = 2 * r
    nx, ny = round(0.3 / h), round(2.0 / h)
    text = text.replace('name = "wall"\ndimension', f'name = "wp_wall_{method}_{ny}"\ndimension', 1)
    text = text.replace("vtk_interval = 2.5e-4", "vtk_interval = 0.0")
    text = text.replace("penalty_beta = 4.0", "penalty_beta = 4.0\nparallel = false")
    old = 'method = "adaptive"\nparticle_radius = 0.0125\nmesh = { generator = "rectangle", origin = [1.0, 0.0], size = [0.3, 2.0], cells = [12, 80] }'
    assert old in text
    new = f'method = "{method}"\nparticle_radius = {r!r}\nmesh = {{ generator = "rectangle", origin = [1.0, 0.0], size = [0.3, 2.0], cells = [{nx}, {ny}] }}'
    return text.replace(old, new)


def wall_series(rows):
    t = [r["time"] for r in rows]
    u = [(r["monitor.wall_mid.displacement.x"], r["monitor.wall_mid.displacement.y"]) for r in rows]
    return t, u


def wall_error(rows, ref_rows):
    t, u = wall_series(rows)
    tr, ur = wall_series(ref_rows)
    assert len(t) == len(tr) and all(abs(a - b) < 1e-12 for a, b in zip(t, tr))
    num = sum((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2 for a, b in zip(u, ur))
    den = sum(b[0] ** 2 + b[1] ** 2 for b in ur)
    return math.sqrt(num / den)


# ---------------------------------------------------------------------------------------------
# showcase: dam and longwall (issue 14 item 3), against the finest full-DEM run

def dam_scene(method, f, trigger="tresca"):
    """examples/scenes/dam.toml at refinement factor f (cells × f, radius ÷ f, as `--refine`
    but with a rational f); method "dem" drops the discrete region (only adaptive bodies take it)."""
    text = (ROOT / "examples" / "scenes" / "dam.toml").read_text()
    cells = [24 * f, 3 * f, 12 * f]
    assert all(abs(c - round(c)) < 1e-9 for c in cells), f
    cells = [round(c) for c in cells]
    r = 0.4 / f
    text = text.replace('name = "dam"\ndimension', f'name = "wp_dam_{method}_{cells[1]}"\ndimension', 1)
    text = text.replace("vtk_interval = 1.0e-3", "vtk_interval = 0.0")
    text = text.replace("penalty_beta = 4.0", "penalty_beta = 4.0\nparallel = false"
                        + (f'\ntrigger = "{trigger}"' if trigger != "tresca" else ""))
    old = 'method = "adaptive"\nparticle_radius = 0.4\n'
    assert old in text and "cells = [24, 3, 12]" in text
    text = text.replace(old, f'method = "{method}"\nparticle_radius = {r!r}\n')
    text = text.replace("cells = [24, 3, 12]", f"cells = [{cells[0]}, {cells[1]}, {cells[2]}]")
    if method == "dem":
        text = "\n".join(ln for ln in text.split("\n") if not ln.startswith("discrete_region"))
    return text


LW_L, LW_H, LW_T, LW_PEAK, LW_DUR = 4.0, 1.0, 3.0e-3, 20e6, 5.0e-5


def longwall_scene(method, r, trigger="tresca"):
    h = 2 * r
    nx, ny = round(LW_L / h), round(LW_H / h)
    assert abs(nx * h - LW_L) < 1e-9 and abs(ny * h - LW_H) < 1e-9, r
    return f"""# Showcase scene (docs/accuracy.md): a long masonry wall in elevation with a contact charge
# on 0.3 m of its top at mid-length; damage stays near the charge.
[scene]
name = "wp_longwall_{method}_{ny}"
dimension = 2
thickness = 0.25
plane = "stress"
end_time = {LW_T}
output_interval = 2.0e-5
vtk_interval = 0.0

[solver]
dt_safety = 0.9
bridge_layers = 2
penalty_beta = 4.0
parallel = false{"" if trigger == "tresca" else chr(10) + 'trigger = "' + trigger + '"'}

[fragments]
min_particles = 2

[[material]]
name = "masonry"
density = 1800.0
young = 5e9
poisson = 0.2
tresca_strength = 4e6
tensile_strength = 0.5e6
shear_strength = 1e6
friction = 0.6
damping_ratio = 0.05

[[body]]
name = "wall"
material = "masonry"
method = "{method}"
particle_radius = {r!r}
mesh = {{ generator = "rectangle", origin = [0.0, 0.0], size = [{LW_L}, {LW_H}], cells = [{nx}, {ny}] }}

[[zone]]
name = "charge"
body = "wall"
faces = {{ inside = {{ circle = {{ centre = [{LW_L / 2}, {LW_H}], radius = 0.15 }} }} }}
history = {{ triangle = {{ peak = {LW_PEAK}, duration = {LW_DUR} }} }}

[[support]]
body = "wall"
faces = {{ below = 0.0 }}

[[monitor]]
name = "far"
point = [{0.875 * LW_L}, {LW_H}]
body = "wall"
"""


# Per showcase problem: scene generator, far-field monitor, structure mass (kg), default and
# --quick resolutions (label value h: the particle radius in m), reference resolution.
SHOWCASE = {
    "dam": {"scene": dam_scene, "monitor": "crest_quarter",
            "levels": [1, 4 / 3, 5 / 3], "ref": 2, "quick_levels": [1], "quick_ref": 1,
            "radius": lambda f: 0.4 / f, "label": lambda f: f"r = {0.4 / f:.3g} m"},
    "longwall": {"scene": longwall_scene, "monitor": "far",
                 "levels": [0.025, 1 / 60, 0.0125, 1 / 120], "ref": 0.00625,
                 "quick_levels": [0.025], "quick_ref": 0.025,
                 "radius": lambda r: r, "label": lambda r: f"r = {r * 1e3:.3g} mm"},
}

SHOWCASE_METRICS = [("error", "far-field monitor, relative L2"), ("err_ejected", "ejected mass, relative"),
                    ("err_damaged", "damaged mass, relative"), ("err_meanmass", "mass-weighted mean fragment mass, relative")]


def monitor_series(rows, name, dim):
    return [r["time"] for r in rows], [[r[f"monitor.{name}.displacement.{a}"] for a in "xyz"[:dim]] for r in rows]


def monitor_error(rows, ref_rows, name):
    """Relative L2 over the output times of the displacement vector history of monitor `name`."""
    dim = 3 if f"monitor.{name}.displacement.z" in rows[0] else 2
    t, u = monitor_series(rows, name, dim)
    tr, ur = monitor_series(ref_rows, name, dim)
    assert len(t) == len(tr) and all(abs(a - b) < 1e-12 for a, b in zip(t, tr))
    num = sum(sum((x - y) ** 2 for x, y in zip(a, b)) for a, b in zip(u, ur))
    den = sum(sum(y ** 2 for y in b) for b in ur)
    return math.sqrt(num / den)


def rel_err(x, ref):
    """|x/ref − 1|; for a zero reference 0 when x is 0 too, else 1 (documented in docs/accuracy.md)."""
    if ref == 0:
        return 0.0 if x == 0 else 1.0
    return abs(x / ref - 1)


def final_metrics(rows):
    last = rows[-1]
    return {"fragments": last["fragments.count"], "ejected": last["fragments.ejectedMass"],
            "damaged": last["damage.damagedMass"], "meanmass": last["fragments.meanMass"],
            "broken": last["damage.brokenBondFraction"], "converted": last["damage.convertedFraction"]}


def run_showcase(prob, quick, out, repeats, record, triggers=("tresca",), jobs=1):
    """The reference, full DEM and adaptive (one curve per trigger: tresca's rows are labelled
    'adaptive', the others 'adaptive (NAME)') at the problem's levels; `jobs` points at a time
    (each one process on one thread; its cost is its own CPU time, so side-by-side runs do not
    distort it)."""
    from concurrent.futures import ThreadPoolExecutor
    cfg = SHOWCASE[prob]
    levels = cfg["quick_levels"] if quick else cfg["levels"]
    ref_level = cfg["quick_ref"] if quick else cfg["ref"]
    points = [("reference dem", "dem", "tresca", ref_level, f"{prob}_ref_{ref_level:.4g}")]
    points += [("dem", "dem", "tresca", lv, f"{prob}_dem_{lv:.4g}") for lv in levels]
    for trig in triggers:
        label = "adaptive" if trig == "tresca" else f"adaptive ({trig})"
        name = "adaptive" if trig == "tresca" else f"adaptive_{trig}"
        points += [(label, "adaptive", trig, lv, f"{prob}_{name}_{lv:.4g}") for lv in levels]
    # Longest first (the finest levels), so the pool ends together.
    order = sorted(range(len(points)), key=lambda i: -cfg["radius"](points[i][3]) ** -1)

    def go(i):
        label, base, trig, lv, name = points[i]
        return run_scene(cfg["scene"](base, lv, trig), name, out, repeats)

    with ThreadPoolExecutor(max_workers=max(1, jobs)) as pool:
        res = dict(zip(order, pool.map(go, order)))
    ref_rows = res[0][0]
    for i, (label, base, trig, lv, name) in enumerate(points):
        rows, wall, work, summ, path = res[i]
        extra = {"mass": scene_mass(path)} if i == 0 else {}
        record(prob, label, cfg["label"](lv), rows, wall, work, summ, path, h=cfg["radius"](lv),
               error=0.0 if i == 0 else monitor_error(rows, ref_rows, cfg["monitor"]), trigger=trig,
               **extra, **final_metrics(rows))


def interp_cost_at_error(curve, e):
    """log–log interpolation of cost at error e along a curve [(cost, err)] (sorted by cost);
    None when e is outside the curve's error range."""
    pts = sorted(curve)
    for (c0, e0), (c1, e1) in zip(pts, pts[1:]):
        if (e0 - e) * (e1 - e) <= 0 and e0 != e1:
            s = (math.log(e) - math.log(e0)) / (math.log(e1) - math.log(e0))
            return math.exp(math.log(c0) + s * (math.log(c1) - math.log(c0)))
    return None


# ---------------------------------------------------------------------------------------------

def main():
    global BIN, REUSE
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="coarse resolutions only (CI size)")
    ap.add_argument("--problems", default="bar,lattice,spall,wall")
    ap.add_argument("--repeats", type=int, default=None,
                    help="runs per point, median wall time (default 3; 1 for dam and longwall)")
    ap.add_argument("--triggers", default="tresca",
                    help="solver.trigger values of the adaptive spall and showcase runs, comma-separated "
                         "(tresca, rankine, mohr_coulomb); tresca's rows are labelled 'adaptive', the others 'adaptive (NAME)'")
    ap.add_argument("--out", default=str(ROOT / "out" / "study"))
    ap.add_argument("--plots", action="store_true",
                    help="write the wp_*.png plots: into docs/figures (the committed ones), or into --out with --quick")
    ap.add_argument("--from-json", help="analyse a results.json of an earlier run instead of running")
    ap.add_argument("--jobs", type=int, default=1,
                    help="showcase points run side by side (each on one thread; cost = its own CPU time)")
    ap.add_argument("--reuse", action="store_true",
                    help="do not re-run a point whose OUT/runs/NAME/run.json holds the same scene text")
    ap.add_argument("--bin", default=str(BIN), help="the demfem binary (default target/release/demfem)")
    args = ap.parse_args()
    BIN, REUSE = Path(args.bin), args.reuse
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.from_json:
        analyse(json.loads(Path(args.from_json).read_text())["results"], out, args.plots, args.quick)
        return 0
    probs = args.problems.split(",")
    unknown = set(probs) - {"bar", "lattice", "spall", "wall", *SHOWCASE}
    if unknown:
        ap.error(f"unknown problem(s) {sorted(unknown)}: expected bar, lattice, spall, wall, dam, longwall")
    repeats = 3 if args.repeats is None else args.repeats
    results = {}

    def record(prob, method, res, rows, wall, work, summ, path, **kw):
        d = {"problem": prob, "method": method, "resolution": res, "wall": wall, "work": work,
             "substeps": summ["substeps"], "particles": summ["particles"],
             "elements": summ["elements"], "cpu": summ.get("cpu"), "scene": str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path)}
        d.update(kw)
        results.setdefault(prob, []).append(d)
        print(json.dumps(d), flush=True)

    if "bar" in probs:
        ns = [50, 100, 200] if args.quick else [50, 100, 200, 400, 800, 1600]
        for method in ["fem", "adaptive"]:
            for n in ns:
                rows, wall, work, summ, path = run_scene(bar_scene(method, n), f"bar_{method}_{n}", out, repeats)
                record("bar", method, f"h = 1/{n} m", rows, wall, work, summ, path, h=1.0 / n, error=bar_error(rows))
    if "lattice" in probs:
        rs = [0.01, 0.005] if args.quick else [0.01, 0.005, 0.0025, 0.00125]
        for method in ["dem", "fem", "adaptive"]:
            for r in rs:
                text, x = lattice_scene(method, r)
                rows, wall, work, summ, path = run_scene(text, f"lattice_{method}_{r}", out, repeats)
                record("lattice", method, f"r = {r * 1e3:g} mm", rows, wall, work, summ, path, h=r, error=lattice_error(rows, x))
    if "spall" in probs:
        rs = [0.01, 0.005] if args.quick else [0.01, 0.005, 0.0025]
        runs = [("dem", "tresca")] + [("adaptive", t) for t in args.triggers.split(",")]
        for base, trig in runs:
            method = base if trig == "tresca" else f"{base} ({trig})"
            for r in rs:
                name = f"spall_{base}_{r}" if trig == "tresca" else f"spall_{base}_{trig}_{r}"
                rows, wall, work, summ, path = run_scene(spall_scene(base, r, trig), name, out, repeats)
                met = spall_metrics(rows)
                record("spall", method, f"r = {r * 1e3:g} mm", rows, wall, work, summ, path, h=r, error=met["err_v"], **met)
    if "wall" in probs:
        rs = [0.025, 0.0125] if args.quick else [0.025, 0.0125, 0.01, 0.00625]
        r_ref = 0.0125 if args.quick else 0.005
        ref_rows, wall, work, summ, path = run_scene(wall_scene("dem", r_ref), f"wall_ref_{r_ref}", out, 1)
        last = ref_rows[-1]
        record("wall", "reference dem", f"r = {r_ref * 1e3:g} mm", ref_rows, wall, work, summ, path, h=r_ref, error=0.0,
               fragments=last["fragments.count"], ejected=last["fragments.ejectedMass"],
               broken=last["damage.brokenBondFraction"], converted=last["damage.convertedFraction"])
        for method in ["dem", "adaptive"]:
            for r in rs:
                rows, wall, work, summ, path = run_scene(wall_scene(method, r), f"wall_{method}_{r}", out, repeats)
                last = rows[-1]
                record("wall", method, f"r = {r * 1e3:g} mm", rows, wall, work, summ, path, h=r, error=wall_error(rows, ref_rows),
                       fragments=last["fragments.count"], ejected=last["fragments.ejectedMass"],
                       broken=last["damage.brokenBondFraction"], converted=last["damage.convertedFraction"])
    for prob in SHOWCASE:
        if prob in probs:
            run_showcase(prob, args.quick, out, 1 if args.repeats is None else args.repeats, record,
                         args.triggers.split(","), args.jobs)

    analyse(results, out, args.plots, args.quick)


WALL_METRICS = [("error", "monitor wall_mid, relative L2"), ("err_ejected", "ejected mass, relative"),
                ("err_fragments", "fragment count, relative"), ("err_broken", "broken-bond fraction, relative")]


def analyse(results, out, plots, quick=False):
    """Slopes, the wall scene's secondary errors and speed-ups, results.json, tables.md, plots."""
    if "wall" in results:
        ref = next(d for d in results["wall"] if d["method"] == "reference dem")
        for d in results["wall"]:
            d["err_ejected"] = abs(d["ejected"] / ref["ejected"] - 1)
            d["err_fragments"] = abs(d["fragments"] / ref["fragments"] - 1)
            d["err_broken"] = abs(d["broken"] / ref["broken"] - 1)
    for prob in SHOWCASE:
        if prob in results:
            ref = next(d for d in results[prob] if d["method"] == "reference dem")
            for d in results[prob]:
                for k in ("ejected", "damaged", "meanmass"):
                    d["err_" + k] = rel_err(d[k], ref[k])
                d["damaged_fraction"] = d["damaged"] / showcase_mass(results[prob])
    slopes = {}
    for prob, lst in results.items():
        for method in sorted({d["method"] for d in lst}):
            pts = [d for d in lst if d["method"] == method and d["error"] > 0]
            if len(pts) >= 2:
                slopes[(prob, method)] = (fit_slope([d["work"] for d in pts], [d["error"] for d in pts]),
                                          fit_slope([d["wall"] for d in pts], [d["error"] for d in pts]),
                                          fit_slope([d["h"] for d in pts], [d["error"] for d in pts]))
    summary = {"results": results, "slopes": {f"{p}/{m}": s for (p, m), s in slopes.items()}}
    if "wall" in results:
        speed = {}
        for key, _ in WALL_METRICS:
            dem = [(d["wall"], d[key]) for d in results["wall"] if d["method"] == "dem" and d[key] > 0]
            ada = [(d["wall"], d[key]) for d in results["wall"] if d["method"] == "adaptive" and d[key] > 0]
            lst = []
            for c, e in ada:
                cd = interp_cost_at_error(dem, e)
                lst.append({"error": e, "adaptive_wall": c, "dem_wall": cd,
                            "speedup": None if cd is None else cd / c})
            speed[key] = lst
        summary["wall_speedup"] = speed
    for prob in SHOWCASE:
        if prob in results:
            summary[prob + "_speedup"] = speedups(results[prob], SHOWCASE_METRICS)
    (out / "results.json").write_text(json.dumps(summary, indent=1))
    for k, s in summary["slopes"].items():
        print(f"slope {k}: vs work {s[0]:+.3f}, vs wall {s[1]:+.3f}, vs h {s[2]:+.3f}")
    lines = []
    for prob, lst in results.items():
        lines.append(f"\n### {prob}\n")
        extra = [k for k in ("v_scab", "ejected", "count", "fragments", "damaged", "damaged_fraction", "meanmass",
                             "broken", "converted", "err_ejected", "err_fragments", "err_broken",
                             "err_damaged", "err_meanmass") if k in lst[0]]
        cpu = all(d.get("cpu") is not None for d in lst)
        lines.append("| method | resolution |" + (" CPU (s) |" if cpu else "") + " wall (s) | work | substeps | particles | elements | error |"
                     + "".join(f" {k} |" for k in extra))
        lines.append("|" + "---|" * (8 + cpu + len(extra)))
        for d in lst:
            lines.append(f"| {d['method']} | {d['resolution']} |" + (f" {d['cpu']:.3g} |" if cpu else "")
                         + f" {d['wall']:.3f} | {d['work']:.3e} | {d['substeps']} | "
                         f"{d['particles']} | {d['elements']} | {d['error']:.3e} |"
                         + "".join(f" {d[k]:.4g} |" for k in extra))
        for (p, m), sl in slopes.items():
            if p == prob:
                lines.append(f"\n{m}: slope vs work {sl[0]:+.3f}, vs wall time {sl[1]:+.3f}, rate in h {sl[2]:+.3f}")
    if "wall_speedup" in summary:
        for key, label in WALL_METRICS:
            for s in summary["wall_speedup"][key]:
                dem_errs = [d[key] for d in results["wall"] if d["method"] == "dem"]
                if s["speedup"] is not None:
                    how = "full DEM reaches it at %.3f s: speed-up %.3f" % (s["dem_wall"], s["speedup"])
                elif s["error"] > max(dem_errs):
                    how = "above every full-DEM error (max %.3e): full DEM is more accurate at any cost measured" % max(dem_errs)
                else:
                    how = "below every full-DEM error (min %.3e)" % min(dem_errs)
                txt = f"wall, {label}: adaptive error {s['error']:.3e} at {s['adaptive_wall']:.3f} s; {how}"
                print(txt)
                lines.append("\n" + txt)
    for prob in SHOWCASE:
        if prob + "_speedup" in summary:
            ck = cost_key(results[prob])
            cl = "CPU" if ck == "cpu" else "wall"
            lines.append(f"\n#### {prob}: speed-up of adaptive over full DEM at equal error\n")
            lines.append(f"| metric | adaptive run | its error | adaptive {cl} (s) | full DEM {cl} at that error (s) "
                         f"| speed-up ({cl}) | speed-up (work) |")
            lines.append("|---|---|---|---|---|---|---|")
            for key, label in SHOWCASE_METRICS:
                dem_errs = [d[key] for d in results[prob] if d["method"] == "dem"]
                for s_ in summary[prob + "_speedup"][key]:
                    if s_["speedup"] is not None:
                        dw, sp = f"{s_['dem_wall']:.3g}", f"**{s_['speedup']:.3g}**"
                    elif s_["error"] > max(dem_errs):
                        dw, sp = f"— (above every full-DEM error, max {max(dem_errs):.3g})", "< 1 (full DEM more accurate at every cost)"
                    else:
                        dw, sp = f"— (below every full-DEM error, min {min(dem_errs):.3g})", "—"
                    wsp = "—" if s_.get("work_speedup") is None else f"{s_['work_speedup']:.3g}"
                    lines.append(f"| {label} | {s_['method']} {s_['resolution']} | {s_['error']:.3g} | "
                                 f"{s_['adaptive_wall']:.3g} | {dw} | {sp} | {wsp} |")
                    print(f"{prob}, {label}: {s_['method']} {s_['resolution']} error {s_['error']:.3e} "
                          f"at {s_['adaptive_wall']:.3f} s {cl}; speed-up {s_['speedup']}")
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    if plots:
        # The committed figures (docs/figures/wp_*.png) come from the full study only: a quick
        # run's plots go next to its results.
        plot(results, slopes, out if quick else ROOT / "docs" / "figures")


def showcase_mass(lst):
    """Mass of the structure (kg): `demfem check` of the reference scene (stored with it)."""
    return next(d for d in lst if d["method"] == "reference dem")["mass"]


def scene_mass(path):
    """The total mass `demfem check SCENE` prints (kg)."""
    p = subprocess.run([str(BIN), "check", str(path)], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{path}: demfem check failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    return float(re.search(r"mass ([0-9.eE+-]+) kg", p.stdout).group(1))


def cost_key(lst):
    """The showcase's time axis: process CPU time when every run has it, else wall time."""
    return "cpu" if all(d.get("cpu") is not None for d in lst) else "wall"


def speedups(lst, metrics):
    """Per metric and adaptive curve (tresca 'adaptive', others 'adaptive (NAME)'): each adaptive
    run's error, cost (CPU or wall time, and work), and the full-DEM cost at that error (log–log
    interpolation along the full-DEM curve), with their ratios."""
    ck = cost_key(lst)
    speed = {}
    for key, _ in metrics:
        dem_w = [(d[ck], d[key]) for d in lst if d["method"] == "dem" and d[key] > 0]
        dem_n = [(d["work"], d[key]) for d in lst if d["method"] == "dem" and d[key] > 0]
        out = []
        for d in lst:
            if not d["method"].startswith("adaptive") or d[key] <= 0:
                continue
            cd = interp_cost_at_error(dem_w, d[key])
            wd = interp_cost_at_error(dem_n, d[key])
            out.append({"method": d["method"], "resolution": d["resolution"], "error": d[key], "cost": ck,
                        "adaptive_wall": d[ck], "dem_wall": cd, "speedup": None if cd is None else cd / d[ck],
                        "adaptive_work": d["work"], "dem_work": wd,
                        "work_speedup": None if wd is None else wd / d["work"]})
        speed[key] = out
    return speed


def plot(results, slopes, figdir):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figdir.mkdir(parents=True, exist_ok=True)
    from matplotlib.ticker import FormatStrFormatter, LogLocator

    def axes_format(ax):
        for axis in (ax.xaxis, ax.yaxis):
            axis.set_minor_locator(LogLocator(subs=(2.0, 5.0)))
            axis.set_minor_formatter(FormatStrFormatter("%.2g"))

    marks = {"fem": "o-", "dem": "s-", "adaptive": "^-", "reference dem": "*", "adaptive (rankine)": "v-",
             "adaptive (mohr_coulomb)": "d-"}
    ylabels = {"bar": "rel. L2 of u(0.5 m, t) vs d'Alembert",
               "lattice": "rel. L2 of u(≈0.5 m, t) vs d'Alembert",
               "spall": "|v_scab / v_theory − 1|",
               "wall": "rel. L2 of wall_mid u(t) vs finest full DEM",
               "dam": "rel. L2 of crest_quarter u(t) vs finest full DEM",
               "longwall": "rel. L2 of far-field u(t) vs finest full DEM"}
    for prob, lst in results.items():
        fig, axes = plt.subplots(1, 2, figsize=(10, 4))
        ck = cost_key(lst) if prob in SHOWCASE else "wall"
        for ax, key, label in [(axes[0], ck, "process CPU time, one thread (s)" if ck == "cpu"
                                else "wall-clock of the time loop (s)"),
                               (axes[1], "work", "work: entity-steps Σ substeps·(elements + particles)")]:
            for method in sorted({d["method"] for d in lst}):
                pts = sorted([d for d in lst if d["method"] == method and d["error"] > 0], key=lambda d: d[key])
                if not pts:
                    continue
                s = slopes.get((prob, method))
                lab = method + (f" (slope {s[0 if key == 'work' else 1]:+.2f})" if s and key != "cpu" else "")
                ax.loglog([d[key] for d in pts], [d["error"] for d in pts], marks.get(method, "x-"), label=lab)
                for d in pts:
                    ax.annotate(f"{d['h'] * 1e3:.3g}", (d[key], d["error"]), fontsize=7,
                                textcoords="offset points", xytext=(3, 3))
            ax.set_xlabel(label)
            ax.set_ylabel(ylabels.get(prob, "error"))
            axes_format(ax)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"work–precision: {prob} (point labels: h or r in mm)")
        fig.tight_layout()
        fig.savefig(figdir / f"wp_{prob}.png", dpi=110)
        plt.close(fig)
    if "wall" in results:
        lst = results["wall"]
        fig, axes = plt.subplots(1, 3, figsize=(14, 4))
        for ax, (key, label) in zip(axes, WALL_METRICS[1:]):
            for method in ("dem", "adaptive"):
                pts = sorted([d for d in lst if d["method"] == method and d[key] > 0], key=lambda d: d["wall"])
                ax.loglog([d["wall"] for d in pts], [d[key] for d in pts], marks[method], label=method)
                for d in pts:
                    ax.annotate(f"{d['h'] * 1e3:g}", (d["wall"], d[key]), fontsize=7)
            ax.set_xlabel("wall-clock of the time loop (s)")
            ax.set_ylabel(label + " error")
            axes_format(ax)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle("wall scene: final metrics against the finest full-DEM run (labels: r in mm)")
        fig.tight_layout(rect=(0, 0, 1, 0.95))
        fig.savefig(figdir / "wp_wall_metrics.png", dpi=110)
        plt.close(fig)
    for prob in SHOWCASE:
        if prob not in results:
            continue
        lst = results[prob]
        ck = cost_key(lst)
        fig, axes = plt.subplots(1, 3, figsize=(14, 4))
        for ax, (key, label) in zip(axes, SHOWCASE_METRICS[1:]):
            for method in sorted({d["method"] for d in lst} - {"reference dem"}):
                pts = sorted([d for d in lst if d["method"] == method and d[key] > 0], key=lambda d: d[ck])
                if pts:
                    ax.loglog([d[ck] for d in pts], [d[key] for d in pts], marks.get(method, "x-"), label=method)
                for d in pts:
                    ax.annotate(d["resolution"].split("= ")[-1], (d[ck], d[key]), fontsize=7)
            ax.set_xlabel("process CPU time, one thread (s)" if ck == "cpu" else "wall-clock of the time loop (s)")
            ax.set_ylabel(label + " error")
            axes_format(ax)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.suptitle(f"{prob}: final metrics against the finest full-DEM run (labels: r)")
        fig.tight_layout(rect=(0, 0, 1, 0.95))
        fig.savefig(figdir / f"wp_{prob}_metrics.png", dpi=110)
        plt.close(fig)


if __name__ == "__main__":
    sys.exit(main())
