"""The FMU in other importers and on its platforms.

- Every example verification scene through FMPy's simulate_fmu, through fmi-sim (the rust-fmi
  project's simulator, `make fmi-sim` installs it into .tools/; this test never skips: without
  it, it fails and says how to get it) and through `demfem run`: the same outputs bit for bit.
- The same scenes through fmusim, the Reference-FMUs' importer (`tools/build_fmusim.sh` builds
  it into .tools/, marker fmusim): it writes Float64 with 16 significant digits (`%.16g`), so
  its values equal FMPy's to 16 digits, not bit for bit.
- The archive's binaries: every one exports the 75 fmi3 functions, and the x86_64-linux one,
  built with cargo-zigbuild for glibc 2.17 (`make linux-2.17`), needs no newer glibc symbol.
- The co-simulation master's SSP 1.0 files (.ssd and .ssp) are valid against the standard's
  XML schema (SSP 1.0.1's SystemStructureDescription.xsd and SystemStructureCommon.xsd,
  vendored under tests/data/ssp/ with their BSD-2-Clause licence), with relative sources.
"""

import os
import re
import subprocess
from pathlib import Path

import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from lxml import etree

import cosim_master as cm

from helpers import (
    DEMFEM,
    FMI3_FUNCTIONS,
    ROOT,
    VERIFY_SCENES,
    package,
    run_cli,
    with_constant_histories,
)

SCENES = [s.stem for s in VERIFY_SCENES]
# A power of two: the CLI's history average over a subcycle is exactly it (see test_fmu.py).
P = 2.0**22
FMI_SIM = Path(os.environ.get("FMI_SIM", ROOT / ".tools" / "bin" / "fmi-sim"))
FMUSIM = Path(os.environ.get("FMUSIM", ROOT / ".tools" / "bin" / "fmusim"))
# fmusim prints Float64 as "%.16g": rounding to 16 significant digits moves a value by at most
# half a unit of the 16th digit, 5e-16 of it; 1e-15 relative leaves a factor 2 for the time
# column's own rounding. (FMPy's values are the FMU's doubles, bit for bit: test above.)
FMUSIM_RTOL = 1e-15
FMUSIM_CLOSE = 1e-5
LINUX_217 = ROOT / "target" / "x86_64-unknown-linux-gnu" / "release" / "libdemfem.so"


def _inputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "input"]


