#!/usr/bin/env python3
"""FMU overhead through FMPy against the CLI, in process CPU time (docs/performance.md, "FMU
overhead against the CLI").

The scene with every zone history replaced by a constant 2^20 Pa (the FMU's held input and
the CLI's history then load it identically), at n = 1, 10, 100 subcycles per communication
step (h = 0.999 n dt, dt from `demfem check --json`):
- FMU: FMPy's low-level FMU3Slave loop as an importer drives it, per step one setFloat64 of
  the inputs, doStep, one getFloat64 of every Float64 output and one getUInt64 of the counts;
  the CPU time of that loop (time.process_time of the child process, Python included).
- CLI: `demfem run --threads 1 --quiet` of the same scene with output interval h (series.csv
  written, no VTK), its CPU time (user + system, getrusage of the child) minus that of a run of
  one output interval (the build and start-up).
Both sides run one thread (RAYON_NUM_THREADS=1, --threads 1) and are started at the same
moment, side by side, so that they see the same load. Prints a table of CPU µs per subcycle
(best of --repeats for each side).

    .venv/bin/python tools/fmu_overhead_fmpy.py [SCENE.toml ...] [--subcycles 3000] [--n 1 10 100]
        [--repeats 3] [--demo]

--demo also times the demo (examples/fmpy_blast.py's simulate_fmu of the wall scene through its
blast) against `demfem run` of the same scene, CPU time, one thread.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEMFEM = Path(os.environ.get("DEMFEM_BIN", ROOT / "target" / "release" / "demfem"))
P = 2.0**20
ENV = dict(os.environ, RAYON_NUM_THREADS="1")


def constant(text: str) -> str:
    return re.sub(r"^history\s*=.*$", f"history = {{ step = {{ value = {P!r} }} }}", text, flags=re.M)


def _set(text: str, table: str, key: str, value: float) -> str:
    """Sets `key = value` in the [table] table of a scene file (replacing or adding it, and the
    table)."""
    lines = text.splitlines()
    start = next((i for i, l in enumerate(lines) if l.strip() == f"[{table}]"), None)
    if start is None:
        lines += ["", f"[{table}]"]
        start = len(lines) - 1
    end = next((i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("[")), len(lines))
    for i in range(start + 1, end):
        if re.match(rf"\s*{key}\s*=", lines[i]):
            lines[i] = f"{key} = {value!r}"
            break
    else:
        lines.insert(start + 1, f"{key} = {value!r}")
    return "\n".join(lines) + "\n"


def scene_with(text: str, end: float, h: float) -> str:
    for k, v in (("end_time", end), ("output_interval", h), ("vtk_interval", 0.0)):
        text = _set(text, "scene", k, v)
    # A constant load switched on at t = 0 puts box_pulse's energy balance 6 % off within its
    # first subcycles, past the default guard (5 %), on both sides alike: this measures the
    # cost of the steps, not the guard (as benches/fmu_overhead.rs).
    return _set(text, "solver", "energy_guard", 1e9)


def child_cpu(proc: subprocess.Popen) -> tuple[float, int]:
    """Waits for `proc`; its user + system CPU time (s) and exit code."""
    _, status, ru = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return ru.ru_utime + ru.ru_stime, proc.returncode


def fmu_child(fmu: str, h: float, steps: int) -> None:
    """Runs in a child process: the FMPy loop; prints {"cpu": s, "substeps": n}."""
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(fmu)
    d = extract(fmu)
    s = FMU3Slave(guid=md.instantiationToken, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    var = md.modelVariables
    inputs = [v.valueReference for v in var if v.causality == "input"]
    fo = [v.valueReference for v in var if v.causality == "output" and v.type == "Float64"]
    uo = [v.valueReference for v in var if v.causality == "output" and v.type == "UInt64"]
    k_sub = [v.name for v in var if v.causality == "output" and v.type == "UInt64"].index("solver.substeps")
    p = [P] * len(inputs)
    t, substeps = 0.0, 0
    c0 = time.process_time()
    for k in range(steps):
        if inputs:
            s.setFloat64(inputs, p)
        t_next = (k + 1) * h
        s.doStep(t, t_next - t)
        t = t_next
        s.getFloat64(fo)
        substeps += s.getUInt64(uo)[k_sub]
    cpu = time.process_time() - c0
    s.terminate()
    s.freeInstance()
    print(json.dumps({"cpu": cpu, "substeps": substeps}))


def cli_substeps(out: Path) -> int:
    import numpy as np

    a = np.genfromtxt(out / "series.csv", delimiter=",", names=True, deletechars="")
    return int(a["solver.substeps"].sum())


def measure(scene: Path, work: Path, n: int, subcycles: int) -> tuple[float, float]:
    text = constant(scene.read_text())
    info = json.loads(subprocess.run([str(DEMFEM), "check", str(scene), "--json"], capture_output=True,
                                     text=True, check=True).stdout)
    h = 0.999 * n * info["dt"]
    steps = max(3, subcycles // n)
    # Scene paths (meshes) are relative to the scene file: keep the copies next to the original.
    full = scene.parent / f".bench_{os.getpid()}_{scene.stem}_{n}.toml"
    one = scene.parent / f".bench_{os.getpid()}_{scene.stem}_{n}_one.toml"
    fmu = work / f"{scene.stem}_{n}.fmu"
    try:
        full.write_text(scene_with(text, steps * h, h))
        one.write_text(scene_with(text, h, h))
        subprocess.run([str(DEMFEM), "package", str(full), "-o", str(fmu)], capture_output=True, check=True)
        run = lambda s, o: subprocess.Popen([str(DEMFEM), "run", str(s), "--out", str(o), "--threads", "1", "--quiet"],
                                            env=ENV, stdout=subprocess.DEVNULL)
        # Side by side: the CLI's run and the FMU's loop started together.
        f = subprocess.Popen([sys.executable, __file__, "--child", str(fmu), repr(h), str(steps)], env=ENV,
                             stdout=subprocess.PIPE, text=True)
        c = run(full, work / f"out_{n}")
        out = f.stdout.read()
        cpu_c, rc = child_cpu(c)
        assert rc == 0, "demfem run failed"
        _, rc = child_cpu(f)
        assert rc == 0, "FMU loop failed"
        r = json.loads(out)
        c1 = run(one, work / f"one_{n}")
        cpu_1, rc = child_cpu(c1)
        assert rc == 0
        sub_c = cli_substeps(work / f"out_{n}") - cli_substeps(work / f"one_{n}")
        assert r["substeps"] == cli_substeps(work / f"out_{n}"), (r["substeps"], cli_substeps(work / f"out_{n}"))
        return (cpu_c - cpu_1) / sub_c * 1e6, r["cpu"] / r["substeps"] * 1e6
    finally:
        full.unlink(missing_ok=True)
        one.unlink(missing_ok=True)


def demo(work: Path) -> tuple[float, float]:
    """CPU s of the demo's simulate_fmu (wall scene, its blast) and of `demfem run` of the scene."""
    scene = ROOT / "examples" / "scenes" / "wall.toml"
    code = f"""
import sys, time, resource
sys.argv = ["fmpy_blast.py", {str(scene)!r}, "--out", {str(work / 'demo.png')!r}]
sys.path.insert(0, {str(ROOT / 'examples')!r})
import fmpy
real = fmpy.simulate_fmu
def timed(*a, **k):
    c0 = time.process_time()
    r = real(*a, **k)
    print("DEMO_CPU", time.process_time() - c0, flush=True)
    return r
fmpy.simulate_fmu = timed
import fmpy_blast
fmpy_blast.main()
"""
    f = subprocess.Popen([sys.executable, "-c", code], env=ENV, stdout=subprocess.PIPE, text=True, cwd=work)
    c = subprocess.Popen([str(DEMFEM), "run", str(scene), "--out", str(work / "demo_cli"), "--threads", "1", "--quiet"],
                         env=ENV, stdout=subprocess.DEVNULL)
    out = f.stdout.read()
    cpu_c, rc = child_cpu(c)
    assert rc == 0
    _, rc = child_cpu(f)
    m = re.search(r"DEMO_CPU (\S+)", out)
    assert m, out[-2000:]
    if rc != 0:
        print(f"note: fmpy_blast.py failed after simulate_fmu (exit {rc}); its simulate_fmu was timed")
    return cpu_c, float(m.group(1))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        fmu_child(sys.argv[2], float(sys.argv[3]), int(sys.argv[4]))
        return
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenes", nargs="*", type=Path)
    ap.add_argument("--subcycles", type=int, default=3000)
    ap.add_argument("--demo", action="store_true")
    ap.add_argument("--n", type=int, nargs="+", default=[1, 10, 100], help="subcycles per step")
    ap.add_argument("--repeats", type=int, default=1, help="best of (CPU time of each side)")
    a = ap.parse_args()
    scenes = a.scenes or [ROOT / "examples/scenes/verify/box_pulse.toml", ROOT / "examples/scenes/verify/lattice_wave.toml"]
    with tempfile.TemporaryDirectory(prefix="demfem-overhead-") as d:
        work = Path(d)
        print("| scene | subcycles/step | CLI CPU µs/subcycle | FMU (FMPy) CPU µs/subcycle | FMU/CLI |")
        print("|---|---|---|---|---|")
        for s in scenes:
            for n in a.n:
                runs = [measure(s.resolve(), work, n, a.subcycles) for _ in range(a.repeats)]
                c, f = min(r[0] for r in runs), min(r[1] for r in runs)
                print(f"| {s.stem} | {n} | {c:.1f} | {f:.1f} | {f / c:.3f} |", flush=True)
        if a.demo:
            c, f = demo(work)
            print(f"\ndemo (wall scene, fmpy_blast.py's simulate_fmu) CPU {f:.2f} s, `demfem run` CPU {c:.2f} s "
                  f"(build included in both): {f / c:.3f}")


if __name__ == "__main__":
    main()
