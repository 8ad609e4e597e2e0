"""Memory elements (paper Section 2), memory state functions (Section 5.1) and the fluid
mem-inerter of Section 6.1, checked against hand derivations, closed forms and finite
differences."""

import math
import re

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax.elements import (
    AbstractMemInerter,
    AbstractMemSpring,
    CubicMemSpring,
    FluidMemInerter,
    LinearDamper,
    LinearMemInerter,
    LinearSpring,
    PolynomialMemInerter,
    TaperedMemDamper,
    generic_co_energy,
    generic_dissipation,
    generic_inertance,
    generic_inerter_displacement,
    generic_spring_energy,
)

# Table 1 of the paper.
TABLE1 = dict(D=0.05, d=0.02, r_h=0.006, P_h=0.014, w=0.1, rho=760.0)


def _table1_numpy(x):
    """b0 (eq 57) and B(x) = ρ l(x) A1²/A2 (eqs 53-56), in plain numpy from Table 1."""
    D, d, r_h, P_h, w, rho = (TABLE1[k] for k in ("D", "d", "r_h", "P_h", "w", "rho"))
    A1 = np.pi * (D**2 - d**2) / 4
    A2 = np.pi * r_h**2 / 2
    helix = np.sqrt(P_h**2 + (np.pi * D) ** 2)
    length = helix / P_h * (w / 2 - x)
    B = rho * length * A1**2 / A2
    b0 = np.pi * rho * (D**2 - d**2) ** 2 * helix / (8 * P_h * r_h**2)
    return b0, B, A1, A2, length


class _TanhMemInerter(AbstractMemInerter):
    """δ̂(x) = b ℓ tanh(x/ℓ): a non-polynomial mem-inerter with no closed forms, so every state
    function goes through the generic autodiff, quadrature and Newton code. Independent closed
    forms: B(x) = b sech²(x/ℓ), T̄*(x) = b ℓ² log cosh(x/ℓ), x̂(δ) = ℓ artanh(δ/(b ℓ))."""

    b: float = 3.0
    ell: float = 0.02

    def delta(self, x):
        return self.b * self.ell * jnp.tanh(x / self.ell)

    def inertance(self, x):
        return generic_inertance(self, x)

    def co_energy(self, x):
        return generic_co_energy(self, x)

    def displacement(self, delta):
        return generic_inerter_displacement(self, delta)


# ---------------------------------------------------------------------------------------------
# Fluid mem-inerter, Section 6.1


def test_fluid_table1_b0_and_inertance():
    m = FluidMemInerter()
    b0, B0, A1, A2, l0 = _table1_numpy(0.0)
    # Eq 53 at x = 0: ρ l(0) A1²/A2 must equal (b0/2) w with b0 from eq 57.
    assert B0 == pytest.approx(b0 * TABLE1["w"] / 2, rel=1e-12)
    assert float(m.b0) == pytest.approx(b0, rel=1e-12)
    assert float(m.inertance(0.0)) == pytest.approx(B0, rel=1e-12)
    assert float(m.A1) == pytest.approx(A1, rel=1e-12)
    assert float(m.A2) == pytest.approx(A2, rel=1e-12)
    assert float(m.channel_length(0.0)) == pytest.approx(l0, rel=1e-12)
    # The rounded values quoted in the paper notes, to their printed precision.
    assert round(float(m.b0), 2) == 411.83
    assert round(float(m.inertance(0.0)), 2) == 20.59


def test_fluid_inertance_over_stroke():
    m = FluidMemInerter()
    xs = np.linspace(-0.04, 0.045, 9)
    _, B, _, _, _ = _table1_numpy(xs)
    np.testing.assert_allclose(m.inertance(xs), B, rtol=1e-12)
    # Closed-form B (eq 53) equals the autodiff derivative of δ̂ (eq 52) in the base class.
    np.testing.assert_allclose(generic_inertance(m, xs), B, rtol=1e-12)
    # dB/dx = −b0 (eq 53).
    dB = jax.vmap(jax.grad(m.inertance))(jnp.asarray(xs))
    np.testing.assert_allclose(dB, -float(m.b0) * np.ones_like(xs), rtol=1e-12)


