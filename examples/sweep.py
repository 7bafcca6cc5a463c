#!/usr/bin/env python3
"""Sweep the dam-safety chain (examples/dam_chain.py) over a grid of charge masses and
positions on Dask distributed; one table, one row per scenario, failures recorded.

    .venv/bin/python examples/sweep.py examples/scenes/slab.toml        # the slab's grid, 2 workers
    .venv/bin/python examples/sweep.py SCENE.toml --masses 0.2,0.5,1 --positions "0.6,0.72;0.3,0.72" --workers 2
    .venv/bin/python examples/sweep.py SCENE.toml --scheduler tcp://host:8786    # an existing cluster
    .venv/bin/python examples/sweep.py SCENE.toml --compare-workers 1,2            # same grid on 1 then 2 workers: speed-up

- Grid: every mass × every position (× --surface/--free-air both if --both-bursts). It is
  checked against the scene before anything runs (check_grid): a position with the wrong
  number of coordinates, outside the scene's bounding box grown by its size, or a scenario
  out of the Kingery-Bulmash range, arriving after the stop time or peaking below 1 kPa
  (`demfem package-load --strict`) refuses the sweep with the scene and the positions named.
- One load FMU per sweep (issue 19.1): the client packages the structure FMU and ONE
  parameterised load FMU (`demfem package-load` with the first scenario's charge; the charge
  is its parameters charge.mass, charge.x|y|z, charge.burst), and ships both archives to the
  workers as bytes (scattered once, broadcast). A worker writes them to a temporary folder
  (once per archive) and runs the co-simulation with FMPy alone: workers need Python with
  FMPy, NumPy and Dask — not the demfem binary, the scene or a shared file system.
- Each scenario is one Dask task (dam_chain.run_fmus) returning its summary row. A scenario
  the load FMU refuses (mass ≤ 0, a centre inside the structure, a scaled distance out of
  range) or that stops on fmi3Discard is a row with status "failed" and the reason.
- Nothing lost (issue 19.2): rows are appended to OUT/sweep.csv as they finish (one row per
  scenario, with the scene hash and both FMUs' instantiation tokens), so an interrupted sweep
  keeps what it finished; `--resume` reads that file and runs only the scenarios without a
  row (same scene hash, tokens, charge, position, burst, stop and step). A worker that dies
  mid-sweep loses nothing either: the scheduler re-runs its scenarios on the other workers
  (Dask's own rescheduling of the tasks of a lost worker); a task that still fails (it
  killed workers 3 times) is a failed row. At the end the file is rewritten in grid order.
- Cluster: a LocalCluster of --workers processes with one thread each (default), or the
  cluster at --scheduler (tcp://host:8786) or described by --scheduler-file. The example
  modules reach LocalCluster workers by PYTHONPATH and a remote cluster's by upload_file.
  RAYON_NUM_THREADS=1 is set for LocalCluster workers so that processes, not threads, share
  the cores (set it in the workers' environment on a real cluster too).
  On SLURM or Kubernetes nothing changes but where the scheduler is: start one with
  dask-jobqueue (`SLURMCluster(cores=1, processes=1, memory="2GB").scale(jobs=N)`) or
  dask-kubernetes (`KubeCluster(...)`, or the Dask Helm chart), or `dask scheduler` plus
  `dask worker` lines in a batch script, and pass its address: `--scheduler tcp://…:8786`
  or `--scheduler-file` on a shared home (README "Sweeps on a cluster").
- Output: OUT/sweep.csv (and OUT/sweep.parquet when pyarrow is installed).
"""

from __future__ import annotations

import argparse
import itertools
import os
import subprocess
import sys
import time as _time
from pathlib import Path

HERE = Path(__file__).resolve().parent
import cosim_master as cm  # the script's folder is on the path (python examples/sweep.py)
import dam_chain

ROOT = HERE.parent


#: sweep.csv's columns, in order (rows are written as they finish, so they are fixed upfront).
COLUMNS = ["case", "scene", "scene_hash", "structure_token", "load_token", "charge_kg", "x", "y", "z", "burst",
           "stop_s", "step_s", "status", "indicator", "t_reached_s", "peak_pressure_Pa", "max_tresca_ratio",
           *dam_chain.SUMMARY, "initial_convertedFraction", "added_convertedFraction", "damage_depth_m",
           "initial_damage_depth_m", "damaged_volume_m3", "breach_zones", "discards", "message", "wall_s", "worker"]
#: What identifies a scenario's row (for --resume).
KEY = ["scene_hash", "structure_token", "load_token", "charge_kg", "x", "y", "z", "burst", "stop_s", "step_s"]

_FMU_FILES: dict[str, str] = {}


