"""FMI call-sequence torture (issue 8): seeded random sequences of FMI 3.0 calls through FMPy's
low-level API on small scenes, checked against a reference model of the Co-Simulation state
machine (FMI 3.0 §2.2.4 as src/fmi/instance.rs implements it).

Every call's status must be the one the reference predicts: fmi3OK for a legal call with good
arguments; fmi3Error for a call in the wrong mode, a bad value (pressure NaN, ±inf, negative;
a parameter out of range or after initialization), a step off the FMU's time, of size ≤ 0 or
past the stop time, an unknown value reference or a wrong nValues; fmi3OK or fmi3Discard for a
legal fmi3DoStep (1e12 Pa may trip the solver's guards: Discard leaves the state as before the
step, so the time must not move). fmi3Warning and fmi3Fatal never occur. An fmi3Error moves the
instance to the Error mode, from which only fmi3SetFMUState, fmi3Reset and fmi3FreeInstance
lead on. Outputs are never NaN or infinite. After fmi3Reset a fixed protocol gives outputs
bit-equal to a fresh instance's.

Each batch of sequences runs in a subprocess (`python test_torture.py WORKER ...`) so that a
crash (a panic across the C boundary aborts) fails the test with the seed that caused it
instead of killing pytest. Default: 3 scenes × 40 sequences × 60 calls (about 30 s). Longer:
`DEMFEM_TORTURE=400 pytest tests/python/test_torture.py` (sequences per scene).
"""

from __future__ import annotations

import json
import math
import os
import random
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers import ROOT, package

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
I, INIT, STEP, TERM, ERR = "Instantiated", "InitializationMode", "StepMode", "Terminated", "Error"
SEQUENCES = int(os.environ.get("DEMFEM_TORTURE", "40"))
CALLS = 60
STOP = 2e-4  # s: stopTime given to fmi3EnterInitializationMode in most sequences

# Which modes each function is allowed in (FMI 3.0 Table 2, Co-Simulation without event mode).
ALLOWED = {
    "set_input": {I, INIT, STEP},
    "set_param": {I, INIT},
    "get": {INIT, STEP, TERM},
    "enter_init": {I},
    "exit_init": {INIT},
    "do_step": {STEP},
    "terminate": {STEP},
    "reset": {I, INIT, STEP, TERM, ERR},
    "get_state": {I, INIT, STEP, TERM},
    "set_state": {I, INIT, STEP, TERM, ERR},
    "serialize": {I, INIT, STEP, TERM},
    "deserialize": {I, INIT, STEP, TERM, ERR},
}

PRESSURES_GOOD = [0.0, 1e3, 1e5, 2e6, 1e12, 5e-324, -1.0, -101325.0]
PRESSURES_BAD = [-101325.5, -1e12, float("nan"), float("inf"), float("-inf")]
STEPS_GOOD = [1e-300, 1e-15, 1e-12, 1e-9, 3.7e-7, 1e-6, 2.5e-6, 1e-5, 3.3e-5]
STEPS_BAD = [0.0, -1e-6, float("nan"), float("inf")]


def protocol(s) -> np.ndarray:
    """A fixed run from a just-instantiated (or reset) instance: its outputs after 4 steps."""
    s.fmu.enterInitializationMode(startTime=0.0, stopTime=STOP)
    s.fmu.exitInitializationMode()
    t = 0.0
    for k in range(4):
        s.set_pressures(1e5 * (k + 1))
        _, t = s.step(t, 5e-6)
    return s.outputs()


def status_of(f, *a, **kw):
    """(status, result) of an FMPy call."""
    from fmpy.fmi1 import FMICallException

    try:
        return OK, f(*a, **kw)
    except FMICallException as e:
        return e.status, None


