"""Helpers of the FMPy tests: packaging scenes, FMU variables, inputs, a low-level instance."""

from __future__ import annotations

import math
import os
import re
import shutil
import subprocess
import tomllib
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave

ROOT = Path(__file__).resolve().parents[2]
DEMFEM = Path(os.environ.get("DEMFEM_BIN", ROOT / "target" / "release" / "demfem"))
VERIFY_SCENES = sorted((ROOT / "examples" / "scenes" / "verify").glob("*.toml"))

#: The 75 functions of fmi3Functions.h.
FMI3_FUNCTIONS = """
fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateModelExchange fmi3InstantiateCoSimulation
fmi3InstantiateScheduledExecution fmi3FreeInstance fmi3EnterInitializationMode
fmi3ExitInitializationMode fmi3EnterEventMode fmi3Terminate fmi3Reset fmi3GetFloat32
fmi3GetFloat64 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16 fmi3GetUInt16 fmi3GetInt32 fmi3GetUInt32
fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean fmi3GetString fmi3GetBinary fmi3GetClock
fmi3SetFloat32 fmi3SetFloat64 fmi3SetInt8 fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetInt32
fmi3SetUInt32 fmi3SetInt64 fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary fmi3SetClock
fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies fmi3GetFMUState fmi3SetFMUState
fmi3FreeFMUState fmi3SerializedFMUStateSize fmi3SerializeFMUState fmi3DeserializeFMUState
fmi3GetDirectionalDerivative fmi3GetAdjointDerivative fmi3EnterConfigurationMode
fmi3ExitConfigurationMode fmi3GetIntervalDecimal fmi3GetIntervalFraction fmi3GetShiftDecimal
fmi3GetShiftFraction fmi3SetIntervalDecimal fmi3SetIntervalFraction fmi3SetShiftDecimal
fmi3SetShiftFraction fmi3EvaluateDiscreteStates fmi3UpdateDiscreteStates
fmi3EnterContinuousTimeMode fmi3CompletedIntegratorStep fmi3SetTime fmi3SetContinuousStates
fmi3GetContinuousStateDerivatives fmi3GetEventIndicators fmi3GetContinuousStates
fmi3GetNominalsOfContinuousStates fmi3GetNumberOfEventIndicators
fmi3GetNumberOfContinuousStates fmi3EnterStepMode fmi3GetOutputDerivatives fmi3DoStep
fmi3ActivateModelPartition
""".split()


