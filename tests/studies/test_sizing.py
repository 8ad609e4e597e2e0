"""Mem-inerter sizing (memjax.studies.size_meminerter) against the 10×10×10 grid search over the
same bounds, on the Figure 4 system.

Objective: the mean RMS mass acceleration of the free response from two initial velocities
(two operating conditions), with the peak stroke over both. In this system the geometry
enters only through b0 (eq 57): a larger b0 means more inertance, a slower, gentler response
but a larger stroke, until the falling inertance B(x) = (b0/2)(w − 2x) near the end of the
stroke makes the response harsh again. With a stroke margin of 5 mm the best b0 is interior
(stroke constraint inactive); with 20 mm the stroke constraint binds.
"""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from memjax.elements import FluidMemInerter
from memjax.models.examples import figure4_response
from memjax.studies import constraint_slacks, grid_search, size_meminerter
from memjax.studies._sizing import _Geometry

V0 = jnp.array([0.15, 0.2])
WEIGHTS = jnp.array([0.5, 0.5])
BOUNDS = {"D": (0.04, 0.07), "P_h": (0.008, 0.03), "r_h": (0.003, 0.008)}
START = FluidMemInerter(D=0.045, P_h=0.02, r_h=0.006)  # b0 ≈ 156 kg/m, peak stroke 28 mm
TRACES = {"objective": 0}
COMPILES = {}  # case -> (traces of the objective by size_meminerter, by grid_search)


def objective(device):
    TRACES["objective"] += 1
    out = jax.vmap(lambda v0: figure4_response(device, 10.0, 1000.0, 5.0, v0, t1=1.5,
                                               steps=150, n_save=76))(V0)
    # A design whose run stopped (status != 0) is infeasible: its valid window ends before the
    # stop, so its peak stroke alone does not show that it reached the limit.
    j = jnp.where(jnp.all(out["status"] == 0), jnp.sum(WEIGHTS * out["rms_acc"]), jnp.inf)
    return j, jnp.max(out["peak_stroke"])


CASES = {
    # margin [m], optimiser, steps
    "interior": (0.005, optax.adam(0.02), 120),
    "stroke-bound": (0.02, optax.adam(0.05), 60),
}


@pytest.fixture(scope="module", params=list(CASES))
def case(request):
    margin, optimizer, steps = CASES[request.param]
    before = TRACES["objective"]
    result = size_meminerter(objective, START, optimizer, steps=steps, bounds=BOUNDS,
                             stroke_margin=margin)
    middle = TRACES["objective"]
    grid = grid_search(objective, BOUNDS, 10, stroke_margin=margin, chunk_size=250)
    COMPILES[request.param] = (middle - before, TRACES["objective"] - middle)
    return request.param, margin, result, grid


def test_adam_no_worse_than_grid_search(case):
    name, margin, result, grid = case
    assert grid.results["objective"].shape == (10, 10, 10)
    assert 0 < int(grid.results["feasible"].sum()) < 1000
    assert result.objective <= grid.objective
    # it did move: the start is clearly worse than both
    assert float(result.history["objective"][0]) > grid.objective * 1.01


def test_all_constraints_satisfied_and_active_set(case):
    name, margin, result, grid = case
    device = result.device
    D, d, r_h, P_h = (float(getattr(device, n)) for n in ("D", "d", "r_h", "P_h"))
    assert d < D and 2 * r_h < (D - d) / 2 and 2 * r_h < P_h
    for n, (lo, hi) in BOUNDS.items():
        assert lo < float(getattr(device, n)) < hi
    assert result.peak_stroke < float(device.max_stroke) - margin
    # independent recomputation of the stroke at the optimum
    _, peak = jax.jit(objective)(device)
    assert float(peak) == pytest.approx(result.peak_stroke, rel=1e-12)
    assert all(s > 0 for s in result.slacks.values())
    if name == "interior":
        assert result.active == ()
        assert not result.stalled
    else:
        assert result.active == ("stroke",)
        assert result.slacks["stroke"] < 1e-6  # walked up to the wall, stayed inside
    # every iterate was feasible
    limit = float(device.max_stroke) - margin
    assert np.all(result.history["peak_stroke"].values < limit)


