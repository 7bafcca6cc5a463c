"""Session fixtures: the example scenes packaged once with `target/release/demfem package`."""

import os
import shutil
import tempfile
from pathlib import Path

import pytest

from helpers import DEMFEM, ROOT, VERIFY_SCENES, package


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: full-length case runs, only with `-m slow` (make cases-fmu)")
    config.addinivalue_line(
        "markers", "fmi_sim: runs the fmi-sim importer, only with `-m fmi_sim` (make importers)"
    )
    config.addinivalue_line(
        "markers", "fmusim: runs the Reference-FMUs' fmusim importer, only with `-m fmusim` (make importers)"
    )
    if not DEMFEM.exists():
        pytest.exit(f"{DEMFEM} is missing: run `cargo build --release` first (or set DEMFEM_BIN)", returncode=2)


def pytest_collection_modifyitems(config, items):
    """Slow and fmi-sim tests run only when `-m` names them. (fmi-sim is a test tool whose
    build needs libclang and takes longer than CI's budget on 2 cores: `make importers`.)"""
    expr = config.getoption("markexpr") or ""
    for mark in ("slow", "fmi_sim", "fmusim"):
        if mark in expr:
            continue
        held = [i for i in items if mark in i.keywords]
        if held:
            config.hook.pytest_deselected(items=held)
            items[:] = [i for i in items if mark not in i.keywords]


@pytest.fixture(scope="session", autouse=True)
def no_litter():
    """Every temporary folder of the session (FMPy's `extract`, which examples/cosim_master.py
    and others call without removing what they extract, dask workers through TMPDIR) goes
    into one folder that is removed at the end: `make test` leaves nothing in the temp dir."""
    d = tempfile.mkdtemp(prefix="demfem-pytest-")
    old_env, old_dir = os.environ.get("TMPDIR"), tempfile.tempdir
    os.environ["TMPDIR"], tempfile.tempdir = d, d
    yield
    tempfile.tempdir = old_dir
    if old_env is None:
        os.environ.pop("TMPDIR", None)
    else:
        os.environ["TMPDIR"] = old_env
    shutil.rmtree(d, ignore_errors=True)


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """FMU of every verification scene, by scene file stem."""
    d = tmp_path_factory.mktemp("fmus")
    return {s.stem: package(s, d / f"{s.stem}.fmu") for s in VERIFY_SCENES}


@pytest.fixture(scope="session")
def broken_fmu(tmp_path_factory) -> Path:
    """box_pulse with a load zone that selects no face: valid to the packager (it checks keys,
    values and references), but the FMU cannot build it."""
    d = tmp_path_factory.mktemp("broken")
    text = (ROOT / "examples/scenes/verify/box_pulse.toml").read_text()
    broken = text.replace('faces = { group = "zmax" }', "faces = { above = 5.0 }")
    assert broken != text
    scene = d / "box_pulse_broken.toml"
    scene.write_text(broken)
    return package(scene, d / "broken.fmu")
