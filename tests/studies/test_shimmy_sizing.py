"""Gradient-based sizing of the mem-inerter geometry on the shimmy model (slow tier): Adam on the
geometry (D, P_h, r_h) through the simulation ends at an objective no worse than the best point
of a 10 × 10 × 10 grid search over the same bounds, with every constraint satisfied.

The problem is the one of ``notebooks/sizing.ipynb`` (which runs a coarser grid): the weighted
RMS body acceleration over 2 road classes (A, B) × 2 speeds (10, 20 m/s) at half load, 2 s of
random road each, with the peak mem-inerter stroke over all four runs kept below
``w/2 − margin``. The device enters the shimmy model only through its co-energy, i.e. through
b0 (eq 57) and w (fixed here), so the 3-D design space has a 2-D set of equivalent optima: the
comparison is between objective values, not between geometries.
"""

import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from memjax.elements import FluidMemInerter
from memjax.models.shimmy import ride_objective
from memjax.studies import grid_search, size_meminerter

SPEEDS = jnp.array([10.0, 20.0, 10.0, 20.0])
CLASSES = jnp.array([0, 0, 1, 1])  # ISO 8608 A, A, B, B
SEEDS = jnp.arange(4)
WEIGHTS = jnp.full(4, 0.25)
BOUNDS = {"D": (0.04, 0.07), "P_h": (0.008, 0.03), "r_h": (0.003, 0.008)}
# [m]: the peak stroke over the 2 s design runs must stay below w/2 − 0.025 = 25 mm, half the
# usable stroke: the massless nodes drift (docs/paper.md §5), and 10 s runs on class B roads use up
# the other half (tests/studies/test_shimmy_sweep.py). It is about 20.5 mm for b0 up to 500 kg/m and
# less above, so the constraint is inactive and the optimum is interior: the inertance that
# minimises the body acceleration, b0 ≈ 104 kg/m (against 412 kg/m for Table 1).
MARGIN = 0.025
START = FluidMemInerter()  # Table 1


# Weighted RMS body acceleration [m/s²] over the four conditions, and the peak stroke.
objective = ride_objective({"load": 0.5, "speed": SPEEDS, "road_class": CLASSES, "seed": SEEDS},
                           WEIGHTS, duration=2.0)


@pytest.mark.slow
def test_sizing_no_worse_than_10x10x10_grid_search():
    start = time.perf_counter()
    # Adam's momentum carries it past the optimum near step 13 and back; the reported optimum
    # is the best iterate (measured: J = 0.058034 at step 13, grid 0.058066 at b0 = 100.7).
    result = size_meminerter(objective, START, optax.adam(0.25), steps=30, bounds=BOUNDS,
                             stroke_margin=MARGIN)
    sizing_s = time.perf_counter() - start
    start = time.perf_counter()
    grid = grid_search(objective, BOUNDS, 10, stroke_margin=MARGIN, chunk_size=25)
    grid_s = time.perf_counter() - start
    print(f"\nsizing {sizing_s:.1f} s: J = {result.objective:.6f} at step {result.step}, "
          f"active {result.active}; grid 10x10x10 {grid_s:.1f} s: J = {grid.objective:.6f}, "
          f"{int(grid.results['feasible'].sum())} feasible points")
    assert grid.results["objective"].shape == (10, 10, 10)
    assert 0 < int(grid.results["feasible"].sum()) <= 1000
    assert result.objective <= grid.objective
    assert float(result.history["objective"][0]) > result.objective * 1.01  # it did move

    # every constraint holds at the optimum, recomputed independently
    device = result.device
    D, d, r_h, P_h = (float(getattr(device, n)) for n in ("D", "d", "r_h", "P_h"))
    assert d < D and 2 * r_h < (D - d) / 2 and 2 * r_h < P_h
    for name, (lo, hi) in BOUNDS.items():
        assert lo < float(getattr(device, name)) < hi, name
    j, peak = jax.jit(objective)(device)
    assert float(j) == pytest.approx(result.objective, rel=1e-12)
    assert float(peak) < float(device.max_stroke) - MARGIN
    assert all(s > 0 for s in result.slacks.values()), result.slacks
    # every iterate was feasible
    assert np.all(result.history["peak_stroke"].values < float(device.max_stroke) - MARGIN)
