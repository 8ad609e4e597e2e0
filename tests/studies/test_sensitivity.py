"""Derivatives through the simulation (memjax.studies.gradient and friends): reverse mode against
forward mode against central finite differences, batched against unbatched, and the normalised
sensitivities against a scaling law of the Figure 4 equation of motion.

Fixed steps (``steps=N``): the derivative is then the exact derivative of the discrete
solution, which is also what a finite difference measures (an adaptive step-size choice would
add non-smooth noise to it).
"""

import jax
import numpy as np
import pytest

from memjax.models.examples import figure4_member
from memjax.studies import Cases, gradient, normalized_sensitivities, value_and_gradient

KWARGS = dict(t1=1.0, steps=100, n_save=51)
# Table 1 geometry, the Figure 4 demo's mass, spring, damper, and a start inside the stroke.
P0 = {"D": 0.05, "P_h": 0.014, "r_h": 0.006, "rho": 760.0, "mass": 10.0, "k": 1000.0, "c": 5.0,
      "v0": 0.12}
WRT = tuple(P0)


def rms_acc(params, adjoint):
    """RMS mass acceleration of the free response: the function to differentiate."""
    return figure4_member(params, adjoint, **KWARGS)["rms_acc"]


def outputs(params, adjoint):
    """Several outputs and the run's status (an integer: passed through, not differentiated)."""
    out = figure4_member(params, adjoint, **KWARGS)
    return {"rms_acc": out["rms_acc"], "ptp_x": out["ptp_x"], "status": out["status"]}


@pytest.fixture(scope="module")
def derivatives():
    return {m: value_and_gradient(rms_acc, P0, WRT, mode=m) for m in ("reverse", "forward")}


def test_reverse_equals_forward(derivatives):
    (y_rev, g_rev), (y_fwd, g_fwd) = derivatives["reverse"], derivatives["forward"]
    assert float(y_rev) == pytest.approx(float(y_fwd), rel=1e-14)
    for name in WRT:
        # Two orderings of the same chain rule through the same discrete solver: rounding only.
        np.testing.assert_allclose(g_rev[name], g_fwd[name], rtol=1e-10, err_msg=name)


def test_gradient_matches_central_finite_differences(derivatives):
    value = jax.jit(lambda p: rms_acc(p, None))
    grad = derivatives["reverse"][1]
    for name in WRT:
        h = 1e-5 * P0[name]
        plus = value({**P0, name: P0[name] + h})
        minus = value({**P0, name: P0[name] - h})
        fd = (plus - minus) / (2 * h)
        # Central differences: truncation ~ (h/p)² ≈ 1e-10 and cancellation ~ 1e-16/1e-5
        # relative, both far below the 1e-5 required.
        np.testing.assert_allclose(grad[name], fd, rtol=1e-5, err_msg=name)
        assert abs(float(grad[name])) > 0, name


def test_wrt_defaults_to_every_parameter(derivatives):
    g = gradient(rms_acc, P0, mode="forward")  # wrt=None: the same program as wrt=WRT
    assert tuple(g) == WRT
    for name in WRT:
        np.testing.assert_array_equal(g[name], derivatives["forward"][1][name])


BATCH = [{**P0, "D": D, "v0": v0} for D, v0 in ((0.045, 0.1), (0.05, 0.12), (0.055, 0.08))]


@pytest.mark.parametrize("mode", ["forward", pytest.param("reverse", marks=pytest.mark.slow)])
def test_vmap_equals_unbatched(mode):
    """Batched over a sweep (run_sweep: vmap over chunks) equals unbatched gradient() calls."""
    table = normalized_sensitivities(rms_acc, Cases(BATCH), WRT, mode=mode, chunk_size=3)
    assert table["derivative"].dims == ("case", "output", "parameter")
    for i, member in enumerate(BATCH):
        y, g = value_and_gradient(rms_acc, member, WRT, mode=mode)  # no recompilation
        np.testing.assert_allclose(table["value"].sel(case=i, output="y"), y, rtol=1e-12)
        for name in WRT:
            d = table["derivative"].sel(case=i, output="y", parameter=name)
            np.testing.assert_allclose(d, g[name], rtol=1e-10, err_msg=f"{i} {name}")
            s = table["sensitivity"].sel(case=i, output="y", parameter=name)
            np.testing.assert_allclose(s, member[name] / y * g[name], rtol=1e-12)
    assert not table["failed"].any()


