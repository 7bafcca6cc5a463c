"""WP-1 (docs/verification.md §6), small version of examples/study/work_precision.py: the 1D bar wave
(FEM, ν = 0, cos-bell pulse, no bulk viscosity) at h = 1/50, 1/100, 1/200 m against d'Alembert.

Error ∝ h² and cost ∝ N_el·N_steps ∝ h⁻² give error ∝ cost⁻¹ in 1D; §6 asks for the slope
within ±0.1. The cost here is the hardware-independent work count (entity-steps from
series.csv), not wall time: timings are measured by the script, never asserted (HELPERS.md).
"""

import importlib.util
import math

import pytest

from helpers import ROOT

spec = importlib.util.spec_from_file_location("work_precision", ROOT / "examples/study/work_precision.py")
wp = importlib.util.module_from_spec(spec)
spec.loader.exec_module(wp)


def test_bar_wave_fem_slope(tmp_path):
    errs, works, hs, steps = [], [], [], []
    for n in (50, 100, 200):
        rows, _wall, work, summ, _ = wp.run_scene(wp.bar_scene("fem", n), f"bar_fem_{n}", tmp_path, 1)
        errs.append(wp.bar_error(rows))
        works.append(work)
        hs.append(1.0 / n)
        steps.append(summ["substeps"])
    slope = wp.fit_slope(works, errs)
    rate = wp.fit_slope(hs, errs)
    print(f"errors {errs}, work {works}, slope {slope:.3f}, rate {rate:.3f}")
    assert abs(slope + 1.0) <= 0.1, slope
    # The same data read as a convergence rate in h (FEM-BAR-3: 2.00 ± 0.05 on a finer set; the
    # coarsest mesh here is 50 cells against a 0.2 m pulse, so ±0.1 as for the slope).
    assert abs(rate - 2.0) <= 0.1, rate
    # Δt ∝ h (the element step, not the output interval, sets the subcycles): cost ∝ h⁻².
    assert steps[1] == 2 * steps[0] and steps[2] == 2 * steps[1], steps
    assert all(e < 0.05 for e in errs) and math.isfinite(sum(errs))


def test_lattice_strip_fem_slope(tmp_path):
    """The 2D version (WP-1, 2D: −2/3 ± 0.1): the 1 m × 0.1 m strip of the study's lattice
    problem meshed with triangles h = 20, 10, 5 mm (the strip's height is fixed, so
    cost ∝ h⁻³ and error ∝ h² give −2/3)."""
    errs, works = [], []
    for r in (0.01, 0.005, 0.0025):
        text, x = wp.lattice_scene("fem", r)
        rows, _wall, work, _summ, _ = wp.run_scene(text, f"lattice_fem_{r}", tmp_path, 1)
        errs.append(wp.lattice_error(rows, x))
        works.append(work)
    slope = wp.fit_slope(works, errs)
    print(f"errors {errs}, work {works}, slope {slope:.3f}")
    assert abs(slope + 2.0 / 3.0) <= 0.1, slope


# ≈ 45 s on one free core (the dam at r = 0.4 m three times, 10 ms each): over the ~20 s of a
# default test, so only with `-m slow`.
@pytest.mark.slow
def test_showcase_quick_pipeline(tmp_path):
    """The showcase problems (dam, longwall) at their --quick sizes: every error the study
    tabulates is finite, the reference's own errors are 0, and a full-DEM run at the reference's
    resolution (both quick sets run one: coarser longwall runs, r = 50 mm, stop on the energy
    guard) reproduces it exactly (errors 0: the run is
    deterministic, so the pipeline compares like with like). No timing is asserted."""
    results = {}

    def record(prob, method, res, rows, wall, work, summ, path, **kw):
        d = {"problem": prob, "method": method, "resolution": res, "wall": wall, "work": work,
             "substeps": summ["substeps"], "particles": summ["particles"],
             "elements": summ["elements"], "scene": str(path)}
        d.update(kw)
        results.setdefault(prob, []).append(d)

    for prob in ("dam", "longwall"):
        wp.run_showcase(prob, True, tmp_path, 1, record)
    wp.analyse(results, tmp_path, False, True)
    keys = [k for k, _ in wp.SHOWCASE_METRICS]
    for prob, lst in results.items():
        ref = next(d for d in lst if d["method"] == "reference dem")
        assert all(ref[k] == 0.0 for k in keys), (prob, ref)
        assert {d["method"] for d in lst} == {"reference dem", "dem", "adaptive"}, prob
        for d in lst:
            for k in keys + ["ejected", "damaged", "meanmass", "damaged_fraction"]:
                assert math.isfinite(d[k]) and d[k] >= 0.0, (prob, d["method"], k, d[k])
            assert 0.0 <= d["damaged_fraction"] <= 1.0, (prob, d)
            if d["method"] == "dem" and d["h"] == ref["h"]:
                assert all(d[k] == 0.0 for k in keys), (prob, d)
        # The load breaks bonds in every reference (the showcase is about damage): the
        # damaged-mass error is defined against a non-zero reference.
        assert ref["damaged"] > 0.0, prob
    assert (tmp_path / "results.json").exists() and (tmp_path / "tables.md").exists()
