"""Figures of the paper's three cases from `demfem run` output (series.csv, frames.pvd and the
fem_NNNN.vtu / dem_NNNN.vtu frames of src/output.rs).

    python examples/figures.py OUT_ROOT FIG_DIR [CASE ...]

reads OUT_ROOT/<case>/ (as written by `demfem run examples/scenes/<case>.toml --out
OUT_ROOT/<case>`) and writes FIG_DIR/<case>_frames.png (the structure at three instants, with
the intact finite elements, the bridge zone and the particles coloured by speed told apart)
and FIG_DIR/<case>_metrics.png (damage and fragment metrics against time). `make figures`
runs the cases and this script.
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
import zlib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import EllipseCollection, PolyCollection  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

# Instants shown per case (s): the frame nearest to each is drawn.
INSTANTS = {
    "wall": (1.0e-3, 2.5e-3, 4.0e-3),
    "tunnel": (2.5e-4, 1.5e-3, 4.0e-3),
    "dam": (1.0e-3, 3.0e-3, 1.0e-2),
}
FEM_COLOUR = "#b0c4de"
SLAVE_COLOUR = "#8a8a8a"
CMAP = "viridis"
BRIDGE_COLOUR = "#e8c468"


def read_vtu(path: Path) -> dict:
    """Points, cells and the named data arrays of a .vtu written by demfem (binary appended raw,
    optionally zlib; README "VTK frames"). "points" are the deformed positions: the file's
    reference points plus `displacement`."""
    raw = path.read_bytes()
    mark = raw.index(b"<AppendedData")
    start = raw.index(b"_", mark) + 1
    root = ET.fromstring(raw[:mark] + b"</VTKFile>")
    piece = root.find("UnstructuredGrid/Piece")
    zlib_ = root.get("compressor") == "vtkZLibDataCompressor"
    types = {"Float64": "<f8", "Int64": "<i8", "Int32": "<i4", "UInt8": "u1"}

    def arr(node):
        o = start + int(node.get("offset"))
        if zlib_:
            n = int.from_bytes(raw[o : o + 8], "little")
            sizes = [int.from_bytes(raw[o + 8 * (3 + k) : o + 8 * (4 + k)], "little") for k in range(n)]
            p, chunks = o + 8 * (3 + n), []
            for c in sizes:
                chunks.append(zlib.decompress(raw[p : p + c]))
                p += c
            data = b"".join(chunks)
        else:
            n = int.from_bytes(raw[o : o + 8], "little")
            data = raw[o + 8 : o + 8 + n]
        a = np.frombuffer(data, dtype=types[node.get("type")])
        comps = int(node.get("NumberOfComponents", "1"))
        return a.reshape(-1, comps) if comps > 1 else a

    out = {"points": arr(piece.find("Points/DataArray")).astype(float)}
    for sec in ("PointData", "CellData"):
        sn = piece.find(sec)
        if sn is not None:
            for d in sn.findall("DataArray"):
                out[d.get("Name")] = arr(d)
    if "displacement" in out:
        out["points"] = out["points"] + out["displacement"]
    for d in piece.find("Cells").findall("DataArray"):
        out["cells." + d.get("Name")] = arr(d).astype(np.int64)
    return out


def frames(case_dir: Path) -> list[tuple[float, Path | None, Path | None]]:
    """(time, fem file, dem file) of every frame in frames.pvd."""
    root = ET.parse(case_dir / "frames.pvd").getroot()
    by_time: dict[float, list] = {}
    for d in root.iter("DataSet"):
        t = float(d.get("timestep"))
        e = by_time.setdefault(t, [None, None])
        f = case_dir / d.get("file")
        e[0 if d.get("file").startswith("fem") else 1] = f
    return [(t, *v) for t, v in sorted(by_time.items())]


def series(case_dir: Path) -> np.ndarray:
    return np.genfromtxt(case_dir / "series.csv", delimiter=",", names=True, deletechars="")


def fem_cells(fem: dict) -> tuple[np.ndarray, int]:
    conn = fem["cells.connectivity"]
    npe = int(fem["cells.offsets"][0]) if len(fem["cells.offsets"]) else 3
    return conn.reshape(-1, npe), npe


def draw_2d(ax, fem: dict | None, dem: dict | None, vmax: float):
    """Intact elements (blue), bridge elements (α weight < 1, yellow), particles by speed."""
    if fem is not None and len(fem["cells.connectivity"]):
        cells, _ = fem_cells(fem)
        xy = fem["points"][:, :2]
        w = fem["weight"]
        cols = np.where(w < 1.0, BRIDGE_COLOUR, FEM_COLOUR)
        ax.add_collection(PolyCollection(xy[cells], facecolors=cols, edgecolors="none"))
    sc = None
    if dem is not None and len(dem["points"]):
        slave = dem.get("slave", np.zeros(len(dem["radius"]))) > 0.5
        xy = dem["points"][:, :2]
        d = 2.0 * dem["radius"]
        if slave.any():
            ax.add_collection(EllipseCollection(d[slave], d[slave], np.zeros(slave.sum()), units="xy",
                                                offsets=xy[slave], offset_transform=ax.transData,
                                                facecolors=SLAVE_COLOUR, edgecolors="none"))
        free = ~slave
        sc = EllipseCollection(d[free], d[free], np.zeros(free.sum()), units="xy", offsets=xy[free],
                               offset_transform=ax.transData, cmap=CMAP,
                               edgecolors="none")
        sc.set_array(dem["speed"][free])
        sc.set_clim(0.0, vmax)
        ax.add_collection(sc)
    ax.set_aspect("equal")
    ax.autoscale_view()
    return sc


def dam_visible_faces(fem: dict) -> tuple[np.ndarray, np.ndarray]:
    """Boundary triangles of the active tets seen from downstream (outward normal toward −y),
    projected on the x–z plane, and their shade (cosine of the view angle)."""
    cells, _ = fem_cells(fem)
    x = fem["points"]
    local = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    faces = cells[:, local].reshape(-1, 3)
    opp = cells[:, [3, 2, 0, 1]].reshape(-1)
    key = np.sort(faces, axis=1)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    bnd = counts[inv] == 1
    f, o = faces[bnd], opp[bnd]
    a, b, c = x[f[:, 0]], x[f[:, 1]], x[f[:, 2]]
    n = np.cross(b - a, c - a)
    # Outward: away from the opposite node.
    flip = np.einsum("ij,ij->i", n, x[o] - a) > 0
    n[flip] *= -1
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    vis = n[:, 1] < -1e-3
    tri = np.stack([a, b, c], axis=1)[vis][:, :, [0, 2]]
    return tri, -n[vis, 1]


def draw_dam(ax, fem: dict | None, dem: dict | None, vmax: float, zoom=None):
    """Downstream elevation (x–z): the intact dam's downstream surface shaded, bridge elements
    marked, particles (projected) coloured by speed."""
    if fem is not None and len(fem["cells.connectivity"]):
        tri, shade = dam_visible_faces(fem)
        base = np.array(matplotlib.colors.to_rgb(FEM_COLOUR))
        cols = np.clip(base[None, :] * (0.55 + 0.45 * shade[:, None]), 0, 1)
        ax.add_collection(PolyCollection(tri, facecolors=cols, edgecolors=(0, 0, 0, 0.15), linewidths=0.2))
        cells, _ = fem_cells(fem)
        w = fem["weight"]
        br = cells[w < 1.0]
        if len(br):
            c = fem["points"][br].mean(axis=1)
            ax.scatter(c[:, 0], c[:, 2], s=6 if zoom is None else 30, marker="s",
                       color=BRIDGE_COLOUR, edgecolors="none", zorder=2)
    sc = None
    if dem is not None and len(dem["points"]):
        slave = dem.get("slave", np.zeros(len(dem["radius"]))) > 0.5
        p = dem["points"]
        order = np.argsort(-p[:, 1])  # upstream first, downstream particles drawn on top
        order = order[~slave[order]]
        d = 2.0 * dem["radius"][order]
        sc = EllipseCollection(d, d, np.zeros_like(d), units="xy", offsets=p[order][:, [0, 2]],
                               offset_transform=ax.transData, cmap=CMAP,
                               edgecolors=(0, 0, 0, 0.3), linewidths=0.2, zorder=3)
        sc.set_array(dem["speed"][order])
        sc.set_clim(0.0, vmax)
        ax.add_collection(sc)
    ax.set_aspect("equal")
    ax.autoscale_view()
    if zoom is not None:
        ax.set_xlim(zoom[0])
        ax.set_ylim(zoom[1])
    return sc


def pick(frs, instants):
    out = []
    for t in instants:
        out.append(min(frs, key=lambda f: abs(f[0] - t)))
    return out


def frames_figure(case: str, case_dir: Path, fig_path: Path):
    frs = pick(frames(case_dir), INSTANTS[case])
    data = [(t, read_vtu(f) if f else None, read_vtu(d) if d else None) for t, f, d in frs]
    vmax = max((np.percentile(d["speed"], 99) for _, _, d in data if d is not None and len(d["speed"])), default=1.0)
    vmax = max(vmax, 1e-3)
    if case == "dam":
        fig, axes = plt.subplots(2, 3, figsize=(15, 7.2), gridspec_kw={"height_ratios": [1.0, 1.0]})
        for k, (t, fem, dem) in enumerate(data):
            sc = draw_dam(axes[0, k], fem, dem, vmax)
            axes[0, k].set_title(f"t = {t * 1e3:.1f} ms: downstream elevation")
            draw_dam(axes[1, k], fem, dem, vmax, zoom=((-10.0, 10.0), (21.0, 33.0)))
            axes[1, k].set_title("crest centre (zoom)")
            for a in axes[:, k]:
                a.set_xlabel("x (m)")
            axes[0, k].set_ylabel("z (m)")
            axes[1, k].set_ylabel("z (m)")
    else:
        fig, axes1 = plt.subplots(1, 3, figsize=(15, 5.6))
        axes = axes1[None, :]
        for k, (t, fem, dem) in enumerate(data):
            sc = draw_2d(axes[0, k], fem, dem, vmax)
            axes[0, k].set_title(f"t = {t * 1e3:.2f} ms")
            axes[0, k].set_xlabel("x (m)")
            axes[0, k].set_ylabel("y (m)")
        if case == "wall":
            for a in axes[0]:
                a.set_xlim(0.1, 1.9)
                a.set_ylim(-0.05, 2.05)
    handles = [Patch(color=FEM_COLOUR, label="finite elements"),
               Patch(color=BRIDGE_COLOUR, label="bridge zone (0 < α < 1)"),
               Patch(color=SLAVE_COLOUR, label="particles slaved to the mesh (bridge edge)"),
               Patch(color=plt.get_cmap(CMAP)(0.6), label="discrete elements (coloured by speed)")]
    fig.legend(handles=handles, loc="lower center", ncol=4, frameon=False)
    fig.suptitle(f"{case}: deformed structure (true scale)")
    fig.tight_layout(rect=(0, 0.06, 0.92, 0.95))
    cax = fig.add_axes([0.93, 0.15, 0.012, 0.7])
    cb = fig.colorbar(plt.cm.ScalarMappable(norm=plt.Normalize(0, vmax), cmap=CMAP), cax=cax)
    cb.set_label("particle speed (m/s)")
    fig.savefig(fig_path, dpi=110)
    plt.close(fig)


def metrics_figure(case: str, case_dir: Path, fig_path: Path):
    s = series(case_dir)
    t = s["time"] * 1e3
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    a = ax[0, 0]
    a.plot(t, s["damage.convertedFraction"], label="converted fraction")
    a.plot(t, s["damage.brokenBondFraction"], label="broken-bond fraction")
    a.set_ylabel("fraction")
    a.legend()
    a.set_title("damage")
    a = ax[0, 1]
    a.plot(t, s["damage.maxTrescaRatio"], color="C3")
    a.axhline(0.9, color="k", lw=0.8, ls="--", label="switch ratio 0.9")
    a.set_ylabel("max Tresca / strength (intact elements)")
    a.legend()
    a.set_title("intact finite elements")
    a = ax[1, 0]
    a.plot(t, s["fragments.count"], color="C2", label="fragments (count)")
    a.set_ylabel("fragments (≥ min_particles)")
    a2 = a.twinx()
    pos = lambda v: np.where(v > 0, v, np.nan)  # noqa: E731 (log axis)
    a2.plot(t, pos(s["fragments.largestMass"]), color="C4", label="largest fragment mass")
    a2.plot(t, pos(s["fragments.ejectedMass"]), color="C5", label="ejected mass")
    a2.set_yscale("log")
    a2.set_ylabel("mass (kg" + ("/m)" if case != "dam" else ")") + ", log scale")
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = a2.get_legend_handles_labels()
    # Head room for the legend above the curves.
    a.set_ylim(0, 1.45 * max(np.max(s["fragments.count"]), 1.0))
    m = np.concatenate([s["fragments.largestMass"], s["fragments.ejectedMass"]])
    m = m[m > 0]
    if len(m):
        a2.set_ylim(0.5 * m.min(), 60.0 * m.max())
    a.legend(h1 + h2, l1 + l2, loc="upper center", ncol=3, fontsize=7.5)
    a.set_title("fragments")
    a.set_xlabel("time (ms)")
    a = ax[1, 1]
    a.plot(t, s["fragments.maxSpeed"], color="C1", label="fastest fragment (m/s)")
    a.set_ylabel("speed (m/s)")
    a3 = a.twinx()
    a3.plot(t, 100 * s["energy.balanceError"], color="C7", ls=":", label="energy balance error (%)")
    a3.set_ylabel("balance error (%)")
    h1, l1 = a.get_legend_handles_labels()
    h2, l2 = a3.get_legend_handles_labels()
    a.legend(h1 + h2, l1 + l2, loc="center right", fontsize=8)
    a.set_title("speed and energy balance")
    a.set_xlabel("time (ms)")
    fig.suptitle(f"{case}: damage and fragment metrics")
    fig.tight_layout()
    fig.savefig(fig_path, dpi=110)
    plt.close(fig)


def summary(case: str, case_dir: Path) -> str:
    """The README's metrics of a case: at the end of the run, and the peak fragment speed."""
    s = series(case_dir)
    last = s[-1]
    return (f"{case}: t = {last['time'] * 1e3:.2f} ms, converted fraction {last['damage.convertedFraction']:.4f}, "
            f"broken-bond fraction {last['damage.brokenBondFraction']:.4f}, fragments {last['fragments.count']:.0f} "
            f"(peak {np.max(s['fragments.count']):.0f}), largest fragment {last['fragments.largestMass']:.4g} kg, "
            f"ejected mass {last['fragments.ejectedMass']:.4g} kg, max fragment speed {np.max(s['fragments.maxSpeed']):.4g} m/s, "
            f"particles {last['solver.particles']:.0f}, elements {last['solver.elements']:.0f} "
            f"(at t = 0: {s[0]['solver.particles']:.0f}, {s[0]['solver.elements']:.0f}), "
            f"final balance {last['energy.balanceError']:+.2e}, worst {np.max(np.abs(s['energy.balanceError'])):.2e}")


def main(argv):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", type=Path, help="folder of the CLI runs, one sub-folder per case (out/cases)")
    ap.add_argument("figures", type=Path, help="folder to write <case>_frames.png and <case>_metrics.png into")
    ap.add_argument("cases", nargs="*", help=f"cases (default: {' '.join(INSTANTS)})")
    a = ap.parse_args(argv[1:])
    root, figs = a.runs, a.figures
    cases = a.cases or list(INSTANTS)
    figs.mkdir(parents=True, exist_ok=True)
    for c in cases:
        d = root / c
        frames_figure(c, d, figs / f"{c}_frames.png")
        metrics_figure(c, d, figs / f"{c}_metrics.png")
        print(f"{c}: {figs / (c + '_frames.png')}, {figs / (c + '_metrics.png')}")
        print(summary(c, d))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
