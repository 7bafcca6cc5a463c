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
- Each scenario is one Dask task: it packages its load FMU, runs the coupled co-simulation
  and returns its summary row (dam_chain.run_scenario) with its wall time. A scenario that
  raises (a bad position, a scaled distance out of range, a crashed FMU) is a row with
  status "failed" and the message; a co-simulation that stops on fmi3Discard is a row with
  status "failed" and the FMU's reason. Nothing is lost.
- Cluster: a LocalCluster of --workers processes with one thread each (default), or the
  cluster at --scheduler. The structure FMU is packaged once by the client; workers need
  the same file system (the FMU, the demfem binary, the scene) — true for a LocalCluster, and
  for a cluster on a shared file system. The example modules reach LocalCluster workers by
  PYTHONPATH and a remote cluster's by upload_file. RAYON_NUM_THREADS=1 is set for
  LocalCluster workers so that processes, not threads, share the cores.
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


def scenario_task(scene: str, structure: str, mass: float, position: list[float], surface: bool, workdir: str,
                  stop: float | None, step: float | None, clamp: bool, demfem: str) -> dict:
    """One scenario; never raises: a failure is a row."""
    t0 = _time.perf_counter()
    # The modules were uploaded to the worker's scratch folder: their ROOT is not the repo's.
    cm.DEMFEM = Path(demfem)
    base = {"scene": Path(scene).stem, "charge_kg": mass, "x": position[0], "y": position[1],
            "z": position[2] if len(position) > 2 else 0.0, "burst": "surface" if surface else "free_air"}
    try:
        row, _ = dam_chain.run_scenario(Path(scene), Path(structure), mass, position, surface, Path(workdir),
                                        stop, step, clamp=clamp)
    except Exception as e:  # recorded, not lost
        row = dict(base, status="failed", message=f"{type(e).__name__}: {e}".strip()[:500])
    row["wall_s"] = _time.perf_counter() - t0
    row["worker"] = os.environ.get("DASK_WORKER_NAME", str(os.getpid()))
    return row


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
              clamp: bool = False) -> tuple[list[dict], float]:
    """Runs the grid; returns (rows in grid order, wall time of the whole sweep)."""
    from dask.distributed import Client, LocalCluster

    out.mkdir(parents=True, exist_ok=True)
    check_grid(scene, masses, positions, bursts, out / "preflight", clamp, stop)
    structure = cm.package_structure(scene, out / f"{scene.stem}.fmu")
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        # Worker processes find the example modules on PYTHONPATH and run single-threaded.
        path = os.pathsep.join(x for x in (str(HERE), os.environ.get("PYTHONPATH", "")) if x)
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=None,
                               env={"RAYON_NUM_THREADS": "1", "PYTHONPATH": path})
        client = Client(cluster)
    demfem = str(cm.DEMFEM)
    try:
        if scheduler:
            # A remote cluster gets the modules sent. (Not for a LocalCluster: upload_file also
            # reloads them where the scheduler runs, which would be this very process.)
            for m in (HERE / "cosim_master.py", HERE / "dam_chain.py", HERE / "sweep.py"):
                client.upload_file(str(m))
        cases = grid(masses, positions, bursts)
        t0 = _time.perf_counter()
        futures = [client.submit(scenario_task, str(scene), str(structure), m, list(p), b,
                                 str(out / f"case{k:03d}"), stop, step, clamp, demfem, pure=False)
                   for k, (m, p, b) in enumerate(cases)]
        rows = []
        for k, f in enumerate(futures):
            try:
                rows.append(f.result())
            except Exception as e:  # the task itself died (worker lost, ...)
                m, p, b = cases[k]
                rows.append({"scene": scene.stem, "charge_kg": m, "x": p[0], "y": p[1],
                             "z": p[2] if len(p) > 2 else 0.0, "burst": "surface" if b else "free_air",
                             "status": "failed", "message": f"task: {type(e).__name__}: {e}"})
        wall = _time.perf_counter() - t0
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    for k, r in enumerate(rows):
        r["case"] = k
    return rows, wall


def write(rows: list[dict], out: Path, name: str = "sweep") -> list[Path]:
    paths = [out / f"{name}.csv"]
    dam_chain.write_table(rows, paths[0])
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
    ap.add_argument("--scheduler", help="address of an existing Dask scheduler")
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
            rows, wall = run_sweep(scene, out, masses, positions, bursts, n, a.scheduler, a.stop, a.step, a.clamp)
        except GridError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        walls[n] = wall
        paths = write(rows, out)
        ok = sum(r["status"] == "ok" for r in rows)
        print(f"{len(rows)} scenarios on {n if not a.scheduler else 'the cluster'} worker(s): {ok} ok, "
              f"{len(rows) - ok} failed, sweep wall {wall:.2f} s -> {', '.join(map(str, paths))}")
        keys = ["case", "charge_kg", "x", "y", "burst", "status", "indicator", "added_convertedFraction",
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