def fmu_file(data: bytes) -> Path:
    """The archive `data` as a file on this worker (written once per process, named by its
    hash), for FMPy, which loads FMUs from paths."""
    import hashlib
    import tempfile
    h = hashlib.sha256(data).hexdigest()[:20]
    path = _FMU_FILES.get(h)
    if path is None or not Path(path).is_file():
        d = Path(tempfile.mkdtemp(prefix="demfem-sweep-"))
        f = d / f"{h}.fmu"
        f.write_bytes(data)
        path = _FMU_FILES[h] = str(f)
    return Path(path)


def scenario_task(structure: bytes, load: bytes, ident: dict, mass: float, position: list[float], surface: bool,
                  stop: float | None, step: float | None, breach_fraction: float, breach_mass: float) -> dict:
    """One scenario on a worker, from the two archives' bytes; never raises: a failure is a row."""
    t0 = _time.perf_counter()
    base = dict(ident, charge_kg=mass, x=position[0], y=position[1],
                z=position[2] if len(position) > 2 else 0.0, burst="surface" if surface else "free_air")
    try:
        row, _ = dam_chain.run_fmus(ident["scene"], fmu_file(structure), fmu_file(load), mass, position, surface,
                                    stop, step, breach_fraction, breach_mass, set_charge=True)
        row = dict(ident, **row)
    except Exception as e:  # recorded, not lost
        row = dict(base, status="failed", message=f"{type(e).__name__}: {e}".strip()[:500])
    row["wall_s"] = _time.perf_counter() - t0
    try:
        from distributed import get_worker
        row["worker"] = str(get_worker().name)
    except (ImportError, ValueError):
        row["worker"] = str(os.getpid())
    return row


def scene_hash(scene: Path) -> str:
    """SHA-256 (first 16 hex digits) of the scene's text."""
    import hashlib
    return hashlib.sha256(Path(scene).read_bytes()).hexdigest()[:16]


def row_key(r: dict) -> tuple:
    """A row's identity as text, the same whether it comes from a task or from sweep.csv."""
    return tuple(dam_chain._fmt(r.get(k, "")) if isinstance(r.get(k), float) else str(r.get(k, "")) for k in KEY)


def read_rows(path: Path) -> list[dict]:
    """The complete rows of a sweep.csv (a line cut by an interruption is dropped)."""
    import csv
    if not path.is_file():
        return []
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [r for r in rows if r.get("status") in ("ok", "failed") and None not in r.values()]


def _line(r: dict) -> str:
    return ",".join(dam_chain._fmt(r.get(c, "")) for c in COLUMNS) + "\n"


def grid(masses, positions, bursts):
    return list(itertools.product(masses, positions, bursts))


class GridError(ValueError):
    """A grid that does not fit its scene (raised before any scenario runs)."""


def check_grid(scene: Path, masses, positions, bursts, workdir: Path, clamp: bool = False,
               stop: float | None = None) -> None:
    """Refuses, before the sweep starts, a grid that cannot give a result for `scene`:
    - a position with the wrong number of coordinates for the scene's dimension;
    - a position outside the scene's bounding box grown by its largest extent on every side
      (a charge further from the structure than the structure is large is not a scenario of
      this scene: most likely the grid of another scene);
    - a scenario whose scaled distance is out of the Kingery-Bulmash range (without --clamp),
      or whose blast arrives after the stop time or loads below the floor: `demfem
      package-load --strict` is run for every (mass, position, burst) here, in the client.
    Raises GridError naming the scene and every bad position."""
    import tomllib

    dim = tomllib.loads(scene.read_text())["scene"]["dimension"]
    workdir.mkdir(parents=True, exist_ok=True)
    bad = []
    for p in positions:
        if len(p) != dim:
            bad.append(f"position {tuple(p)}: {len(p)} coordinates for a {dim}D scene")
    if bad:
        raise GridError(f"scene {scene}: " + "; ".join(bad))
    bounds = None
    for k, (m, p, b) in enumerate(grid(masses, positions, bursts)):
        field = workdir / f"field{k:03d}.toml"
        args = ["package-load", str(scene), "-o", str(workdir / "preflight.fmu"), "--field", str(field),
                "--charge", repr(float(m)), "--position", ",".join(repr(float(x)) for x in p), "--strict"]
        if b:
            args.append("--surface")
        if clamp:
            args.append("--clamp")
        r = subprocess.run([str(cm.DEMFEM), *args], capture_output=True, text=True)
        if r.returncode != 0:
            why = " ".join(line.removeprefix("error: ") for line in r.stderr.strip().splitlines())
            bad.append(f"{m} kg at {tuple(p)} ({'surface' if b else 'free air'}): {why}")
            continue
        f = tomllib.loads(field.read_text())
        if bounds is None:
            bounds = f.get("bounds")
        arrival = min((a for z in f["zone"] for t in z["terms"] for h in t["history"].values()
                       if (a := h.get("arrival")) is not None), default=0.0)
        if stop is not None and arrival >= stop:
            bad.append(f"{m} kg at {tuple(p)}: the blast arrives at {arrival:.4g} s, after the stop time {stop:.4g} s")
    if bounds is not None:
        lo, hi = bounds
        grow = max(h - l for l, h in zip(lo, hi))
        for p in positions:
            q = list(p) + [0.0] * (3 - len(p))
            if any(x < l - grow or x > h + grow for x, l, h in zip(q, lo, hi)):
                bad.append(f"position {tuple(p)} is outside the scene's bounding box "
                           f"{tuple(lo[:dim])}–{tuple(hi[:dim])} grown by {grow:.3g} m")
    if bad:
        raise GridError(f"scene {scene}: " + "; ".join(bad))