def package(scene: Path, out: Path) -> Path:
    """`demfem package SCENE -o OUT`; fails the test with demfem's message."""
    r = subprocess.run([str(DEMFEM), "package", str(scene), "-o", str(out)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"demfem package {scene} failed:\n{r.stdout}{r.stderr}")
    return out


def run_cli(scene: Path, out: Path) -> np.ndarray:
    """`demfem run SCENE --out OUT`; returns series.csv as a structured array."""
    r = subprocess.run([str(DEMFEM), "run", str(scene), "--out", str(out), "--quiet"], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"demfem run {scene} failed:\n{r.stdout}{r.stderr}")
    return np.genfromtxt(out / "series.csv", delimiter=",", names=True, deletechars="")


def scene_toml(scene: Path) -> dict:
    return tomllib.loads(scene.read_text())


def with_constant_histories(scene: Path, value: float, out: Path) -> Path:
    """A copy of `scene` whose every zone history is the constant `value` from t = 0."""
    text = scene.read_text()
    zones = len(scene_toml(scene).get("zone", []))
    new, n = re.subn(r"^history\s*=.*$", f"history = {{ step = {{ value = {value!r} }} }}", text, flags=re.M)
    assert n == zones, f"{scene}: {n} one-line histories for {zones} zones"
    out.write_text(new)
    return out


def friedlander(t, peak: float, duration: float, decay: float = 1.0, arrival: float = 0.0):
    """p(t) = peak (1 - τ/t_d) exp(-b τ/t_d) for τ = t - t_a in [0, t_d], else 0 (Pa)."""
    tau = np.asarray(t, dtype=float) - arrival
    s = tau / duration
    p = peak * (1.0 - s) * np.exp(-decay * s)
    return np.where((tau >= 0.0) & (tau <= duration), p, 0.0)


def blast_parameters(scene: Path) -> tuple[float, float]:
    """(peak, duration) of a blast for `scene`: from its first zone's history when it has a
    peak and a duration or width, else 1 MPa over a tenth of the run."""
    sc = scene_toml(scene)
    end = sc["scene"]["end_time"]
    for z in sc.get("zone", []):
        h = next(iter(z.get("history", {"none": {}}).values()))
        if "peak" in h:
            return float(h["peak"]), float(h.get("duration", h.get("width", end / 10)))
    return 1e6, end / 10


def friedlander_input(md, peak: float, duration: float, stop: float, n: int = 400) -> np.ndarray | None:
    """An FMPy input table: the same Friedlander pulse on every load zone."""
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        return None
    t = np.concatenate([np.linspace(0.0, duration, n), [max(stop, duration) * 1.01]])
    p = friedlander(t, peak, duration)
    sig = np.zeros(len(t), dtype=[("time", float)] + [(name, float) for name in inputs])
    sig["time"] = t
    for name in inputs:
        sig[name] = p
    return sig


def variables(md) -> dict:
    return {v.name: v for v in md.modelVariables}


def output_vars(md) -> list:
    return [v for v in md.modelVariables if v.causality == "output"]


def output_size(md) -> int:
    return sum(math.prod(int(d.start) for d in v.dimensions) if v.dimensions else 1 for v in output_vars(md))


class Slave:
    """A low-level FMU3Slave with its log captured (status, category, message)."""

    def __init__(self, fmu: Path, intermediate=None, early_return=False, logging=False, name="test"):
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.types = {v.name: v.type for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self.fmu = FMU3Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )

        def log_message(env, status, category, message):
            self.log.append((status, category.decode(), message.decode()))

        self.fmu.instantiate(
            loggingOn=logging,
            earlyReturnAllowed=early_return,
            logMessage=log_message,
            intermediateUpdate=intermediate,
        )
        self.outs = [v.valueReference for v in output_vars(self.md)]
        self.n_out = output_size(self.md)
        # Counts are UInt64 outputs; outputs() reads each type with its getter.
        self.out_types = [v.type for v in output_vars(self.md)]
        self.inputs = [v.valueReference for v in self.md.modelVariables if v.causality == "input"]

    def log_text(self) -> str:
        return "\n".join(f"[{c}] {m}" for _, c, m in self.log)

    def init(self, stop=None):
        self.fmu.enterInitializationMode(startTime=0.0, stopTime=stop)
        self.fmu.exitInitializationMode()

    def outputs(self) -> np.ndarray:
        """Every output, in declaration order (UInt64 counts as floats)."""
        out = np.zeros(len(self.outs))
        for ty, get in (("Float64", self.fmu.getFloat64), ("UInt64", self.fmu.getUInt64)):
            at = [k for k, t in enumerate(self.out_types) if t == ty]
            if at:
                out[at] = get([self.outs[k] for k in at])
        return out

    def get(self, name: str) -> float:
        """One variable's value (a UInt64 count read with getUInt64)."""
        if self.types[name] == "UInt64":
            return float(self.fmu.getUInt64([self.vr[name]])[0])
        return self.fmu.getFloat64([self.vr[name]])[0]

    def set_pressures(self, p: float):
        if self.inputs:
            self.fmu.setFloat64(self.inputs, [p] * len(self.inputs))

    def step(self, t: float, h: float):
        """doStep; returns (earlyReturn, lastSuccessfulTime)."""
        _, _, early, last = self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return early, last

    def free(self):
        """Frees the instance and removes the folder the FMU was extracted to (no litter)."""
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


@contextmanager
def slave(fmu: Path, **kw):
    s = Slave(fmu, **kw)
    try:
        yield s
    finally:
        s.free()
