"""Each memory element's domain (the interval where its constitutive relation holds), checked on
both sides against hand derivations: the fluid mem-inerter's ends are where the engaged channel
length of eq 56 is zero and where it is the whole channel; linear laws hold everywhere."""

import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax.elements import (
    CubicMemSpring,
    FluidMemInerter,
    FractionalMemDamper,
    FractionalMemSpring,
    LinearDamper,
    LinearMemInerter,
    LinearSpring,
    PolynomialMemInerter,
    TaperedMemDamper,
    check_domain,
)

# Table 1 prototype.
D, P_H, W = 0.05, 0.014, 0.1


def test_fluid_domain_ends_are_zero_and_full_channel_length():
    m = FluidMemInerter()
    lower, upper = (float(e) for e in m.domain)
    assert (lower, upper) == pytest.approx((-W / 2, W / 2), rel=1e-15)
    # Eq 56 by hand: l(x) = √(P_h² + (πD)²)/P_h · (w/2 − x); the whole channel is
    # √(0.014² + (0.05π)²)/0.014 · 0.1 = 1.12644... m long.
    full = math.sqrt(P_H**2 + (math.pi * D) ** 2) / P_H * W
    assert full == pytest.approx(1.12644, rel=1e-5)
    assert float(m.channel_length(upper)) == pytest.approx(0.0, abs=1e-15)
    assert float(m.channel_length(lower)) == pytest.approx(full, rel=1e-14)


def test_fluid_stroke_margin_positive_exactly_where_channel_length_is_physical():
    m = FluidMemInerter()
    full = math.sqrt(P_H**2 + (math.pi * D) ** 2) / P_H * W
    xs = np.linspace(-0.1, 0.1, 41)
    xs = xs[np.abs(np.abs(xs) - W / 2) > 1e-9]
    length = np.asarray(m.channel_length(xs))
    physical = (length > 0) & (length < full)
    margin = np.asarray(m.stroke_margin(xs))
    np.testing.assert_array_equal(margin > 0, physical)
    # Both sides are active: points below −w/2 and above w/2 are outside.
    assert np.any((xs < -W / 2) & ~physical) and np.any((xs > W / 2) & ~physical)
    # The margin is the distance to the nearer end, min(x + w/2, w/2 − x).
    np.testing.assert_allclose(margin, np.minimum(xs + W / 2, W / 2 - xs), rtol=1e-14,
                               atol=1e-17)
    # At the upper end the inertance vanishes (eq 53): the margin tracks B's sign there.
    upper_side = xs > 0
    np.testing.assert_array_equal(np.sign(margin[upper_side]),
                                  np.sign(np.asarray(m.inertance(xs))[upper_side]))


def test_domain_fraction_shrinks_about_rest_state_on_both_sides():
    m = FluidMemInerter()
    # s = 0.9: the usable stroke is (−0.045, 0.045).
    np.testing.assert_allclose(m.domain_margin(jnp.array([-0.044, 0.0, 0.044]), 0.9),
                               [0.001, 0.045, 0.001], rtol=1e-12)
    assert float(m.domain_margin(-0.046, 0.9)) < 0 < float(m.domain_margin(-0.046))


def test_fluid_domain_override_is_a_differentiable_field():
    m = FluidMemInerter(x_lower=-0.02)
    assert tuple(float(e) for e in m.domain) == pytest.approx((-0.02, 0.05))
    assert float(m.stroke_margin(-0.03)) < 0 < float(FluidMemInerter().stroke_margin(-0.03))
    # The default ends follow w (∂/∂w of min(x + w/2, w/2 − x) is 1/2 on either side) ...
    assert float(jax.grad(lambda w: FluidMemInerter(w=w).stroke_margin(-0.03))(W)) == 0.5
    assert float(jax.grad(lambda w: FluidMemInerter(w=w).stroke_margin(0.03))(W)) == 0.5
    # ... and an override is an array leaf of its own (∂margin/∂x_lower = −1 on that side).
    g = jax.grad(lambda lo: FluidMemInerter(x_lower=lo).stroke_margin(-0.01))(-0.02)
    assert float(g) == -1.0


