"""Issue 19.2: a real cluster, nothing lost. `dask scheduler` and two `dask worker` processes
over TCP (not a LocalCluster), started here; the sweep (examples/sweep.py) ships the two FMUs
as bytes, so the workers run in a scratch folder without the demfem binary on their PATH
or the scene.

Facts checked:
- the cluster's rows equal the LocalCluster's rows (every column but the wall time and the
  worker's name): a scenario is deterministic (RAYON_NUM_THREADS=1 in both);
- a worker killed (SIGKILL) after the first row is written: every scenario still has exactly
  one row, status ok, equal to the LocalCluster's (the scheduler re-ran the dead worker's
  tasks on the other one);
- rows are in sweep.csv as they finish, with the scene hash and both instantiation tokens, and
  `resume` runs only the scenarios without a row.
Cost: the slab, 6 scenarios of 1 ms (~1 s each), four sweeps, ~95 s with the clusters' start:
marked slow (`.venv/bin/python -m pytest tests/python/test_cluster.py -m slow`).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import sweep
from helpers import ROOT

pytestmark = pytest.mark.slow

SLAB = ROOT / "examples" / "scenes" / "slab.toml"
MASSES = [0.1, 0.5, 1.0]
POSITIONS = [[0.6, 0.72], [0.3, 0.72]]
STOP, STEP = 1e-3, 2e-5
IGNORE = {"wall_s", "worker"}
DASK = Path(sys.executable).parent / "dask"


def comparable(rows):
    return [{k: v for k, v in r.items() if k not in IGNORE} for r in rows]


class Cluster:
    """`dask scheduler` + `dask worker` processes (no nanny: a killed worker stays dead)."""

    def __init__(self, tmp: Path, workers: int = 2):
        self.file = tmp / "scheduler.json"
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        env.pop("PYTHONPATH", None)  # the workers get the example modules by upload_file
        scratch = tmp / "workers"
        scratch.mkdir()
        self.procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0",
                                        "--no-dashboard", "--scheduler-file", str(self.file)],
                                       cwd=scratch, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
        for _ in range(100):
            if self.file.is_file() and self.file.stat().st_size > 0:
                break
            time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith("tcp://")
        self.workers = {}
        for i in range(workers):
            name = f"w{i}"
            self.workers[name] = subprocess.Popen(
                [str(DASK), "worker", self.address, "--nthreads", "1", "--no-nanny", "--no-dashboard",
                 "--name", name], cwd=scratch, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            self.procs.append(self.workers[name])
        from dask.distributed import Client
        with Client(self.address) as c:
            c.wait_for_workers(workers, timeout=60)

    def kill(self, name: str):
        self.workers[name].send_signal(signal.SIGKILL)
        self.workers[name].wait()

    def close(self):
        for p in reversed(self.procs):
            if p.poll() is None:
                p.terminate()
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    rows, _ = sweep.run_sweep(SLAB, tmp_path_factory.mktemp("local"), MASSES, POSITIONS, workers=2,
                              stop=STOP, step=STEP)
    assert all(r["status"] == "ok" for r in rows), [r.get("message") for r in rows]
    return rows


def test_a_tcp_cluster_gives_the_local_cluster_rows(tmp_path, local_rows):
    c = Cluster(tmp_path)
    try:
        rows, _ = sweep.run_sweep(SLAB, tmp_path / "out", MASSES, POSITIONS, scheduler=c.address,
                                  stop=STOP, step=STEP)
    finally:
        c.close()
    assert comparable(rows) == comparable(local_rows)
    assert {r["worker"] for r in rows} <= {"w0", "w1"}
    # Every row carries the scene hash and the two tokens; the load FMU is one for the sweep.
    assert len({(r["scene_hash"], r["structure_token"], r["load_token"]) for r in rows}) == 1
    on_disk = sweep.read_rows(tmp_path / "out" / "sweep.csv")
    assert sorted(int(r["case"]) for r in on_disk) == list(range(len(rows)))  # in finishing order


def test_a_worker_killed_mid_sweep_loses_no_row(tmp_path, local_rows):
    c = Cluster(tmp_path)
    seen = []

    def on_row(r):
        seen.append(r["case"])
        if len(seen) == 1:
            c.kill("w0")

    try:
        rows, _ = sweep.run_sweep(SLAB, tmp_path / "out", MASSES, POSITIONS, scheduler=c.address,
                                  stop=STOP, step=STEP, on_row=on_row)
    finally:
        c.close()
    assert sorted(seen) == list(range(len(MASSES) * len(POSITIONS)))  # each once
    assert comparable(rows) == comparable(local_rows)
    # After the kill only w1 is left: it ran what w0 had.
    assert [r["worker"] for r in rows].count("w1") >= len(rows) - 1
    assert len(sweep.read_rows(tmp_path / "out" / "sweep.csv")) == len(rows)


def test_rows_are_written_as_they_finish_and_resume_skips_them(tmp_path, local_rows):
    out = tmp_path / "out"
    lines = []

    def on_row(r):
        lines.append(len(sweep.read_rows(out / "sweep.csv")))

    first, _ = sweep.run_sweep(SLAB, out, MASSES[:2], POSITIONS, workers=2, stop=STOP, step=STEP, on_row=on_row)
    assert lines == [1, 2, 3, 4]  # on disk one by one, before the sweep ends
    ran = []
    rows, _ = sweep.run_sweep(SLAB, out, MASSES, POSITIONS, workers=2, stop=STOP, step=STEP, resume=True,
                              on_row=lambda r: ran.append((r["charge_kg"], r["x"])))
    assert sorted(ran) == [(1.0, 0.3), (1.0, 0.6)]  # only the two scenarios without a row
    on_disk = sweep.read_rows(out / "sweep.csv")
    assert len(on_disk) == len(rows) == 6
    assert len({sweep.row_key(r) for r in on_disk}) == 6  # no duplicate
    # The resumed rows are the finished ones (as text), the new ones the LocalCluster's.
    for r, ref in zip(rows, local_rows):
        assert r["status"] == "ok"
        assert float(r["damage.convertedFraction"]) == ref["damage.convertedFraction"]
