"""Small contracts of the example scripts (issue 22.5)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import fmpy_blast
from helpers import ROOT

# Closed-form impulses ∫p dt of src/load/mod.rs History::impulse, and the shapes fmpy_blast
# drives the FMU with. Tolerance: trapezoid on 2e5 points, relative error ~(Δt/T)² ≈ 1e-9
# on smooth parts, one Δt at a jump (1e-5 of the pulse): 1e-4.
CASES = [
    ("triangle", {"peak": 600e6, "duration": 2e-5}, 0.5 * 600e6 * 2e-5),
    ("triangle", {"peak": 1e6, "duration": 4e-5, "rise": 1e-5, "arrival": 2e-5}, 0.5 * 1e6 * 5e-5),
    ("friedlander", {"peak": 1e6, "duration": 1e-4, "decay": 1.0, "arrival": 1e-5}, 1e6 * 1e-4 * 0.367879441),
    ("cos_bell", {"peak": 1e6, "width": 4e-5, "arrival": 2e-5}, 0.5 * 1e6 * 4e-5),
    ("table", {"points": [[0.0, 0.0], [1e-5, 0.0], [3e-5, 2e6], [5e-5, 0.0]]}, 0.5 * 2e6 * 4e-5),
]


@pytest.mark.parametrize("kind,h,impulse", CASES)
def test_fmpy_blast_keeps_the_scenes_history_shape(kind, h, impulse):
    t = np.linspace(0.0, 2e-4, 200001)
    p = fmpy_blast.pressure(kind, h, t)
    got = float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))
    assert got == pytest.approx(impulse, rel=1e-4)


def test_the_wall_scene_drives_its_own_triangle():
    import tomllib

    scene = tomllib.loads((ROOT / "examples/scenes/wall.toml").read_text())
    kind, h = fmpy_blast.scene_blast(scene)
    assert kind == "triangle" and h["peak"] == 600e6


@pytest.mark.parametrize("script", ["figures.py", "sweep.py", "dam_chain.py", "cosim_master.py", "fmpy_blast.py",
                                    "study/work_precision.py"])
def test_help_exits_0(script):
    r = subprocess.run([sys.executable, str(ROOT / "examples" / script), "--help"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "usage" in r.stdout.lower()


def test_package_load_warns_of_a_late_load_and_refuses_it_under_strict(tmp_path):
    """Issue 22.3: `package-load slab --charge 1 --position 0.6,30` loads nothing within the
    slab's 1 ms: a warning with the arrival time and the end time, exit 0; an error, exit 2,
    under --strict."""
    from helpers import DEMFEM

    args = [str(DEMFEM), "package-load", str(ROOT / "examples/scenes/slab.toml"), "--charge", "1",
            "--position", "0.6,30", "-o", str(tmp_path / "l.fmu")]
    r = subprocess.run(args, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "warning: scene slab: load zone top: the load arrives at" in r.stderr and "1.0000e-3 s" in r.stderr, r.stderr
    r = subprocess.run(args + ["--strict"], capture_output=True, text=True)
    assert r.returncode == 2 and "error: scene slab: load zone top" in r.stderr, r.stderr