def test_linear_and_polynomial_elements_domains_are_unbounded():
    elements = [LinearMemInerter(2.0), PolynomialMemInerter([1.0, 0.5]), LinearDamper(3.0),
                TaperedMemDamper(1.0, 0.1), LinearSpring(4.0), CubicMemSpring(1.0, 2.0)]
    for element in elements:
        lower, upper = element.domain
        assert float(lower) == -math.inf and float(upper) == math.inf, type(element).__name__
        assert np.all(np.isinf(np.asarray(element.domain_margin(jnp.array([-1e6, 0.0, 1e6])))))


def test_fractional_elements_take_domain_of_integer_order_law():
    damper = FractionalMemDamper(LinearDamper(1.0), 0.5, max_rate=100.0)
    spring = FractionalMemSpring(LinearSpring(1.0), 0.5, max_rate=100.0)
    for element in (damper, spring):
        assert tuple(float(e) for e in element.domain) == (-math.inf, math.inf)
        assert math.isinf(float(element.domain_margin(1e3)))


def test_geometry_slacks_hand_values():
    # Table 1: (D − d)/D = 0.03/0.05; ((D − d)/2 − 2 r_h)/((D − d)/2) = (0.015 − 0.012)/0.015;
    # (P_h − 2 r_h)/P_h = (0.014 − 0.012)/0.014.
    slacks = FluidMemInerter().geometry_slacks()
    assert {k: float(v) for k, v in slacks.items()} == pytest.approx(
        {"d<D": 0.6, "channel_in_annulus": 0.2, "channel_in_pitch": 1 / 7}, rel=1e-12)
    # Traceable: a sizing evaluates them at traced (possibly infeasible) designs.
    traced = jax.vmap(lambda r: FluidMemInerter(r_h=r).geometry_slacks()["channel_in_pitch"])(
        jnp.array([0.006, 0.008]))
    np.testing.assert_allclose(traced, [1 / 7, -1 / 7], rtol=1e-12)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(r_h=0.008), "FluidMemInerter: r_h must satisfy 2 r_h < (D - d)/2"),
        (dict(d=0.03), "FluidMemInerter: r_h must satisfy 2 r_h < (D - d)/2"),
        (dict(P_h=0.012), "FluidMemInerter: r_h must satisfy 2 r_h < P_h"),
        (dict(r_h=0.0072, P_h=0.0143), "FluidMemInerter: r_h must satisfy 2 r_h < P_h"),
        (dict(x_lower=-0.06), "FluidMemInerter: x_lower must satisfy -w/2 <= x_lower < 0"),
        (dict(x_lower=0.0), "FluidMemInerter: x_lower must satisfy -w/2 <= x_lower < 0"),
        (dict(x_lower=0.03, x_upper=0.01),
         "FluidMemInerter: x_lower must satisfy -w/2 <= x_lower < 0"),
        (dict(x_lower=float("nan")), "FluidMemInerter: x_lower must satisfy"),
        (dict(x_upper=0.06), "FluidMemInerter: x_upper must satisfy 0 < x_upper <= w/2"),
        (dict(x_upper=-0.01), "FluidMemInerter: x_upper must satisfy 0 < x_upper <= w/2"),
        (dict(x_upper=0.0), "FluidMemInerter: x_upper must satisfy 0 < x_upper <= w/2"),
        (dict(w=0.02, x_upper=0.02), "FluidMemInerter: x_upper must satisfy 0 < x_upper <= w/2"),
    ],
)
def test_fluid_infeasible_geometry_or_domain_raises(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        FluidMemInerter(**kwargs)


@pytest.mark.bad_input
@pytest.mark.parametrize(
    "lower, upper",
    [(0.5, 0.2), (0.0, 0.0), (-1.0, -0.5), (float("nan"), 1.0)],
    ids=["inverted", "empty", "excludes_rest_state", "nan"],
)
def test_check_domain_rejects_inverted_or_empty(lower, upper):
    with pytest.raises(ValueError, match=re.escape("MyElement: the domain must satisfy "
                                                   "lower < 0 < upper")):
        check_domain("MyElement", lower, upper)