def run_sweep(scene: Path, out: Path, masses, positions, bursts=(False,), workers: int = 2,
              scheduler: str | None = None, stop: float | None = None, step: float | None = None,
              clamp: bool = False, resume: bool = False, scheduler_file: str | None = None,
              breach_fraction: float = 0.05, breach_mass: float | None = None,
              on_row=None) -> tuple[list[dict], float]:
    """Runs the grid; rows are appended to OUT/sweep.csv as they finish (with `resume`, the
    scenarios already there are skipped). Returns (rows in grid order, wall time of the runs);
    `on_row(row)` is called after each row is written."""
    from dask.distributed import Client, LocalCluster, as_completed

    out.mkdir(parents=True, exist_ok=True)
    check_grid(scene, masses, positions, bursts, out / "preflight", clamp, stop)
    structure = cm.package_structure(scene, out / f"{scene.stem}.fmu")
    cases = grid(masses, positions, bursts)
    m0, p0, b0 = cases[0]
    load = cm.package_load(scene, out / f"{scene.stem}_load.fmu", m0, p0, b0, clamp=clamp)
    ident = {"scene": scene.stem, "scene_hash": scene_hash(scene),
             "structure_token": cm.read_model_description(str(structure)).guid,
             "load_token": cm.read_model_description(str(load)).guid}
    if breach_mass is None:
        breach_mass = 0.01 * dam_chain.structure_mass(scene)

    def describe(k):
        m, p, b = cases[k]
        return dict(ident, case=k, charge_kg=float(m), x=float(p[0]), y=float(p[1]),
                    z=float(p[2]) if len(p) > 2 else 0.0, burst="surface" if b else "free_air",
                    stop_s=stop, step_s=step)

    table = out / "sweep.csv"
    done: dict[tuple, dict] = {}
    if resume:
        for r in read_rows(table):
            done.setdefault(tuple(r.get(k, "") for k in KEY), r)
    # Stop and step as a row records them (the structure's default experiment when not given).
    de = cm.read_model_description(str(structure)).defaultExperiment
    stop_v, step_v = stop or float(de.stopTime), step or float(de.stepSize)
    todo = []
    rows: dict[int, dict] = {}
    for k in range(len(cases)):
        d = dict(describe(k), stop_s=stop_v, step_s=step_v)
        prev = done.get(row_key(d))
        if prev is not None:
            rows[k] = dict(prev, case=k)
        else:
            todo.append(k)
    # The file holds the finished rows (and only complete lines) before new ones are appended.
    with open(table, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for k in sorted(rows):
            f.write(_line(rows[k]))
    cluster = None
    if scheduler or scheduler_file:
        client = Client(scheduler, scheduler_file=scheduler_file) if scheduler_file else Client(scheduler)
    else:
        # Worker processes find the example modules on PYTHONPATH and run single-threaded.
        path = os.pathsep.join(x for x in (str(HERE), os.environ.get("PYTHONPATH", "")) if x)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None,
                               env={"RAYON_NUM_THREADS": "1", "PYTHONPATH": path})
        client = Client(cluster)
    t0 = _time.perf_counter()
    try:
        if cluster is None:
            # A remote cluster gets the modules sent. (Not for a LocalCluster: upload_file also
            # reloads them where the scheduler runs, which would be this very process.)
            for m in (HERE / "cosim_master.py", HERE / "dam_chain.py", HERE / "sweep.py"):
                client.upload_file(str(m))
        blobs = client.scatter([structure.read_bytes(), load.read_bytes()], broadcast=True)
        t0 = _time.perf_counter()
        futures = {}
        for k in todo:
            m, p, b = cases[k]
            f = client.submit(scenario_task, blobs[0], blobs[1], ident, float(m), [float(x) for x in p], b,
                              stop, step, breach_fraction, breach_mass, pure=False)
            futures[f] = k
        with open(table, "a") as fh:
            for f in as_completed(list(futures)):
                k = futures[f]
                try:
                    r = f.result()
                except Exception as e:  # the task itself died (killed its workers too often, ...)
                    r = dict(describe(k), status="failed", message=f"task: {type(e).__name__}: {e}")
                r["case"] = k
                rows[k] = r
                fh.write(_line(r))
                fh.flush()
                os.fsync(fh.fileno())
                if on_row is not None:
                    on_row(r)
        wall = _time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    ordered = [rows[k] for k in range(len(cases))]
    return ordered, wall


