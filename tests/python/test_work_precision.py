"""WP-1 (docs/verification.md §6), small version of examples/study/work_precision.py: the 1D bar wave
(FEM, ν = 0, cos-bell pulse, no bulk viscosity) at h = 1/50, 1/100, 1/200 m against d'Alembert.

Error ∝ h² and cost ∝ N_el·N_steps ∝ h⁻² give error ∝ cost⁻¹ in 1D; §6 asks for the slope
within ±0.1. The cost here is the hardware-independent work count (entity-steps from
series.csv), not wall time: timings are measured by the script, never asserted (HELPERS.md).
"""

import importlib.util
import math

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