def run_sequence(fmu: Path, seed: int, reference: np.ndarray) -> dict:
    """One random sequence; returns counts of statuses per call kind. Raises on a violation."""
    from helpers import Slave

    rng = random.Random(seed)
    s = Slave(fmu, name=f"torture{seed}")
    mode, t, stop = I, 0.0, None
    states: list = []  # (handle, mode, time, stop, dtSafety) of states taken
    counts: dict[str, list[int]] = {}
    last_st = [OK]  # status of the last call made
    param_vr = s.vr.get("solver.dtSafety")
    pv = {v.name: v for v in s.md.modelVariables}.get("solver.dtSafety")
    lo, hi = (float(pv.min) if pv.min is not None else -math.inf), (float(pv.max) if pv.max is not None else math.inf)
    start_dt = float(pv.start)
    dt_safety = start_dt  # the value the scene is built with; 0 < x ≤ 1 is valid (scene check)

    def expect(kind: str, got: int, want: set[int], what: str):
        counts.setdefault(kind, [0] * 5)[got] += 1
        last_st[0] = got
        assert got in want, f"seed {seed}: {what} in {mode} returned {got}, expected one of {sorted(want)}\n{s.log_text()[-2000:]}"

    def legal(kind):
        return mode in ALLOWED[kind]

    try:
        for _ in range(CALLS):
            last_st[0] = OK
            # Mostly calls the current mode allows (so sequences get deep into step mode), the
            # rest anything at all, bad calls included.
            weight = {"do_step": 6, "set_input": 3, "get": 3, "get_state": 2}
            pool = [k for k in ALLOWED if mode in ALLOWED[k]] if rng.random() < 0.8 else list(ALLOWED) + ["get_bad"]
            op = rng.choices(pool, weights=[weight.get(k, 1) for k in pool])[0]
            new_mode = mode
            # A legal call whose value is refused (bad pressure, out-of-range parameter, wrong
            # nValues) returns fmi3Error but leaves the instance in its mode (README).
            refused = False
            if op == "set_input" and s.inputs:
                good = rng.random() < 0.85
                p = rng.choice(PRESSURES_GOOD if good else PRESSURES_BAD)
                st, _ = status_of(s.fmu.setFloat64, s.inputs, [p] * len(s.inputs))
                ok = legal(op) and good
                expect(op, st, {OK} if ok else {ERROR}, f"setFloat64(pressure = {p})")
                refused = legal(op) and not good
            elif op == "set_param" and param_vr is not None:
                good = rng.random() < 0.8
                x = rng.choice([0.5, 0.9, 1.0]) if good else rng.choice([0.0, 1.5, -1.0, float("nan")])
                st, _ = status_of(s.fmu.setFloat64, [param_vr], [x])
                # Out of the declared range: refused at once; in range but invalid for the scene
                # (0): accepted, refused when the scene is built.
                in_range = math.isfinite(x) and lo <= x <= hi
                expect(op, st, {OK} if (legal(op) and in_range) else {ERROR}, f"setFloat64(solver.dtSafety = {x})")
                refused = legal(op) and not in_range
                if st == OK:
                    dt_safety = x
            elif op == "get":
                st, _ = status_of(s.outputs)
                builds = mode != INIT or 0.0 < dt_safety <= 1.0
                expect(op, st, {OK} if (legal(op) and builds) else {ERROR}, "getFloat64(outputs)")
                if st == OK:
                    out = s.outputs()
                    assert np.all(np.isfinite(out)), f"seed {seed}: non-finite output {out}"
                    st, tt = status_of(s.get, "time")
                    assert st == OK and tt == t, f"seed {seed}: time {tt}, expected {t}"
            elif op == "get_bad":
                bad = rng.choice(["vr", "n"])
                if bad == "vr":
                    st, _ = status_of(s.fmu.getFloat64, [987654321])
                else:
                    f64 = [vr for vr, ty in zip(s.outs, s.out_types) if ty == "Float64"]
                    st, _ = status_of(s.fmu.getFloat64, f64, len(f64) + 1)
                    refused = mode in ALLOWED["get"]
                expect(op, st, {ERROR}, f"getFloat64 with a bad {bad}")
            elif op == "enter_init":
                stop = STOP if rng.random() < 0.8 else None
                st, _ = status_of(s.fmu.enterInitializationMode, startTime=0.0, stopTime=stop)
                expect(op, st, {OK} if legal(op) else {ERROR}, "enterInitializationMode")
                if st == OK:
                    new_mode, t = INIT, 0.0
            elif op == "exit_init":
                st, _ = status_of(s.fmu.exitInitializationMode)
                builds = 0.0 < dt_safety <= 1.0
                expect(op, st, {OK} if (legal(op) and builds) else {ERROR}, "exitInitializationMode")
                if st == OK:
                    new_mode = STEP
            elif op == "do_step":
                r = rng.random()
                tc = t
                if r < 0.04:
                    h = rng.choice(STEPS_BAD)
                elif r < 0.07:
                    h, tc = 1e-6, t + rng.choice([1e-6, -1e-6, 1e-3])
                elif r < 0.1:
                    h = rng.choice([1.0, 1e3])  # huge: past the stop time, or a long step
                    if stop is None:
                        h = 1e-4  # without a stop time a huge step is just long work
                else:
                    h = rng.choice(STEPS_GOOD) * rng.choice([1.0, 1.37, 0.5])
                good = math.isfinite(h) and h > 0 and tc == t and (stop is None or t + h <= stop * (1 + 1e-12))
                st, res = status_of(s.step, tc, h)
                expect(op, st, {OK, DISCARD} if (legal(op) and good) else {ERROR}, f"doStep(t = {tc}, h = {h})")
                if st == OK:
                    early, last = res
                    assert not early and last >= t, (seed, early, last, t)
                    t = last
                if st == DISCARD:
                    st2, tt = status_of(s.get, "time")
                    assert st2 == OK and tt == t, f"seed {seed}: after Discard the time is {tt}, expected {t}"
            elif op == "terminate":
                st, _ = status_of(s.fmu.terminate)
                expect(op, st, {OK} if legal(op) else {ERROR}, "terminate")
                if st == OK:
                    new_mode = TERM
            elif op == "reset":
                st, _ = status_of(s.fmu.reset)
                expect(op, st, {OK}, "reset")
                new_mode, t, stop, dt_safety = I, 0.0, None, start_dt
                if rng.random() < 0.3:
                    got = protocol(s)
                    np.testing.assert_array_equal(got.view(np.uint64), reference.view(np.uint64),
                                                  err_msg=f"seed {seed}: after fmi3Reset the run differs from a fresh instance's")
                    new_mode, t, stop = STEP, 20e-6, STOP
            elif op == "get_state":
                st, h = status_of(s.fmu.getFMUState)
                expect(op, st, {OK} if legal(op) else {ERROR}, "getFMUState")
                if st == OK:
                    states.append((h, mode, t, stop, dt_safety))
            elif op == "set_state" and states:
                h, m, tt, sp, dts = rng.choice(states)
                st, _ = status_of(s.fmu.setFMUState, h)
                expect(op, st, {OK} if legal(op) else {ERROR}, "setFMUState")
                if st == OK:
                    new_mode, t, stop, dt_safety = m, tt, sp, dts
            elif op == "serialize" and states:
                h, m, tt, sp, dts = rng.choice(states)
                st, blob = status_of(s.fmu.serializeFMUState, h)
                expect(op, st, {OK} if legal(op) else {ERROR}, "serializeFMUState")
                if st == OK:
                    cut = rng.choice([None, None, len(blob) // 2, 20])
                    data = blob if cut is None else blob[:cut]
                    st, h2 = status_of(s.fmu.deserializeFMUState, data)
                    expect("deserialize", st, {OK} if (legal("deserialize") and cut is None) else {ERROR},
                           f"deserializeFMUState({len(data)} of {len(blob)} bytes)")
                    if st == OK:
                        assert s.fmu.serializeFMUState(h2) == blob, f"seed {seed}: serialize ∘ deserialize = identity"
                        states.append((h2, m, tt, sp, dts))
            # Every other fmi3Error moves the instance to the Error mode.
            mode = ERR if (last_st[0] == ERROR and not refused) else new_mode
        for h, *_ in states:
            st, _ = status_of(s.fmu.freeFMUState, h)
            assert st == OK
    finally:
        s.free()
    return counts


def worker(fmu: str, first: int, n: int, reference: list[float]):
    ref = np.array(reference)
    total: dict[str, list[int]] = {}
    for seed in range(first, first + n):
        print(f"SEED {seed}", flush=True)
        c = run_sequence(Path(fmu), seed, ref)
        for k, v in c.items():
            acc = total.setdefault(k, [0] * 5)
            for i in range(5):
                acc[i] += v[i]
    print("COUNTS " + json.dumps(total), flush=True)


@pytest.fixture(scope="module")
def torture_fmus(fmus, tmp_path_factory):
    d = tmp_path_factory.mktemp("torture")
    small = package(ROOT / "tests/scenes/good/adaptive_impact_small.toml", d / "adaptive_impact_small.fmu")
    return {"collision": fmus["collision"], "box_pulse": fmus["box_pulse"], "adaptive_impact_small": small}


@pytest.mark.parametrize("scene", ["collision", "box_pulse", "adaptive_impact_small"])
def test_random_call_sequences_follow_the_standard(torture_fmus, scene):
    from helpers import Slave

    fmu = torture_fmus[scene]
    s = Slave(fmu, name="fresh")
    try:
        reference = protocol(s)
    finally:
        s.free()
    assert np.all(np.isfinite(reference))
    seed0 = 1000 * (1 + ["collision", "box_pulse", "adaptive_impact_small"].index(scene))
    r = subprocess.run(
        [sys.executable, __file__, "WORKER", str(fmu), str(seed0), str(SEQUENCES), json.dumps(reference.tolist())],
        capture_output=True, text=True, timeout=1800,
    )
    seeds = [l for l in r.stdout.splitlines() if l.startswith("SEED")]
    assert r.returncode == 0, (
        f"{scene}: worker {'crashed (signal ' + str(-r.returncode) + ')' if r.returncode < 0 else 'failed'} "
        f"in {seeds[-1] if seeds else 'setup'}\n{r.stderr[-4000:]}"
    )
    counts = json.loads(next(l for l in r.stdout.splitlines() if l.startswith("COUNTS"))[7:])
    assert len(seeds) == SEQUENCES
    # The sequences reached every kind of call, legal and illegal.
    for kind in ("do_step", "get", "reset", "get_state", "enter_init", "exit_init", "terminate"):
        assert sum(counts.get(kind, [0])) > 0, (kind, counts)
    assert sum(c[ERROR] for c in counts.values()) > 0 and sum(c[OK] for c in counts.values()) > 0
    assert counts["do_step"][OK] > 0
    assert all(c[WARNING] == 0 and c[FATAL] == 0 for c in counts.values())
    print(f"{scene}: {SEQUENCES} sequences × {CALLS} calls; statuses [OK, Warning, Discard, Error, Fatal] per call: {counts}")


if __name__ == "__main__" and len(sys.argv) > 1 and sys.argv[1] == "WORKER":
    worker(sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), json.loads(sys.argv[5]))