def test_fluid_closed_forms_match_generic_base_class():
    m = FluidMemInerter()
    xs = jnp.linspace(-0.04, 0.045, 11)
    # T̄* is a cubic, so the 16-point Gauss-Legendre rule is exact up to rounding.
    np.testing.assert_allclose(
        m.co_energy(xs), generic_co_energy(m, xs), rtol=1e-13, atol=1e-18
    )
    # Hand integral of eq 52: ∫_0^x (b0/2)(w − s) s ds = (b0/2)(w x²/2 − x³/3).
    b0, w = float(m.b0), TABLE1["w"]
    np.testing.assert_allclose(
        m.co_energy(xs), b0 / 2 * (w * xs**2 / 2 - xs**3 / 3), rtol=1e-13, atol=1e-18
    )
    # Closed-form inverse on the branch x < w/2 equals the Newton inverse.
    deltas = m.delta(xs)
    np.testing.assert_allclose(m.displacement(deltas), xs, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        generic_inerter_displacement(m, deltas), xs, rtol=1e-12, atol=1e-15
    )


def test_fluid_stroke_margin_tracks_sign_of_inertance():
    # Above the lower end of the domain (x > −w/2, where the whole channel is on the piston;
    # tests/elements/test_domains.py checks that side) the margin is positive exactly while
    # B(x) > 0.
    m = FluidMemInerter()
    xs = np.linspace(-0.04, 0.1, 29)
    xs = xs[np.abs(xs - 0.05) > 1e-9]
    assert float(m.max_stroke) == pytest.approx(TABLE1["w"] / 2, rel=1e-15)
    np.testing.assert_array_equal(np.sign(m.stroke_margin(xs)), np.sign(m.inertance(xs)))


def _sinusoid(m, X0, omega, theta):
    x = X0 * np.sin(theta)
    v = X0 * omega * np.cos(theta)
    p = np.asarray(m.momentum(x, v))
    return x, v, p


def test_fluid_pinched_hysteresis_loop():
    # Fig 6b: under x = X0 sin ωt the (v, p) locus is a pinched loop of two lobes.
    m = FluidMemInerter()
    X0, omega = 0.04, 2 * np.pi * 2.0
    assert X0 < float(m.max_stroke)
    b0 = float(m.b0)
    n = 4001
    areas = []
    for start in (0.5 * np.pi, 1.5 * np.pi):
        theta = np.linspace(start, start + np.pi, n)
        _, v, p = _sinusoid(m, X0, omega, theta)
        # Pinched: each lobe starts and ends at the origin, because p = 0 whenever v = 0.
        assert abs(p[0]) < 1e-12 * np.max(np.abs(p))
        assert abs(p[-1]) < 1e-12 * np.max(np.abs(p))
        # Shoelace area ½ Σ (v_i p_{i+1} − v_{i+1} p_i) of the closed lobe.
        areas.append(0.5 * np.sum(v[:-1] * p[1:] - v[1:] * p[:-1]))
    # Hand derivation: with p = b0 (w/2 − X0 sin θ) X0 ω cos θ and v = X0 ω cos θ, the shoelace
    # area −∮ p dv = b0 X0³ ω² ∫ (w/2 − X0 s) s c dθ is ±(2/3) b0 X0³ ω² on the lobes
    # θ ∈ [π/2, 3π/2] (v < 0) and [3π/2, 5π/2] (v > 0): nonzero and of opposite orientation.
    expected = 2.0 / 3.0 * b0 * X0**3 * omega**2
    # The polygon's error is O(1/n²) ~ 1e-7 relative.
    assert areas[0] == pytest.approx(expected, rel=1e-5)
    assert areas[1] == pytest.approx(-expected, rel=1e-5)
    # The full period encloses no net area: the lobes cancel.
    assert abs(areas[0] + areas[1]) < 1e-9 * expected