def test_one_compilation_for_the_whole_optimisation(case):
    """Loss and gradient are traced once for all steps and step halvings, the grid search once
    for all 1000 points; the second case (another margin, optimiser and step count) reuses
    both programs: the margin is traced, not static."""
    name = case[0]
    sizing, grid = COMPILES[name]
    assert (sizing, grid) == ((1, 1) if name == "interior" else (0, 0))


def test_reparameterisation_is_always_feasible():
    """Any unconstrained u maps to a device inside the bounds with d < D and the channel
    fitting the piston (2 r_h < (D − d)/2, 2 r_h < P_h); inverse(device(u)) = u."""
    geometry = _Geometry(free=("D", "P_h", "r_h"),
                         lo={n: jnp.asarray(b[0]) for n, b in BOUNDS.items()},
                         hi={n: jnp.asarray(b[1]) for n, b in BOUNDS.items()},
                         fixed={n: jnp.asarray(getattr(START, n), float)
                                for n in ("D", "d", "r_h", "P_h", "w", "rho")})
    rng = np.random.default_rng(0)
    for u in rng.normal(0.0, 6.0, (200, 3)):
        u = dict(zip(("D", "P_h", "r_h"), jnp.asarray(u)))
        device = geometry.device(u)
        slacks = constraint_slacks(device, stroke_margin=0.0, bounds=BOUNDS)
        assert all(s >= 0 for s in slacks.values()), slacks
        back = geometry.inverse(device)
        for n in u:
            if abs(float(u[n])) < 10:  # beyond, σ(u) rounds to 0 or 1 in float64
                assert float(back[n]) == pytest.approx(float(u[n]), abs=1e-8)


def test_invalid_sizing_problems():
    with pytest.raises(ValueError, match="strictly inside"):
        size_meminerter(objective, START, optax.adam(0.1), bounds={**BOUNDS, "D": (0.05, 0.06)})
    with pytest.raises(ValueError, match="d < D"):
        size_meminerter(objective, START, optax.adam(0.1), bounds={**BOUNDS, "D": (0.01, 0.06)})
    with pytest.raises(ValueError, match="admit a channel"):
        size_meminerter(objective, START, optax.adam(0.1),
                        bounds={**BOUNDS, "r_h": (0.0055, 0.008)})
    with pytest.raises(ValueError, match="free must name"):
        size_meminerter(objective, START, optax.adam(0.1), free=("mass",))


def objective_with_adjoint(device, adjoint=None):
    """The objective of the tests, handing the adjoint to every simulate call: it can then be
    differentiated in forward mode (diffrax.ForwardMode) as well as in reverse mode."""
    out = jax.vmap(lambda v0: figure4_response(device, 10.0, 1000.0, 5.0, v0, adjoint, t1=1.5,
                                               steps=150, n_save=76))(V0)
    j = jnp.where(jnp.all(out["status"] == 0), jnp.sum(WEIGHTS * out["rms_acc"]), jnp.inf)
    return j, jnp.max(out["peak_stroke"])


def test_sizing_in_forward_mode_takes_the_same_steps():
    """mode="auto" picks forward mode for the three free fields of an objective that takes an
    adjoint; its iterates are those of reverse mode (the same gradient, another order of the
    chain rule: rounding only)."""
    from memjax.studies._sizing import sizing_mode

    assert sizing_mode(objective_with_adjoint, ("D", "P_h", "r_h"), "auto") == "forward"
    assert sizing_mode(objective, ("D", "P_h", "r_h"), "auto") == "reverse"
    with pytest.raises(ValueError, match="needs an objective"):
        sizing_mode(objective, ("D",), "forward")
    runs = {mode: size_meminerter(objective_with_adjoint, START, optax.adam(0.02), steps=5,
                                  bounds=BOUNDS, stroke_margin=0.005, mode=mode)
            for mode in ("auto", "reverse")}
    np.testing.assert_allclose(runs["auto"].history["objective"],
                               runs["reverse"].history["objective"], rtol=1e-10)