def write(rows: list[dict], out: Path, name: str = "sweep") -> list[Path]:
    """OUT/NAME.csv in grid order (the same columns as while running), and .parquet."""
    paths = [out / f"{name}.csv"]
    tmp = paths[0].with_suffix(".csv.tmp")
    with open(tmp, "w") as f:
        f.write(",".join(COLUMNS) + "\n")
        for r in rows:
            f.write(_line(r))
    os.replace(tmp, paths[0])
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    cols = list(dict.fromkeys(k for r in rows for k in r))
    table = pa.table({c: [r.get(c) for r in rows] for c in cols})
    pq.write_table(table, out / f"{name}.parquet")
    return paths + [out / f"{name}.parquet"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", type=Path, default=None, help="scene (default: dam.toml if present, else slab.toml)")
    ap.add_argument("--masses", default="0.25,0.5,1.0", help="TNT masses (kg), comma-separated")
    ap.add_argument("--positions", default=None, help='charge centres "x,y[,z];x,y[,z];..." (m)')
    ap.add_argument("--both-bursts", action="store_true", help="free-air and surface for every case")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler", help="address of an existing Dask scheduler (tcp://host:8786)")
    ap.add_argument("--scheduler-file", help="scheduler file of an existing Dask cluster (dask scheduler --scheduler-file)")
    ap.add_argument("--resume", action="store_true", help="skip the scenarios OUT/sweep.csv already has a row for")
    ap.add_argument("--compare-workers", help="e.g. 1,2: run the grid on each worker count, report the speed-up")
    ap.add_argument("--stop", type=float)
    ap.add_argument("--step", type=float)
    ap.add_argument("--clamp", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "sweep")
    a = ap.parse_args(argv)
    scene = a.scene or dam_chain.default_scene()
    if not scene.is_file():
        ap.error(f"scene {scene}: no such file")
    masses = [float(x) for x in a.masses.split(",")]
    if a.positions:
        positions = [[float(x) for x in p.split(",")] for p in a.positions.split(";")]
    elif dam_chain.same_file(scene, dam_chain.SLAB):
        positions = [[0.6, 0.72], [0.3, 0.72]]
    elif dam_chain.same_file(scene, dam_chain.DAM):
        positions = [[0.0, -1.5, 30.5], [-5.0, -1.8, 30.5]]  # 0.5 m above the crest: centre, 5 m off
    else:
        ap.error(f"scene {scene}: --positions is required for scenes other than slab.toml and dam.toml")
    bursts = (False, True) if a.both_bursts else (False,)
    counts = [int(x) for x in a.compare_workers.split(",")] if a.compare_workers else [a.workers]
    walls = {}
    for n in counts:
        out = a.out if len(counts) == 1 else a.out / f"workers{n}"
        try:
            rows, wall = run_sweep(scene, out, masses, positions, bursts, n, a.scheduler, a.stop, a.step, a.clamp,
                                   resume=a.resume, scheduler_file=a.scheduler_file)
        except GridError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        walls[n] = wall
        paths = write(rows, out)
        ok = sum(r["status"] == "ok" for r in rows)
        remote = a.scheduler or a.scheduler_file
        print(f"{len(rows)} scenarios on {n if not remote else 'the cluster'} worker(s): {ok} ok, "
              f"{len(rows) - ok} failed, sweep wall {wall:.2f} s ({3600 * len(rows) / max(wall, 1e-9):.0f} scenarios/h) "
              f"-> {', '.join(map(str, paths))}")
        keys = ["case", "charge_kg", "x", "y", "burst", "status", "indicator", "added_convertedFraction",
                "damage_depth_m", "breach_zones",
                "damage.brokenBondFraction", "fragments.ejectedMass", "fragments.maxSpeed", "peak_pressure_Pa",
                "wall_s"]
        print(" | ".join(keys))
        for r in rows:
            print(" | ".join(f"{r.get(k, ''):.4g}" if isinstance(r.get(k), float) else str(r.get(k, "")) for k in keys))
    if len(counts) > 1:
        base = walls[counts[0]]
        for n in counts:
            print(f"workers {n}: {walls[n]:.2f} s, speed-up {base / walls[n]:.2f} over {counts[0]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
