"""The spline mem-inerter: exact integrals, B > 0, self-adjointness, drop-in use, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import memjax
from memjax.elements import AbstractMemInerter, FluidMemInerter, SplineMemInerter

KNOTS = jnp.linspace(-0.04, 0.04, 9)


def _random_spline(seed=0):
    rng = np.random.default_rng(seed)
    return SplineMemInerter(KNOTS, np.log(20.0) + rng.normal(0, 0.7, KNOTS.shape))


def test_reproduces_a_law_linear_in_x_exactly():
    # B of the fluid mem-inerter is linear in x (eq 53), so its interpolant is the law itself;
    # the reference is the fluid element's closed forms (eqs 52-53 and their integral).
    fluid = FluidMemInerter()
    spline = SplineMemInerter.interpolating(fluid, KNOTS)
    x = jnp.linspace(-0.039, 0.039, 31)
    np.testing.assert_allclose(spline.inertance(x), fluid.inertance(x), rtol=1e-13)
    np.testing.assert_allclose(spline.delta(x), fluid.delta(x), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(spline.co_energy(x), fluid.co_energy(x), rtol=1e-12, atol=1e-15)
    assert isinstance(spline, AbstractMemInerter)


def test_integrals_agree_with_dense_quadrature():
    # An independent check of the closed forms: trapezoid sums of B and of δ̂ on a fine grid,
    # inside the domain and on the constant extensions outside it.
    spline = _random_spline()
    grid = np.linspace(0.0, 0.055, 200_001)
    for sign in (1.0, -1.0):
        g = sign * grid
        B = np.asarray(spline.inertance(g))
        delta = np.concatenate([[0.0], np.cumsum(0.5 * (B[1:] + B[:-1]) * np.diff(g))])
        np.testing.assert_allclose(spline.delta(g[-1]), delta[-1], rtol=1e-8)
        T = np.sum(0.5 * (delta[1:] + delta[:-1]) * np.diff(g))
        np.testing.assert_allclose(spline.co_energy(g[-1]), T, rtol=1e-8)


def test_derivatives_chain_and_inertance_is_positive():
    spline = _random_spline(1)
    x = jnp.linspace(-0.05, 0.05, 57)
    np.testing.assert_allclose(jax.vmap(jax.grad(spline.co_energy))(x), spline.delta(x),
                               rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(jax.vmap(jax.grad(spline.delta))(x), spline.inertance(x),
                               rtol=1e-12)
    assert np.all(np.asarray(spline.inertance(jnp.linspace(-0.1, 0.1, 2001))) > 0)
    assert float(spline.delta(0.0)) == 0.0
    np.testing.assert_allclose(spline.displacement(spline.delta(x)), x, atol=1e-14)


def test_integrated_lagrangian_with_the_spline_is_self_adjoint():
    # L̄ = T̄*(ζ̇) + ½ M ζ̇² − ½ k ζ², the equations taken by memjax from L̄ itself.
    spline, M, k = _random_spline(2), 300.0, 2.0e4

    def lbar(t, z, zd, args):
        return spline.co_energy(zd[0]) + 0.5 * M * zd[0] ** 2 - 0.5 * k * z[0] ** 2

    def A(q, qd):
        return memjax.euler_lagrange_parts(lbar, None, 0.0, q, qd, None)[0]

    def B(q, qd):
        return memjax.euler_lagrange_parts(lbar, None, 0.0, q, qd, None)[1]

    rng = np.random.default_rng(0)
    samples = (rng.uniform(-1e-3, 1e-3, (9, 1)), rng.uniform(-0.035, 0.035, (9, 1)))
    report = memjax.check_self_adjoint(A, B, samples)
    assert report.is_self_adjoint, str(report)
    # and the mass term is the fitted inertance plus the mass
    np.testing.assert_allclose(A(samples[0][0], samples[1][0])[0, 0],
                               M + spline.inertance(samples[1][0, 0]), rtol=1e-12)


def test_stroke_margin_is_two_sided():
    spline = _random_spline()
    np.testing.assert_allclose(spline.stroke_margin(jnp.array([-0.05, 0.0, 0.03])),
                               [-0.01, 0.04, 0.01], atol=1e-15)
    assert float(spline.max_stroke) == pytest.approx(0.04)
    assert float(spline.min_stroke) == pytest.approx(-0.04)


@pytest.mark.bad_input
@pytest.mark.parametrize("knots, match", [
    ([-0.01, 0.02, 0.01], "strictly increasing"),
    ([0.01, 0.02, 0.03], "span x = 0"),
    ([[-0.01, 0.01]], "1-D array"),
    ([-0.01, np.nan, 0.01], "finite"),
])
def test_bad_knots(knots, match):
    with pytest.raises(ValueError, match=f"knots must.*{match}|{match}"):
        SplineMemInerter(knots, np.zeros(np.shape(knots)[-1]))


@pytest.mark.bad_input
def test_bad_coefficient_shape_and_values():
    with pytest.raises(ValueError, match="log_inertance must have the shape of knots"):
        SplineMemInerter(KNOTS, np.zeros(3))
    with pytest.raises(ValueError, match="inertance must be finite and > 0"):
        SplineMemInerter.from_inertance(KNOTS, -np.ones(KNOTS.shape))