@pytest.mark.slow
def test_vmap_of_gradient_directly():
    """jax.vmap over value_and_gradient itself (forward mode, the cheaper one to compile)."""
    batch = {name: np.array([m[name] for m in BATCH]) for name in P0}
    ys, gs = jax.vmap(lambda p: value_and_gradient(rms_acc, p, WRT, mode="forward"))(batch)
    for i, member in enumerate(BATCH):
        y, g = value_and_gradient(rms_acc, member, WRT, mode="forward")
        np.testing.assert_allclose(ys[i], y, rtol=1e-12)
        for name in WRT:
            np.testing.assert_allclose(gs[name][i], g[name], rtol=1e-10, err_msg=name)


def test_normalized_sensitivities_obey_the_scaling_law():
    """Scaling mass, fluid density (b0 ∝ ρ, eq 57), spring and damper by one factor λ scales
    the whole equation of motion (M + B) ẍ + B' ẋ² + c ẋ + k x = 0 by λ: the motion does not
    change, so every output is homogeneous of degree 0 in (mass, ρ, k, c) and, by Euler's
    theorem, its normalised sensitivities to them sum to zero. Each one alone is of order 1."""
    table = normalized_sensitivities(outputs, P0, ("mass", "rho", "k", "c", "D"),
                                     mode="forward")
    assert list(table["output"].values) == ["ptp_x", "rms_acc"]
    assert int(table["status"]) == 0 and not bool(table["failed"])
    s = table["sensitivity"].sel(parameter=["mass", "rho", "k", "c"])
    assert np.all(np.abs(s.sel(parameter="k")) > 0.1)
    np.testing.assert_allclose(s.sum("parameter"), 0.0, atol=1e-10)
    # and the table is (p / y) dy/dp of the derivatives it reports
    np.testing.assert_allclose(
        table["sensitivity"],
        table["derivative"] * table["parameter_value"] / table["value"], rtol=1e-14)


def test_invalid_arguments():
    with pytest.raises(ValueError, match="not in params"):
        gradient(rms_acc, P0, ("nope",))
    with pytest.raises(ValueError, match="mode"):
        gradient(rms_acc, P0, ("D",), mode="sideways")
    with pytest.raises(ValueError, match="scalar"):  # compiled by the scaling-law test
        gradient(outputs, P0, ("mass", "rho", "k", "c", "D"), mode="forward")


def test_auto_mode_picks_forward_for_few_parameters(derivatives):
    """mode="auto": forward mode for at most AUTO_FORWARD_MAX parameters, reverse beyond; the
    derivatives are those of the explicit modes (the same program as mode="forward" here)."""
    from memjax.studies.internal import AUTO_FORWARD_MAX, resolve_mode

    assert resolve_mode("auto", AUTO_FORWARD_MAX) == "forward"
    assert resolve_mode("auto", AUTO_FORWARD_MAX + 1) == "reverse"
    assert resolve_mode("reverse", 1) == "reverse"
    few = WRT[:3]
    y, g = value_and_gradient(rms_acc, P0, few)  # auto: forward
    y_fwd, g_fwd = value_and_gradient(rms_acc, P0, few, mode="forward")
    assert float(y) == float(y_fwd)
    for name in few:
        assert float(g[name]) == float(g_fwd[name])
        np.testing.assert_allclose(g[name], derivatives["reverse"][1][name], rtol=1e-10)