def test_fluid_coincident_zero_crossing():
    # Fig 6c,d: p(t) crosses zero exactly when v(t) does.
    m = FluidMemInerter()
    X0, omega = 0.045, 2 * np.pi * 1.5
    period = 2 * np.pi / omega
    dt = period / 1000
    # Offset grid, so that no sample falls on a zero crossing.
    t = (np.arange(3000) + 0.37) * dt
    _, v, p = _sinusoid(m, X0, omega, omega * t)
    cross_v = np.nonzero(np.diff(np.sign(v)) != 0)[0]
    cross_p = np.nonzero(np.diff(np.sign(p)) != 0)[0]
    np.testing.assert_array_equal(cross_p, cross_v)
    # Two crossings per period, at t = (k + ½) π / ω.
    expected = (np.arange(6) + 0.5) * np.pi / omega
    assert len(cross_v) == 6
    assert np.all(np.abs(t[cross_v] - expected) < dt)


def test_fluid_gradients_wrt_geometry_match_finite_differences():
    def b0(D, P_h, r_h):
        return FluidMemInerter(D=D, P_h=P_h, r_h=r_h).b0

    def B_at_0(D, P_h, r_h):
        return FluidMemInerter(D=D, P_h=P_h, r_h=r_h).inertance(0.0)

    args = (TABLE1["D"], TABLE1["P_h"], TABLE1["r_h"])
    for f in (b0, B_at_0):
        grads = jax.grad(f, argnums=(0, 1, 2))(*args)
        for i, g in enumerate(grads):
            h = 1e-6 * args[i]
            up = list(args)
            down = list(args)
            up[i] += h
            down[i] -= h
            fd = (float(f(*up)) - float(f(*down))) / (2 * h)
            # Central difference: truncation ~h² and rounding ~1e-16/1e-6 relative.
            assert float(g) == pytest.approx(fd, rel=1e-7)