@pytest.mark.fmi_sim
@pytest.mark.parametrize("scene", SCENES)
def test_fmpy_fmi_sim_and_the_cli_agree_bit_for_bit(scene, tmp_path):
    assert FMI_SIM.exists(), f"{FMI_SIM} is missing: run `make fmi-sim` (cargo install fmi-sim into .tools/)"
    path = with_constant_histories(VERIFY_SCENES[SCENES.index(scene)], P, tmp_path / f"{scene}.toml")
    fmu = package(path, tmp_path / f"{scene}.fmu")
    md = read_model_description(str(fmu))
    step = float(md.defaultExperiment.stepSize)
    stop = float(md.defaultExperiment.stopTime)
    inputs = _inputs(md)
    cli = run_cli(path, tmp_path / "out")
    sig = None
    if inputs:
        sig = np.array([(0.0,) + (P,) * len(inputs), (1.0,) + (P,) * len(inputs)],
                       dtype=[("time", float)] + [(n, float) for n in inputs])
    ref = simulate_fmu(str(fmu), input=sig, output_interval=step)
    cmd = [str(FMI_SIM), "--model", str(fmu), "-o", str(tmp_path / "sim.csv")]
    if inputs:
        (tmp_path / "in.csv").write_text(
            ",".join(["time"] + inputs) + "\n" + f"0.0{f',{P!r}' * len(inputs)}\n1.0{f',{P!r}' * len(inputs)}\n")
        cmd += ["-i", str(tmp_path / "in.csv")]
    # fmi-sim 0.7.0 stops when `time >= stop_time` (src/sim/fmi3/cs.rs), with time = k·step:
    # 100 × 2e-6 = 1.9999999999999998e-4 < 2e-4, so it would take a 101st step beyond the stop
    # time it gave the FMU, which the FMU refuses (fmi3Error, "goes beyond the stop time").
    # Its stop time is therefore the last grid point as it computes it.
    n = round(stop / step)
    cmd += ["co-simulation", "--step", repr(step), "-n", "0", "-f", repr(n * step)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    sim = np.genfromtxt(tmp_path / "sim.csv", delimiter=",", names=True, deletechars="")
    assert len(ref) == len(cli) == round(stop / step) + 1
    np.testing.assert_array_equal(ref["time"], cli["time"])
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert set(outputs) <= set(cli.dtype.names), "every FMU output is a series.csv column of that name"
    for name in outputs:
        np.testing.assert_array_equal(ref[name], cli[name], err_msg=f"FMPy vs CLI: {name}")
    # fmi-sim writes the output points it reached; on the common grid they must equal FMPy's.
    assert len(sim) >= len(ref) - 1, (len(sim), len(ref))
    k = np.searchsorted(ref["time"], sim["time"])
    on_grid = (k < len(ref)) & (np.abs(ref["time"][np.minimum(k, len(ref) - 1)] - sim["time"]) <= 1e-12 * stop)
    assert on_grid.sum() >= len(ref) - 1
    for name in outputs:
        if name in sim.dtype.names:
            np.testing.assert_array_equal(sim[name][on_grid], ref[name][k[on_grid]], err_msg=f"fmi-sim vs FMPy: {name}")
    assert [n for n in outputs if n not in sim.dtype.names] == [], "fmi-sim wrote every output"


@pytest.mark.fmusim
@pytest.mark.parametrize("scene", SCENES)
def test_fmusim_agrees_with_fmpy_to_16_digits(scene, tmp_path):
    assert FMUSIM.exists(), f"{FMUSIM} is missing: run `make fmusim` (tools/build_fmusim.sh)"
    path = with_constant_histories(VERIFY_SCENES[SCENES.index(scene)], P, tmp_path / f"{scene}.toml")
    fmu = package(path, tmp_path / f"{scene}.fmu")
    md = read_model_description(str(fmu))
    step = float(md.defaultExperiment.stepSize)
    stop = float(md.defaultExperiment.stopTime)
    inputs = _inputs(md)
    sig = None
    cmd = [str(FMUSIM), "--interface-type", "cs", "--output-interval", repr(step),
           "--output-file", str(tmp_path / "fmusim.csv")]
    if inputs:
        sig = np.array([(0.0,) + (P,) * len(inputs), (1.0,) + (P,) * len(inputs)],
                       dtype=[("time", float)] + [(n, float) for n in inputs])
        (tmp_path / "in.csv").write_text(
            ",".join(f'"{n}"' for n in ["time"] + inputs) + "\n"
            + f"0.0{f',{P!r}' * len(inputs)}\n1.0{f',{P!r}' * len(inputs)}\n")
        cmd += ["--input-file", str(tmp_path / "in.csv")]
    ref = simulate_fmu(str(fmu), input=sig, output_interval=step)
    r = subprocess.run(cmd + [str(fmu)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, (r.stdout + r.stderr)[-2000:]
    sim = np.genfromtxt(tmp_path / "fmusim.csv", delimiter=",", names=True, deletechars="")
    assert len(ref) == round(stop / step) + 1
    # fmusim ends its loop once the time is within FMIIsClose's absolute 1e-5 s of the stop
    # time (fmusim/FMIUtil.c, EPSILON): on these microsecond grids it stops that far short.
    d = np.abs(ref["time"] - stop)
    last = int(np.argmax((d <= FMUSIM_CLOSE) | (d <= FMUSIM_CLOSE * np.maximum(ref["time"], stop))))
    assert len(sim) == last + 1, (len(sim), len(ref), last)
    ref = ref[: len(sim)]
    print(f"fmusim vs FMPy {scene}: {len(sim)} rows, max relative difference "
          f"{max(np.max(np.abs(sim[n] - ref[n]) / np.maximum(np.abs(ref[n]), 1e-300)) for n in ref.dtype.names):.2e}")
    np.testing.assert_allclose(sim["time"], ref["time"], rtol=FMUSIM_RTOL, atol=0)
    outputs = [v.name for v in md.modelVariables if v.causality == "output"]
    assert [n for n in outputs if n not in sim.dtype.names] == [], "fmusim wrote every output"
    moving = 0
    for name in outputs:
        np.testing.assert_allclose(sim[name], ref[name], rtol=FMUSIM_RTOL, atol=0, err_msg=f"fmusim vs FMPy: {name}")
        moving += np.ptp(ref[name]) > 0
    assert moving >= 3, "the run moved: the comparison is not of constants"


def _glibc_max(lib: Path) -> tuple[int, int]:
    out = subprocess.run(["objdump", "-T", str(lib)], capture_output=True, text=True, check=True).stdout
    versions = {tuple(int(x) for x in m.split(".")) for m in re.findall(r"GLIBC_(\d+\.\d+)", out)}
    return max(versions)


def test_every_binary_exports_the_75_functions_and_linux_needs_glibc_2_17(tmp_path):
    assert LINUX_217.exists(), f"{LINUX_217} is missing: run `make linux-2.17` (cargo zigbuild for glibc 2.17)"
    fmu = tmp_path / "bar.fmu"
    r = subprocess.run([str(DEMFEM), "package", str(VERIFY_SCENES[0]), "-o", str(fmu), "--platforms", "x86_64-linux"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    d = Path(extract(str(fmu), str(tmp_path / "x")))
    binaries = sorted((d / "binaries").glob("*/*"))
    assert [b.relative_to(d).as_posix() for b in binaries] == ["binaries/x86_64-linux/demfem.so"]
    assert binaries[0].read_bytes() == LINUX_217.read_bytes(), "--platforms takes the zigbuild binary"
    for b in binaries:
        nm = subprocess.run(["nm", "-D", "--defined-only", str(b)], capture_output=True, text=True, check=True).stdout
        exported = set(re.findall(r" T (fmi3\w+)$", nm, flags=re.M))
        assert len(FMI3_FUNCTIONS) == 75 and sorted(set(FMI3_FUNCTIONS) - exported) == [], b
    assert _glibc_max(binaries[0]) <= (2, 17), _glibc_max(binaries[0])
    # And it runs: the glibc-2.17 binary gives the host build's results bit for bit.
    host = package(VERIFY_SCENES[0], tmp_path / "host.fmu")
    a = simulate_fmu(str(fmu), output_interval=2e-6, stop_time=2e-5)
    b = simulate_fmu(str(host), output_interval=2e-6, stop_time=2e-5)
    for name in a.dtype.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_an_unknown_platform_is_refused(tmp_path):
    r = subprocess.run([str(DEMFEM), "package", str(VERIFY_SCENES[0]), "-o", str(tmp_path / "x.fmu"),
                        "--platforms", "riscv64-linux"], capture_output=True, text=True)
    assert r.returncode != 0 and "unknown platform \"riscv64-linux\"" in r.stderr, r.stderr


SSP_SCHEMA = ROOT / "tests" / "data" / "ssp" / "SystemStructureDescription.xsd"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"


def test_the_ssd_and_the_ssp_are_schema_valid_with_relative_sources(tmp_path):
    slab = ROOT / "examples" / "scenes" / "slab.toml"
    fmus = tmp_path / "fmus"
    structure = cm.package_structure(slab, fmus / "slab.fmu")
    load = cm.package_load(slab, fmus / "load.fmu", 0.5, [0.6, 0.72])
    a, b = cm.Component(load, "load"), cm.Component(structure, "structure")
    try:
        conns = cm.connections_by_name(a, b)
    finally:
        a.free()
        b.free()
    assert conns, "the load FMU drives the slab's zone"
    schema = etree.XMLSchema(etree.parse(str(SSP_SCHEMA)))
    step = 2e-5

    ssd = cm.write_ssd(tmp_path / "system" / "SystemStructure.ssd", structure, load, conns, 1e-3, step)
    doc = etree.parse(str(ssd))
    assert schema.validate(doc), schema.error_log
    sources = {c.get("name"): c.get("source") for c in doc.iter(f"{SSD}Component")}
    assert set(sources) == {"load", "structure"}
    for name, fmu in (("load", load), ("structure", structure)):
        assert not Path(sources[name]).is_absolute() and "\\" not in sources[name], sources[name]
        assert (ssd.parent / sources[name]).resolve() == fmu.resolve(), sources[name]
    assert cm.read_ssd(ssd) == conns and cm.read_ssd_step(ssd) == step

    ssp = cm.write_ssd(tmp_path / "system.ssp", structure, load, conns, 1e-3, step)
    with zipfile.ZipFile(ssp) as z:
        doc = etree.fromstring(z.read("SystemStructure.ssd")).getroottree()
        assert schema.validate(doc), schema.error_log
        for c in doc.iter(f"{SSD}Component"):
            src = c.get("source")
            assert not Path(src).is_absolute() and src in z.namelist(), src
            fmu = load if c.get("name") == "load" else structure
            assert z.read(src) == fmu.read_bytes(), src
    assert cm.read_ssd(ssp) == conns and cm.read_ssd_step(ssp) == step
