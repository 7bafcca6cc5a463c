#!/usr/bin/env python3
"""Co-simulation master (FMPy low-level API): a load FMU (or a gauge CSV) drives a demfem
structure FMU, connected by variable name.

    python examples/cosim_master.py SCENE.toml --charge 1 --position 0.6,0.6 --out out/cosim
    python examples/cosim_master.py SCENE.toml --gauges field.csv --out out/cosim
    python examples/cosim_master.py --structure S.fmu --load L.fmu --stop 1e-3 --step 1e-4

What it does:
- packages what it is not given: the structure FMU (`demfem package SCENE`) and the load FMU
  (`demfem package-load SCENE --charge ... | --gauges CSV`: a gauge CSV is mapped onto the
  scene's zones there, by inverse distance from each zone's area centroid);
- connects every input of one FMU to the output of the other with the same name (the load
  FMU's `load.<zone>.pressure` → the structure's input of that name; a load model with inputs
  `load.<zone>.normalDisplacement`/`normalVelocity` gets the structure's outputs: two-way);
  an unconnected structure input is an error;
- steps both: the structure FMU with its intermediate-update callback, in which the master
  advances the load FMU to the subcycle time and refreshes the pressures, so a long
  communication step follows the pulse instead of holding its left value (`--no-intermediate`
  holds it, as FMPy's simulate_fmu does);
- saves both FMU states before each step; when the structure returns fmi3Discard, restores
  both and retries with half the step (down to `--min-step`), then grows the step back;
- writes results.csv: time, every structure output, and the pressures applied.
- `cosimulate(..., load_parameters={"charge.mass": 2.0, "charge.x": ...})` sets a
  parameterised load FMU's charge before its initialization (one load FMU for many
  scenarios; a charge it refuses raises CosimError with the FMU's reason).

SSP: FMPy 0.3.32's `simulate_ssp` instantiates every non-FMI-1.0 component as an FMI 2.0 slave
(`FMU2Slave`), so it cannot run these FMI 3.0 FMUs. `--ssd FILE` writes the connections as an
SSP 1.0 SystemStructure.ssd anyway (for tools that can run FMI 3.0 in SSP; FMU paths relative
to the .ssd), `--ssd FILE.ssp` an SSP archive with both FMUs inside, and `--connections
FILE.ssd|FILE.ssp` makes this master read its connections (and, unless `--step` is given, the
communication step) from such a file.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time as _time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave

ROOT = Path(__file__).resolve().parents[1]
DEMFEM = Path(os.environ.get("DEMFEM_BIN", ROOT / "target" / "release" / "demfem"))
DISCARD = 2


def run_demfem(*args: str) -> str:
    r = subprocess.run([str(DEMFEM), *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"demfem {' '.join(args)} failed:\n{r.stdout}{r.stderr}")
    return r.stdout + r.stderr


def package_structure(scene: Path, out: Path) -> Path:
    run_demfem("package", str(scene), "-o", str(out))
    return out


def package_load(scene: Path, out: Path, charge: float | None = None, position=None, surface=False,
                 gauges: Path | None = None, field_out: Path | None = None, clamp=False,
                 zone_rule="area") -> Path:
    """`demfem package-load`: a charge (kg TNT at position) or a gauge CSV."""
    args = ["package-load", str(scene), "-o", str(out)]
    if gauges is not None:
        args += ["--gauges", str(gauges)]
    else:
        args += ["--charge", repr(float(charge)), "--position", ",".join(repr(float(x)) for x in position),
                 "--zone-rule", zone_rule]
        if surface:
            args.append("--surface")
        if clamp:
            args.append("--clamp")
    if field_out is not None:
        args += ["--field", str(field_out)]
    run_demfem(*args)
    return out


class Component:
    """One FMI 3.0 Co-Simulation instance with its variables by name."""

    def __init__(self, fmu: Path, name: str, intermediate=None):
        self.path = Path(fmu)
        self.name = name
        self.md = read_model_description(str(fmu))
        self.dir = extract(str(fmu))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log: list[str] = []
        self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self.dir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)

        def log_message(env, status, category, message):
            self.log.append(f"[{category.decode()}] {message.decode()}")

        self.fmu.instantiate(loggingOn=False, logMessage=log_message, intermediateUpdate=intermediate)
        self.inputs = [v.name for v in self.md.modelVariables if v.causality == "input"]
        self.outputs = [v.name for v in self.md.modelVariables if v.causality == "output"]
        self.time = 0.0

    def size(self, name: str) -> int:
        v = self.vars[name]
        return int(np.prod([int(d.start) for d in v.dimensions])) if v.dimensions else 1

    def columns(self) -> list[str]:
        """Output columns, arrays flattened as name[k]."""
        cols = []
        for n in self.outputs:
            k = self.size(n)
            cols += [n] if k == 1 and not self.vars[n].dimensions else [f"{n}[{i + 1}]" for i in range(k)]
        return cols

    def set_parameters(self, values: dict):
        """Parameters before initialization, each with the setter of its type (the load FMU's
        charge.burst is UInt64)."""
        for n, x in (values or {}).items():
            if n not in self.vars:
                raise CosimError(f"{self.path.name} has no variable {n}")
            if self.vars[n].type == "UInt64":
                self.fmu.setUInt64([self.vars[n].valueReference], [int(x)])
            else:
                self.fmu.setFloat64([self.vars[n].valueReference], [float(x)])

    def init(self, start: float, stop: float | None):
        self.fmu.enterInitializationMode(startTime=start, stopTime=stop)
        try:
            self.fmu.exitInitializationMode()
        except FMICallException as e:
            # A refused parameter (the load FMU's charge): its reason is in the log.
            raise CosimError(f"{self.name} FMU refused to leave initialization: {e}; "
                             + " | ".join(self.log[-3:])) from None
        self.time = start

    def get(self, names: list[str]) -> list[float]:
        if not names:
            return []
        # Counts are UInt64 outputs: read them with getUInt64, the rest with getFloat64.
        out = [0.0] * len(names)
        for ty, get in (("Float64", self.fmu.getFloat64), ("UInt64", self.fmu.getUInt64)):
            at = [k for k, n in enumerate(names) if self.vars[n].type == ty]
            if at:
                for k, x in zip(at, get([self.vars[names[k]].valueReference for k in at])):
                    out[k] = float(x)
        return out

    def set(self, names: list[str], values: list[float]):
        if names:
            self.fmu.setFloat64([self.vars[n].valueReference for n in names], list(values))

    def step(self, t: float, h: float) -> float:
        _, _, _, last = self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        self.time = last
        return last

    def advance_to(self, t: float):
        """Steps to time t (no-op if already there)."""
        if t > self.time:
            self.step(self.time, t - self.time)

    def free(self):
        try:
            self.fmu.terminate()
        except FMICallException:
            pass
        self.fmu.freeInstance()


def connections_by_name(load: Component, structure: Component) -> list[tuple[str, str, str, str]]:
    """(from component, output, to component, input) for every input with a same-named output."""
    conns = [(load.name, n, structure.name, n) for n in structure.inputs if n in load.outputs]
    conns += [(structure.name, n, load.name, n) for n in load.inputs if n in structure.outputs]
    missing = [n for n in structure.inputs if n not in load.outputs]
    if missing:
        raise ValueError(f"structure inputs with no output of that name in {load.path.name}: {missing}")
    return conns


SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
# The communication step rides in an annotation: SSP 1.0's DefaultExperiment has no step size.
STEP_ANNOTATION = "org.demfem.cosim"


def _ssd_tree(sources: dict[str, str], conns, stop: float, step: float) -> ET.ElementTree:
    ns, nc = SSD_NS, SSC_NS
    ET.register_namespace("ssd", ns)
    ET.register_namespace("ssc", nc)
    root = ET.Element(f"{{{ns}}}SystemStructureDescription", version="1.0", name="demfem_cosim")
    system = ET.SubElement(root, f"{{{ns}}}System", name="blast")
    elements = ET.SubElement(system, f"{{{ns}}}Elements")
    for name in ("load", "structure"):
        comp = ET.SubElement(elements, f"{{{ns}}}Component", name=name, source=sources[name],
                             type="application/x-fmu-sharedlibrary")
        conn = ET.SubElement(comp, f"{{{ns}}}Connectors")
        for a, out, b, inp in conns:
            if a == name:
                c = ET.SubElement(conn, f"{{{ns}}}Connector", name=out, kind="output")
                ET.SubElement(c, f"{{{nc}}}Real")
            if b == name:
                c = ET.SubElement(conn, f"{{{ns}}}Connector", name=inp, kind="input")
                ET.SubElement(c, f"{{{nc}}}Real")
    cs = ET.SubElement(system, f"{{{ns}}}Connections")
    for a, out, b, inp in conns:
        ET.SubElement(cs, f"{{{ns}}}Connection", startElement=a, startConnector=out, endElement=b, endConnector=inp)
    ET.SubElement(root, f"{{{ns}}}DefaultExperiment", startTime="0", stopTime=repr(stop))
    # ssd:Annotations (declared in the SSD schema) holding ssc:Annotation elements.
    ann = ET.SubElement(ET.SubElement(root, f"{{{ns}}}Annotations"), f"{{{nc}}}Annotation", type=STEP_ANNOTATION)
    ET.SubElement(ann, "CommunicationStep", stepSize=repr(step))
    return ET.ElementTree(root)


def write_ssd(path: Path, structure_fmu: Path, load_fmu: Path, conns, stop: float, step: float):
    """The connections as SSP 1.0: `path` ending in .ssp writes an archive (SystemStructure.ssd
    with the two FMUs under resources/); otherwise a SystemStructure.ssd whose components are
    referenced relative to its own folder. The step goes into an annotation
    (`read_ssd_step`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fmus = {"load": Path(load_fmu), "structure": Path(structure_fmu)}
    if path.suffix == ".ssp":
        import zipfile
        sources = {k: f"resources/{k}.fmu" for k in fmus}
        tree = _ssd_tree(sources, conns, stop, step)
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("SystemStructure.ssd", ET.tostring(tree.getroot(), xml_declaration=True, encoding="UTF-8"))
            for k, f in fmus.items():
                z.write(f, sources[k])
        return path
    base = path.resolve().parent
    sources = {k: Path(os.path.relpath(f.resolve(), base)).as_posix() for k, f in fmus.items()}
    _ssd_tree(sources, conns, stop, step).write(path, xml_declaration=True, encoding="UTF-8")
    return path


def _ssd_root(path: Path):
    path = Path(path)
    if path.suffix == ".ssp":
        import zipfile
        with zipfile.ZipFile(path) as z:
            return ET.fromstring(z.read("SystemStructure.ssd"))
    return ET.parse(path).getroot()


def read_ssd(path: Path) -> list[tuple[str, str, str, str]]:
    """The connections of an .ssd file or .ssp archive."""
    ns = {"ssd": SSD_NS}
    root = _ssd_root(path)
    return [(c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector"))
            for c in root.iterfind(".//ssd:Connection", ns)]


def read_ssd_step(path: Path) -> float | None:
    """The communication step stored by write_ssd, if any."""
    ns = {"ssc": SSC_NS}
    for a in _ssd_root(path).iterfind(".//ssc:Annotation", ns):
        if a.get("type") == STEP_ANNOTATION:
            s = a.find("CommunicationStep")
            if s is not None:
                return float(s.get("stepSize"))
    return None


class CosimError(RuntimeError):
    pass


@dataclass
class Result:
    columns: list[str]
    rows: list[list[float]] = field(default_factory=list)
    steps: int = 0
    discards: int = 0
    retries: list[tuple[float, float]] = field(default_factory=list)
    callbacks: int = 0
    wall: float = 0.0
    failure: str | None = None

    def array(self) -> np.ndarray:
        return np.array(self.rows, dtype=float).reshape(-1, len(self.columns))

    def column(self, name: str) -> np.ndarray:
        return self.array()[:, self.columns.index(name)]

    def write_csv(self, path: Path):
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "w") as f:
            f.write(",".join(self.columns) + "\n")
            for r in self.rows:
                f.write(",".join(repr(float(x)) for x in r) + "\n")


def cosimulate(structure_fmu: Path, load_fmu: Path, stop: float, step: float, intermediate: bool = True,
               min_step: float | None = None, connections=None, on_step=None,
               load_parameters: dict | None = None) -> Result:
    """Runs the coupled system from 0 to `stop` with communication step `step`;
    `load_parameters` (e.g. {"charge.mass": 2.0}) are set on the load FMU before its
    initialization (a parameterised load FMU: one archive for every scenario)."""
    min_step = step / 64 if min_step is None else min_step
    state = {"load": None, "structure": None, "error": None, "calls": 0}
    load = Component(load_fmu, "load")
    state["load"] = load

    def refresh(t: float):
        load.advance_to(t)
        state["structure"].set(to_structure, load.get(from_load))

    def update(env, t, set_requested, get_allowed, finished, can_return_early, early_requested, early_time):
        # Called by the structure FMU before each subcycle (t = its left time).
        state["calls"] += 1
        if state["error"] is not None:
            return
        try:
            refresh(t)
        except Exception as e:  # an exception must not cross the C callback
            state["error"] = e

    structure = Component(structure_fmu, "structure", intermediate=update if intermediate else None)
    state["structure"] = structure
    conns = connections if connections is not None else connections_by_name(load, structure)
    from_load = [o for a, o, b, i in conns if a == "load"]
    to_structure = [i for a, o, b, i in conns if a == "load"]
    back_out = [o for a, o, b, i in conns if a == "structure"]
    back_in = [i for a, o, b, i in conns if a == "structure"]
    res = Result(columns=["time"] + structure.columns() + [f"applied.{n}" for n in to_structure])
    t0 = _time.perf_counter()
    try:
        load.set_parameters(load_parameters)
        load.init(0.0, stop)
        structure.init(0.0, stop)
        structure.set(to_structure, load.get(from_load))
        res.rows.append([0.0] + structure.get(structure.outputs) + load.get(from_load))
        # Communication points on the grid k·step (as FMPy's simulate_fmu places them), so a
        # run without retries meets the same times bit for bit; a retried step splits one
        # grid interval into halves.
        t, h_try, k = 0.0, step, 0
        eps = 1e-12 * stop
        while t < stop - eps:
            grid = min((k + 1) * step, stop)
            if grid - t <= h_try * (1 + 1e-9):
                h, t_new = grid - t, grid
            else:
                h, t_new = h_try, t + h_try
            s_state, l_state = structure.fmu.getFMUState(), load.fmu.getFMUState()
            load.set(back_in, structure.get(back_out))
            structure.set(to_structure, load.get(from_load))
            try:
                state["error"] = None
                structure.step(t, h)
                if state["error"] is not None:
                    raise CosimError(f"load model failed inside the step from t = {t}: {state['error']}")
                load.advance_to(t_new)
            except FMICallException as e:
                if e.status != DISCARD:
                    raise CosimError(f"structure FMU failed at t = {t} s, h = {h} s: {e}\n" + "\n".join(structure.log[-5:]))
                res.discards += 1
                structure.fmu.setFMUState(s_state)
                load.fmu.setFMUState(l_state)
                structure.time, load.time = t, t
                if h / 2 < min_step:
                    raise CosimError(
                        f"fmi3Discard at t = {t} s even with h = {h} s (min step {min_step} s): "
                        + (structure.log[-1] if structure.log else "no message"))
                res.retries.append((t, h / 2))
                h_try = h / 2
                continue
            finally:
                structure.fmu.freeFMUState(s_state)
                load.fmu.freeFMUState(l_state)
            t = t_new
            structure.time = load.time = t
            if t == grid:
                k += 1
            res.steps += 1
            res.rows.append([t] + structure.get(structure.outputs) + load.get(from_load))
            if on_step is not None:
                on_step(t, res)
            h_try = min(2 * h, step)  # grow back after a retry
    except CosimError as e:
        res.failure = str(e)
    finally:
        res.callbacks = state["calls"]
        res.wall = _time.perf_counter() - t0
        structure.free()
        load.free()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", nargs="?", type=Path, help="scene file (packaged as needed)")
    ap.add_argument("--structure", type=Path, help="structure FMU (default: package SCENE)")
    ap.add_argument("--load", type=Path, help="load FMU (default: package-load SCENE with --charge or --gauges)")
    ap.add_argument("--charge", type=float, help="TNT-equivalent mass (kg)")
    ap.add_argument("--position", help="charge centre X,Y[,Z] (m)")
    ap.add_argument("--surface", action="store_true", help="hemispherical surface burst")
    ap.add_argument("--gauges", type=Path, help="gauge CSV (x,y,z,t,p) instead of a charge")
    ap.add_argument("--stop", type=float, help="stop time (s); default: the structure's default experiment")
    ap.add_argument("--step", type=float, help="communication step (s); default: its step size")
    ap.add_argument("--min-step", type=float, help="smallest retry step after fmi3Discard (s)")
    ap.add_argument("--no-intermediate", action="store_true", help="hold inputs over each step")
    ap.add_argument("--ssd", type=Path, help="also write the connections as SystemStructure.ssd (or an .ssp archive)")
    ap.add_argument("--connections", type=Path, help="read the connections from an .ssd file")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "cosim", help="output folder")
    a = ap.parse_args(argv)
    a.out.mkdir(parents=True, exist_ok=True)
    if a.structure is None or a.load is None:
        if a.scene is None:
            ap.error("give SCENE, or both --structure and --load")
    structure = a.structure or package_structure(a.scene, a.out / "structure.fmu")
    if a.load is None:
        if a.gauges is None and (a.charge is None or a.position is None):
            ap.error("give --load, --gauges, or --charge and --position")
        pos = [float(x) for x in a.position.split(",")] if a.position else None
        load = package_load(a.scene, a.out / "load.fmu", a.charge, pos, a.surface, a.gauges)
    else:
        load = a.load
    de = read_model_description(str(structure)).defaultExperiment
    stop = a.stop or float(de.stopTime)
    step = a.step or (a.connections and read_ssd_step(a.connections)) or float(de.stepSize)
    conns = read_ssd(a.connections) if a.connections else None
    if a.ssd:
        a.ssd.parent.mkdir(parents=True, exist_ok=True)
        c = Component(load, "load"), Component(structure, "structure")
        write_ssd(a.ssd, structure, load, connections_by_name(*c), stop, step)
        for x in c:
            x.free()
    res = cosimulate(structure, load, stop, step, intermediate=not a.no_intermediate,
                     min_step=a.min_step, connections=conns)
    res.write_csv(a.out / "results.csv")
    print(f"{res.steps} steps, {res.discards} discards, {res.callbacks} intermediate updates, "
          f"{res.wall:.2f} s -> {a.out / 'results.csv'}")
    last = dict(zip(res.columns, res.rows[-1]))
    for k in ("damage.convertedFraction", "damage.maxTrescaRatio", "fragments.count", "fragments.ejectedMass"):
        if k in last:
            print(f"  {k} = {last[k]:.6g}")
    if res.failure:
        print(f"FAILED: {res.failure}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
