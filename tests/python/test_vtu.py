"""Issue 18.6: the VTU frames of `demfem run` as ParaView users read them.

Frames are VTK XML UnstructuredGrid files with binary appended raw arrays (or zlib-compressed
with `scene.vtk_compression = "zlib"`), read here with meshio and with VTK's own reader
(vtkXMLUnstructuredGridReader, the one ParaView uses). Checked: both readers accept every frame;
a part with nothing to show (an adaptive body's particles before any conversion) gets no file
(meshio 5.3.5 reads no VTU without cells); points are the
reference coordinates (the same in every frame) and `displacement` carries the motion (Warp By
Vector gives the deformed shape); raw and zlib frames hold bit-equal arrays; `von_mises` is
√(3/2 s:s) of the cell's `stress` (to 1e-12 relative, round-off of the 9-component sum);
converted elements' cells and the nodes only they used are absent; particles carry
`fragment`; a re-run into the same folder leaves only its own frames.
"""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest
import vtk
from vtk.util.numpy_support import vtk_to_numpy

from helpers import DEMFEM, ROOT

BAR = ROOT / "examples" / "scenes" / "verify" / "bar_wave.toml"


def run(scene: Path, out: Path) -> subprocess.CompletedProcess:
    r = subprocess.run([str(DEMFEM), "run", str(scene), "--out", str(out), "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def frames(out: Path) -> list[tuple[float, Path]]:
    root = ET.parse(out / "frames.pvd").getroot()
    return [(float(d.get("timestep")), out / d.get("file")) for d in root.iter("DataSet")]


def read_vtk(path: Path):
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(str(path))
    r.Update()
    assert r.GetErrorCode() == 0, path
    return r.GetOutput()


def vtk_points(g) -> np.ndarray:
    if g.GetNumberOfPoints() == 0:
        return np.zeros((0, 3))
    return vtk_to_numpy(g.GetPoints().GetData())


def same(a, b) -> None:
    """Equal arrays, whatever the shape a reader gives scalars ((n,) or (n, 1))."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.size == b.size, (a.shape, b.shape)
    np.testing.assert_array_equal(a.reshape(-1), b.reshape(-1))


def scene_with(text: str, tmp: Path, name: str) -> Path:
    p = tmp / name
    p.write_text(text)
    return p


def bar(tmp: Path, extra_scene: str = "", name: str = "bar.toml") -> Path:
    text = BAR.read_text().replace("output_interval = 2.0e-6", "output_interval = 2.0e-6\n" + extra_scene)
    return scene_with(text, tmp, name)


def test_fem_frames_hold_reference_points_and_displacement(tmp_path):
    """bar_wave's frames: meshio and VTK read the same points and arrays; the points are the
    mesh's reference coordinates in every frame, the displacement moves; zlib frames equal raw."""
    raw, packed = tmp_path / "raw", tmp_path / "zlib"
    run(bar(tmp_path), raw)
    run(bar(tmp_path, 'vtk_compression = "zlib"', "bar_zlib.toml"), packed)
    fr = frames(raw)
    assert len(fr) == 11 and [f.name for _, f in fr] == [f.name for _, f in frames(packed)]
    first = meshio.read(fr[0][1])
    assert first.points.shape == (202, 3) and first.cells[0].type == "triangle" and len(first.cells[0].data) == 200
    moved = 0.0
    for (_, f), (_, z) in zip(fr, frames(packed)):
        m, mz, g = meshio.read(f), meshio.read(z), read_vtk(f)
        assert np.array_equal(m.points, first.points), f"{f.name}: points are not the reference ones"
        np.testing.assert_array_equal(vtk_points(g), m.points)
        for name in ("displacement", "velocity"):
            np.testing.assert_array_equal(m.point_data[name], mz.point_data[name])
            same(vtk_to_numpy(g.GetPointData().GetArray(name)), m.point_data[name])
        for name in ("stress", "von_mises", "tresca", "weight", "material", "body"):
            np.testing.assert_array_equal(m.cell_data[name][0], mz.cell_data[name][0])
            same(vtk_to_numpy(g.GetCellData().GetArray(name)), m.cell_data[name][0])
        s = m.cell_data["stress"][0].reshape(-1, 3, 3)
        dev = s - np.trace(s, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
        vm = np.sqrt(1.5 * np.sum(dev * dev, axis=(1, 2)))
        assert np.allclose(m.cell_data["von_mises"][0].reshape(-1), vm, rtol=1e-12, atol=1e-12 * max(vm.max(), 1.0))
        assert np.all(m.cell_data["material"][0] == 0) and np.all(m.cell_data["body"][0] == 0)
        moved = max(moved, np.abs(m.point_data["displacement"]).max())
    assert moved > 1e-6, "the pulse moved the bar"
    assert sum(f.stat().st_size for _, f in frames(packed)) < sum(f.stat().st_size for _, f in fr)


ADAPTIVE = """[scene]
name = "plate"
dimension = 2
end_time = 2.0e-5
output_interval = 1.0e-5
vtk_interval = 1.0e-5
[[material]]
name = "rock"
density = 2500.0
young = 30e9
poisson = 0.2
tresca_strength = 4e6
tensile_strength = 2e6
shear_strength = 4e6
[[body]]
name = "plate"
material = "rock"
method = "adaptive"
particle_radius = 0.005
mesh = { generator = "rectangle", origin = [0.0, 0.0], size = [0.4, 0.2], cells = [8, 4] }
REGION
[[support]]
body = "plate"
faces = { below = 0.0 }
"""


def test_parts_with_nothing_to_show_get_no_file(tmp_path):
    """An adaptive body before any conversion has no active particle: frames.pvd lists only
    FEM frames and no dem_NNNN.vtu is written (the old empty ASCII frame crashed meshio, and
    meshio 5.3.5 reads no VTU without cells, so an empty part is left out, not written empty)."""
    out = tmp_path / "o"
    run(scene_with(ADAPTIVE.replace("REGION", ""), tmp_path, "empty.toml"), out)
    listed = [f for _, f in frames(out)]
    assert [f.name for f in listed] == ["fem_0000.vtu", "fem_0001.vtu", "fem_0002.vtu"]
    assert not list(out.glob("dem_*.vtu"))
    for f in listed:
        assert len(meshio.read(f).cells[0].data) == 64
        assert read_vtk(f).GetNumberOfCells() == 64


def test_converted_elements_are_dropped_and_particles_carry_fragments(tmp_path):
    """A discrete region converts the left quarter at t = 0: the FEM frame lacks those cells
    and the nodes that only they used; the DEM frame holds the woken particles with a
    `fragment` id (one intact bonded piece: all ids 0), at reference points."""
    region = "discrete_region = { box = { min = [0.0, 0.0], max = [0.1, 0.2] } }"
    out = tmp_path / "o"
    run(scene_with(ADAPTIVE.replace("REGION", region), tmp_path, "conv.toml"), out)
    fems = [f for _, f in frames(out) if f.name.startswith("fem")]
    dems = [f for _, f in frames(out) if f.name.startswith("dem")]
    m = meshio.read(fems[0])
    cells = m.cells[0].data
    # 8 × 4 quads, 2 triangles each; the 2 left columns (centroids x < 0.1) are converted.
    assert len(cells) == 64 - 16
    assert len(m.points) == len(np.unique(cells)) == 7 * 5, "every written node is used by a cell"
    assert m.points[:, 0].min() == pytest.approx(0.1)
    g = read_vtk(fems[0])
    assert g.GetNumberOfCells() == 48 and g.GetNumberOfPoints() == 35
    d = meshio.read(dems[-1])
    # Woken: the region's particles and those of the bridge, bridge_layers = 2 columns of
    # 0.05 m beyond it.
    assert len(d.points) > 0 and np.all(d.points[:, 0] <= 0.2 + 0.005)
    assert set(np.unique(d.point_data["fragment"]).tolist()) == {0}
    gd = read_vtk(dems[-1])
    same(vtk_to_numpy(gd.GetPointData().GetArray("fragment")), d.point_data["fragment"])
    np.testing.assert_array_equal(vtk_points(gd), d.points)


def test_a_rerun_leaves_only_its_own_frames(tmp_path):
    """Re-running into the same folder with fewer frames removes the stale ones: the folder's
    .vtu files are exactly those frames.pvd lists."""
    out = tmp_path / "o"
    run(bar(tmp_path), out)
    assert len(list(out.glob("*.vtu"))) == 11
    (out / "notes.txt").write_text("mine")
    run(bar(tmp_path, "vtk_interval = 1.0e-4", "bar_few.toml"), out)
    listed = {f.name for _, f in frames(out)}
    assert listed == {p.name for p in out.glob("*.vtu")} and len(listed) == 3
    assert (out / "notes.txt").read_text() == "mine", "only frame files are removed"