def test_fluid_fields_are_differentiable_leaves():
    # rho given as an int must still become a float leaf; b0 ∝ ρ, so ∂b0/∂ρ = b0/ρ.
    m = FluidMemInerter(rho=760)
    grads = eqx.filter_grad(lambda m: m.b0)(m)
    assert float(grads.rho) == pytest.approx(float(m.b0) / 760.0, rel=1e-12)
    # Validation is skipped for tracers, so the element can be built under jit and vmap.
    b0s = jax.vmap(lambda D: FluidMemInerter(D=D).b0)(jnp.array([0.04, 0.05]))
    assert float(b0s[1]) == pytest.approx(float(m.b0), rel=1e-12)
    assert float(jax.jit(lambda D: FluidMemInerter(D=D).b0)(0.05)) == pytest.approx(
        float(m.b0), rel=1e-12
    )


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(D=-0.05), "FluidMemInerter: D must be finite and > 0"),
        (dict(D=float("inf")), "FluidMemInerter: D must be finite and > 0"),
        (dict(d=0.05), "FluidMemInerter: d must satisfy 0 < d < D (got d=0.05, D=0.05)"),
        (dict(d=0.06), "FluidMemInerter: d must satisfy 0 < d < D (got d=0.06, D=0.05)"),
        (dict(d=0.0), "FluidMemInerter: d must satisfy 0 < d < D"),
        (dict(d=float("nan")), "FluidMemInerter: d must be finite"),
        (dict(r_h=0.0), "FluidMemInerter: r_h must be finite and > 0"),
        (dict(r_h=-0.006), "FluidMemInerter: r_h must be finite and > 0"),
        (dict(P_h=0.0), "FluidMemInerter: P_h must be finite and > 0"),
        (dict(P_h=-1.0), "FluidMemInerter: P_h must be finite and > 0"),
        (dict(w=0.0), "FluidMemInerter: w must be finite and > 0"),
        (dict(w=float("nan")), "FluidMemInerter: w must be finite and > 0"),
        (dict(rho=0.0), "FluidMemInerter: rho must be finite and > 0"),
        (dict(rho=-760.0), "FluidMemInerter: rho must be finite and > 0"),
        (dict(rho=float("inf")), "FluidMemInerter: rho must be finite and > 0"),
    ],
)
def test_fluid_invalid_geometry_raises(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        FluidMemInerter(**kwargs)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: LinearMemInerter(0.0), "LinearMemInerter: b must be finite and > 0"),
        (lambda: LinearSpring(-1.0), "LinearSpring: k must be finite and > 0"),
        (lambda: LinearDamper(float("nan")), "LinearDamper: c must be finite and > 0"),
        (lambda: CubicMemSpring(1.0, -1.0), "CubicMemSpring: k3 must be finite and >= 0"),
        (lambda: TaperedMemDamper(1.0, 0.0), "TaperedMemDamper: length must be finite and > 0"),
        (lambda: PolynomialMemInerter([]), "PolynomialMemInerter: coeffs must be a non-empty"),
        (lambda: PolynomialMemInerter([[1.0]]), "PolynomialMemInerter: coeffs must be a non-empty"),
        (lambda: PolynomialMemInerter([0.0, 1.0]), "coeffs[0] must be finite and > 0"),
        (lambda: PolynomialMemInerter([1.0, np.inf]), "coeffs must be finite"),
    ],
)
def test_other_invalid_parameters_raise(make, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        make()


# ---------------------------------------------------------------------------------------------
# Mem-inerter force and the classical co-energy (eqs 24, 26-28)


def test_meminerter_force_is_time_derivative_of_momentum():
    # Eq 24: f = dp/dt along a trajectory. Compare with a central difference of p(t).
    m = FluidMemInerter()
    X0, omega = 0.03, 7.0

    def traj(t):
        return X0 * np.sin(omega * t), X0 * omega * np.cos(omega * t)

    t, h = np.array([0.1, 0.4, 0.9]), 1e-5
    x, v = traj(t)
    a = -(omega**2) * x
    (xp, vp), (xm, vm) = traj(t + h), traj(t - h)
    fd = (np.asarray(m.momentum(xp, vp)) - np.asarray(m.momentum(xm, vm))) / (2 * h)
    np.testing.assert_allclose(m.force(x, v, a), fd, rtol=1e-8)
    # And the hand form B a + B' v² with B' = −b0.
    b0 = float(m.b0)
    np.testing.assert_allclose(m.force(x, v, a), m.inertance(x) * a - b0 * v**2, rtol=1e-12)


def test_classical_co_energy_gives_the_half_factor_force():
    # Euler-Lagrange of L = ½ B(x) v² (eq 26) gives B a + ½ B' v² (eq 28), not eq 24.
    m = FluidMemInerter()

    def euler_lagrange(x, v, a):
        dL_dv = lambda x, v: jax.grad(m.classical_co_energy, argnums=1)(x, v)  # noqa: E731
        _, ddt = jax.jvp(dL_dv, (x, v), (v, a))
        return ddt - jax.grad(m.classical_co_energy, argnums=0)(x, v)

    b0 = float(m.b0)
    for x, v, a in [(0.01, 0.3, -2.0), (-0.02, -0.5, 1.0), (0.04, 0.8, 0.1)]:
        el = float(euler_lagrange(x, v, a))
        B = float(m.inertance(x))
        assert el == pytest.approx(B * a - 0.5 * b0 * v**2, rel=1e-12)
        # The difference from the correct force is the ½ Ḃ ẋ term (Section 4.1).
        assert float(m.force(x, v, a)) - el == pytest.approx(-0.5 * b0 * v**2, rel=1e-10)


# ---------------------------------------------------------------------------------------------
# Legendre relations of the memory state functions (eqs 37, 40, 41-42)


def _check_legendre(co, comp, constitutive, slope, xs, tol=1e-10):
    """co(x) and comp(y) are Legendre partners for y = constitutive(x) with slope = y'(x):
    co + comp = x y, d co/dx = y, d comp/dy = x, d² co/dx² = slope."""
    ys = constitutive(xs)
    scale = np.max(np.abs(xs * ys))
    np.testing.assert_allclose(co(xs) + comp(ys), xs * ys, rtol=0, atol=tol * scale)
    np.testing.assert_allclose(jax.vmap(jax.grad(co))(xs), ys, rtol=tol, atol=tol * np.max(abs(ys)))
    np.testing.assert_allclose(
        jax.vmap(jax.grad(comp))(ys), xs, rtol=tol, atol=tol * np.max(abs(xs))
    )
    np.testing.assert_allclose(
        jax.vmap(jax.grad(jax.grad(co)))(xs), slope(xs), rtol=tol, atol=tol * np.max(abs(slope(xs)))
    )


def test_polynomial_meminerter_generic_state_functions():
    a = np.array([2.0, -3.0, 4.0, 1.5])  # δ̂ = 2x − 3x² + 4x³ + 1.5x⁴
    m = PolynomialMemInerter(a)
    xs = jnp.linspace(-0.3, 0.3, 13)  # B = 2 − 6x + 12x² + 6x³ > 0 here
    k = np.arange(1, len(a) + 1)
    delta_hand = sum(a[i] * xs ** k[i] for i in range(len(a)))
    B_hand = sum(k[i] * a[i] * xs ** (k[i] - 1) for i in range(len(a)))
    co_hand = sum(a[i] * xs ** (k[i] + 1) / (k[i] + 1) for i in range(len(a)))
    np.testing.assert_allclose(m.delta(xs), delta_hand, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(m.inertance(xs), B_hand, rtol=1e-13)
    np.testing.assert_allclose(m.co_energy(xs), co_hand, rtol=1e-13, atol=1e-16)
    np.testing.assert_allclose(m.displacement(delta_hand), xs, rtol=1e-12, atol=1e-15)
    # Eq 37: T̄ + T̄* = δ x, x = dT̄/dδ, δ = dT̄*/dx.
    _check_legendre(m.co_energy, m.energy, m.delta, m.inertance, xs)


def test_non_polynomial_meminerter_quadrature_and_newton():
    m = _TanhMemInerter()
    b, ell = m.b, m.ell
    xs = jnp.linspace(-1.5 * ell, 1.5 * ell, 13)
    np.testing.assert_allclose(m.inertance(xs), b / np.cosh(xs / ell) ** 2, rtol=1e-13)
    # 16-point Gauss-Legendre on an analytic integrand: rounding-level agreement.
    np.testing.assert_allclose(
        m.co_energy(xs), b * ell**2 * np.log(np.cosh(xs / ell)), rtol=1e-12, atol=1e-18
    )
    deltas = m.delta(xs)
    np.testing.assert_allclose(
        m.displacement(deltas), ell * np.arctanh(deltas / (b * ell)), rtol=1e-12, atol=1e-17
    )
    _check_legendre(m.co_energy, m.energy, m.delta, m.inertance, xs)


def test_linear_meminerter_is_an_inerter():
    b = 3.5
    m = LinearMemInerter(b)
    xs = jnp.linspace(-0.2, 0.2, 5)
    v, a = 0.7, -1.3
    np.testing.assert_allclose(m.force(xs, v, a), b * a * np.ones(5), rtol=1e-15)
    np.testing.assert_allclose(m.momentum(xs, v), b * v * np.ones(5), rtol=1e-15)
    np.testing.assert_allclose(m.co_energy(xs), 0.5 * b * xs**2, rtol=1e-15)
    np.testing.assert_allclose(m.energy(b * xs), 0.5 * b * xs**2, rtol=1e-15)
    # Closed-form overrides agree with the generic base class.
    np.testing.assert_allclose(generic_co_energy(m, xs), m.co_energy(xs), rtol=1e-14)
    np.testing.assert_allclose(generic_inertance(m, xs), m.inertance(xs), rtol=1e-15)
    # For a linear element the classical and integrated forces coincide.
    np.testing.assert_allclose(m.classical_co_energy(xs, v), 0.5 * b * v**2 * np.ones(5))


def test_cubic_memspring():
    k, k3 = 2.0e3, 5.0e6
    s = CubicMemSpring(k, k3)
    zs = jnp.linspace(-0.04, 0.04, 11)
    np.testing.assert_allclose(s.stiffness(zs), k + 3 * k3 * zs**2, rtol=1e-13)
    np.testing.assert_allclose(
        s.integrated_energy(zs), generic_spring_energy(s, zs), rtol=1e-13, atol=1e-18
    )
    np.testing.assert_allclose(s.absement(s.momentum(zs)), zs, rtol=1e-12, atol=1e-16)
    # Eq 40: V̄ + V̄* = p ζ, ζ = dV̄*/dp, p = dV̄/dζ.
    _check_legendre(s.integrated_energy, s.co_energy, s.momentum, s.stiffness, zs)


def test_memspring_force_is_time_derivative_of_momentum():
    # Eq 7: f = K_M(ζ) x = d p̂(ζ(t))/dt with ζ̇ = x.
    s = CubicMemSpring(2.0e3, 5.0e6)
    Z, omega = 0.03, 3.0
    t, h = np.array([0.2, 0.7, 1.3]), 1e-5
    zeta, x = Z * np.sin(omega * t), Z * omega * np.cos(omega * t)
    fd = (
        np.asarray(s.momentum(Z * np.sin(omega * (t + h))))
        - np.asarray(s.momentum(Z * np.sin(omega * (t - h))))
    ) / (2 * h)
    np.testing.assert_allclose(s.force(zeta, x), fd, rtol=1e-8)


def test_linear_spring_is_hooke():
    k = 1.2e4
    s = LinearSpring(k)
    zs = jnp.linspace(-0.01, 0.01, 5)
    np.testing.assert_allclose(s.force(zs, 0.003), k * 0.003 * np.ones(5), rtol=1e-15)
    np.testing.assert_allclose(s.integrated_energy(zs), 0.5 * k * zs**2, rtol=1e-15)
    np.testing.assert_allclose(s.co_energy(k * zs), 0.5 * k * zs**2, rtol=1e-15)
    np.testing.assert_allclose(
        AbstractMemSpring.co_energy(s, k * zs), 0.5 * k * zs**2, rtol=1e-13, atol=1e-20
    )


def test_tapered_memdamper():
    c0, ell = 800.0, 0.02
    dmp = TaperedMemDamper(c0, ell)
    xs = jnp.linspace(-0.05, 0.05, 11)
    np.testing.assert_allclose(dmp.damping(xs), c0 * (1 + (xs / ell) ** 2), rtol=1e-13)
    np.testing.assert_allclose(
        dmp.integrated_dissipation(xs),
        generic_dissipation(dmp, xs),
        rtol=1e-13,
        atol=1e-18,
    )
    np.testing.assert_allclose(dmp.displacement(dmp.momentum(xs)), xs, rtol=1e-12, atol=1e-16)
    # Eqs 41-42: D̄ + D̄* = p x, x = dD̄*/dp, p = dD̄/dx.
    _check_legendre(dmp.integrated_dissipation, dmp.co_dissipation, dmp.momentum, dmp.damping, xs)
    # Eq 6: f = C_M(x) v = d p̂(x(t))/dt.
    X, omega, h = 0.04, 5.0, 1e-5
    t = np.array([0.1, 0.5])
    fd = (
        np.asarray(dmp.momentum(X * np.sin(omega * (t + h))))
        - np.asarray(dmp.momentum(X * np.sin(omega * (t - h))))
    ) / (2 * h)
    np.testing.assert_allclose(
        dmp.force(X * np.sin(omega * t), X * omega * np.cos(omega * t)), fd, rtol=1e-8
    )


def test_linear_damper():
    c = 350.0
    dmp = LinearDamper(c)
    xs = jnp.linspace(-0.01, 0.01, 5)
    np.testing.assert_allclose(dmp.force(xs, 0.2), c * 0.2 * np.ones(5), rtol=1e-15)
    # D̄ = ½ c x²: at x = ζ̇ the Rayleigh-like ½ c ζ̇² of the integrated method (eq 65).
    np.testing.assert_allclose(dmp.integrated_dissipation(xs), 0.5 * c * xs**2, rtol=1e-15)
    np.testing.assert_allclose(dmp.co_dissipation(c * xs), 0.5 * c * xs**2, rtol=1e-15)
    assert math.isclose(float(jax.grad(dmp.integrated_dissipation)(0.004)), c * 0.004)
