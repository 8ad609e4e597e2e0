"""The left Caputo derivative (paper eq 15) two ways, and the fractional memory elements.

Independent references: the Mittag-Leffler solution of ``ᶜD^α y = −y`` (series and integral
representation, ``fractional_reference.py``), the closed-form Caputo derivative of t², the
integer-order elements (α = 1), and central finite differences.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from fractional_reference import mittag_leffler, ml_integral, ml_series

import memjax
from memjax import elements, studies
from memjax.models import examples, fractional

ALPHAS = (0.3, 0.5, 0.7, 0.9)


def test_mittag_leffler_reference_is_consistent():
    # The two independent evaluations agree where both are accurate (0.2 <= t^α <= 1); the
    # series has no cancellation there, the quadrature asks for 1e-13 relative.
    for alpha in ALPHAS:
        for t in (0.2 ** (1 / alpha), 0.5 ** (1 / alpha), 0.99 ** (1 / alpha)):
            assert abs(ml_series(alpha, t**alpha) / ml_integral(alpha, t) - 1) < 1e-11


def test_l1_caputo_of_t_squared():
    # ᶜD^α t² = 2 t^(2−α)/Γ(3−α); the L1 error on a uniform mesh is O(h^(2−α)) for a smooth
    # signal: the fitted order over h = 1/100 ... 1/800 is within 0.1 of 2 − α.
    for alpha in ALPHAS:
        errors, ns = [], (100, 200, 400, 800)
        for n in ns:
            t = np.linspace(0.0, 1.0, n + 1)
            d = np.asarray(elements.caputo_l1(t**2, t, alpha))
            errors.append(np.max(np.abs(d - 2 * t ** (2 - alpha) / math.gamma(3 - alpha))))
        order = -np.polyfit(np.log(ns), np.log(errors), 1)[0]
        assert abs(order - (2 - alpha)) < 0.1, (alpha, order)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_l1_relaxation_converges_at_order_two_minus_alpha(alpha):
    # On the graded mesh the L1 scheme for ᶜD^α y = −y has max-norm error O(N^−(2−α))
    # (Stynes, O'Riordan, Gracia 2017). Errors on 65 mesh points common to every N (t ∈ [0, 1]);
    # measured orders 1.63, 1.47, 1.27, 1.05 for α = 0.3, 0.5, 0.7, 0.9 against 1.7 ... 1.1.
    ns = (128, 256, 512, 1024, 2048)
    coarse = np.arange(65)
    ref = mittag_leffler(alpha, elements.graded_mesh(1.0, 64, alpha))
    errors = []
    for n in ns:
        y = np.asarray(elements.l1_relaxation(alpha, 1.0, elements.graded_mesh(1.0, n, alpha)))
        errors.append(np.max(np.abs(y[coarse * (n // 64)] - ref)))
    order = -np.polyfit(np.log(ns), np.log(errors), 1)[0]
    assert abs(order - (2 - alpha)) < 0.1, (errors, order)


# Save times on [0, 10]: t = 0, a log-spaced run down to 1e-4 (where y changes fastest) and a
# uniform grid.
TIMES = np.concatenate([[0.0], np.logspace(-4, -2, 9), np.linspace(0.02, 10.0, 100)])


def test_sum_of_exponentials_matches_mittag_leffler():
    # The default kernel (rates 1e-5 ... 1e6, 2 per e-fold: 51 exponentials + 1 integrator =
    # 52 auxiliary states) stays within 1e-4 relative of E_α(−t^α) on [0, 10]. The solution is
    # positive and decreasing, so relative error is well defined everywhere. Measured maxima:
    # 4.1e-5, 1.9e-5, 8.2e-6, 3.2e-5 for α = 0.3, 0.5, 0.7, 0.9 (quadrature error of the
    # trapezoidal rule in log r, step 0.5; solver tolerance 1e-10 is far below it).
    kernel = elements.CaputoKernel(0.5)
    assert kernel.n_states == 52
    solve = jax.jit(jax.vmap(lambda a: elements.kernel_relaxation(
        elements.CaputoKernel(a), 1.0, jnp.asarray(TIMES))))
    ys = np.asarray(solve(jnp.asarray(ALPHAS)))
    for alpha, y in zip(ALPHAS, ys, strict=True):
        ref = mittag_leffler(alpha, TIMES)
        assert np.max(np.abs(y / ref - 1)) < 1e-4, alpha


def test_fast_l1_equals_l1_up_to_the_kernel_error():
    # The fast L1 scheme is the L1 discretisation with the history kernel from the default
    # sum of exponentials: on a uniform mesh (steps 5e-3 s >> 1/max_rate) it stays within
    # 1e-4 relative of L1 for the relaxation solution (measured 4.1e-5 at α = 0.3, 1.3e-6 at
    # α = 0.9) and within 1e-4 (absolute, |D^α sin| <= 1) for the derivative of sin t.
    mesh = np.linspace(0.0, 10.0, 2001)
    for alpha in ALPHAS:
        kernel = elements.CaputoKernel(alpha)
        fast = elements.l1_fast_relaxation(kernel, 1.0, mesh)
        exact = elements.l1_relaxation(alpha, 1.0, mesh)
        assert np.max(np.abs(fast / exact - 1)) < 1e-4, alpha
        signal = np.sin(mesh)
        gap = elements.caputo_l1_fast(signal, mesh, kernel) - elements.caputo_l1(signal, mesh,
                                                                                 alpha)
        assert np.max(np.abs(gap)) < 1e-4, alpha


def test_kernel_integer_limit_and_weight_derivatives():
    # At α = 1 the representation is the identity I^0 u = u, exactly.
    kernel = elements.CaputoKernel(1.0)
    states = jnp.linspace(-1.0, 1.0, kernel.n_states)
    assert kernel.integral(states, 0.3) == 0.3
    assert kernel.integral_rate(states, 0.3, -2.0) == -2.0
    # The weights are JAX functions of α: d/dα of the represented I^(1−α) u against a central
    # difference (step 1e-5; truncation ~1e-10 relative, rounding ~1e-11).
    states = jnp.asarray(np.random.default_rng(0).normal(size=kernel.n_states))

    def value(a):
        return elements.CaputoKernel(a).integral(states, 0.7)

    for a in (0.3, 0.6, 0.95):
        fd = (value(a + 1e-5) - value(a - 1e-5)) / 2e-5
        assert abs(jax.grad(value)(a) / fd - 1) < 1e-6


@pytest.mark.slow
def test_relaxation_derivative_in_alpha():
    # d/dα of the relaxation solution at t = 1 through the adaptive implicit solve, against a
    # central difference (step 1e-4: truncation ~1e-9 relative; solver rtol 1e-12). Slow: the
    # reverse pass through Kvaerno5 takes about 20 s to compile.
    def y1(a):
        return elements.kernel_relaxation(elements.CaputoKernel(a), 1.0, jnp.array([0.0, 1.0]),
                                          rtol=1e-12, atol=1e-14)[-1]

    g = jax.grad(y1)(0.6)
    fd = (y1(0.6 + 1e-4) - y1(0.6 - 1e-4)) / 2e-4
    assert abs(g / fd - 1) < 1e-5


def test_element_construction_and_integer_limits():
    with pytest.raises(ValueError, match="alpha"):
        elements.CaputoKernel(1.5)
    with pytest.raises(ValueError, match="alpha"):
        elements.FractionalMemDamper(elements.LinearDamper(1.0), 0.0)
    with pytest.raises(ValueError, match="AbstractMemDamper"):
        elements.FractionalMemDamper(elements.LinearSpring(1.0), 0.5)
    tapered = elements.TaperedMemDamper(3.0, 0.1)
    damper = elements.FractionalMemDamper(tapered, 1.0)
    states = jnp.ones(damper.n_states)
    x, v = jnp.array([0.02, -0.05]), jnp.array([0.3, 1.1])
    # α = 1: the mem-damper's f = C_M(x) v (eq 6) and its D̄ (eq 41), to rounding.
    np.testing.assert_allclose(damper.force(jnp.stack([states] * 2), x, v), tapered.force(x, v),
                               rtol=1e-15)
    np.testing.assert_allclose(damper.integrated_dissipation(x),
                               tapered.integrated_dissipation(x), rtol=1e-15)
    cubic = elements.CubicMemSpring(2.0, 50.0)
    spring = elements.FractionalMemSpring(cubic, 1.0)
    zeta = jnp.array([0.01, -0.2])
    # α = 1: the mem-spring's f = K_M(ζ) x (eq 7).
    np.testing.assert_allclose(spring.force(jnp.stack([states] * 2), zeta, v), cubic.force(zeta, v),
                               rtol=1e-15)


def test_fractional_spring_is_a_fractional_integral_of_displacement():
    # Linear fractional mem-spring driven by ζ = t²/2 (x = t): f = k I^(1−α) x
    # = k t^(2−α)/Γ(3−α). States integrated exactly (the inputs are polynomials in t, each
    # mode is a linear ODE), so only the kernel's representation error remains; 1e-4 relative
    # is the accuracy the kernel's default grid reaches on [0.01, 10] (cf. the Mittag-Leffler
    # test).
    alpha, k = 0.4, 3.0
    spring = elements.FractionalMemSpring(elements.LinearSpring(k), alpha,
                                          max_rate=elements.MAX_RATE)
    r = np.asarray(spring.kernel.rates)
    for t in (0.01, 0.3, 2.0, 10.0):
        # φ_j = ∫_0^t e^(−r(t−s)) s²/2 ds in closed form; φ_0 = t³/6.
        phi = (t**2 / (2 * r) - t / r**2 + (1 - np.exp(-r * t)) / r**3)
        states = jnp.asarray(np.concatenate([phi, [t**3 / 6]]))
        f = spring.force(states, t**2 / 2, t)
        assert abs(f / (k * t ** (2 - alpha) / math.gamma(3 - alpha)) - 1) < 1e-4, t


def test_figure4_alpha_to_one_recovers_the_integer_damper():
    # α = 1: the fractional Figure 4 system is the integer-order one; the two formulations
    # differ (damper in Q instead of D̄) only by the Tsit5 truncation error.
    integer = examples.figure4_member({})
    one = fractional.figure4_fractional_member({"alpha": 1.0})
    for name in ("ptp_x", "rms_acc", "peak_stroke"):
        assert abs(one[name] / integer[name] - 1) < 1e-12
    # α → 1: the response converges to it linearly in 1 − α.
    gaps = [abs(fractional.figure4_fractional_member({"alpha": 1 - e})["rms_acc"]
                / integer["rms_acc"] - 1) for e in (1e-2, 1e-3, 1e-4)]
    assert 8 < gaps[0] / gaps[1] < 12 and 8 < gaps[1] / gaps[2] < 12, gaps


def test_figure4_damper_force_matches_l1_of_the_simulated_deflection():
    # The fast representation inside a model against the exact history: ᶜD^α x of the saved
    # deflection by L1 (2001 samples) and the damper's ẏ from its saved kernel states. The
    # kernel is cut at max_rate = 400/s (2/step of the default 400 steps); the rates above are
    # lumped as instantaneous. That is wrong in the first moments of the history (at t = 0 the
    # lumped term gives w_∞ v0 where ᶜD^α x = 0: 7 % of the peak value, decaying within about
    # 0.05 s) and accurate afterwards: measured 8.1e-4 of the peak value for t >= 0.05 s, of
    # which about 1.5e-4 is the L1 error itself (self-convergence). Bound 2e-3.
    alpha, t1, n = 0.5, 2.0, 2001
    member = {**fractional.FIGURE4_FRACTIONAL_DEFAULTS, "alpha": alpha}
    damper = elements.FractionalMemDamper(elements.LinearDamper(1.0), alpha, min_rate=1e-3,
                                          max_rate=400.0)
    device = elements.FluidMemInerter(**{k: member[k] for k in ("D", "d", "r_h", "P_h", "w",
                                                                  "rho")})
    out = fractional.figure4_fractional_response(device, member["mass"], member["k"], damper,
                                                 member["v0"], t1=t1, steps=1600,
                                                 n_save=n, solution=True)
    sol = out["solution"]
    x, v = sol.state.x[:, 0], sol.state.v[:, 0]
    fast = damper.kernel.integral_rate(sol.state.aux, x, v)
    exact = elements.caputo_l1(x, sol.ts, alpha)
    err = jnp.abs(fast - exact) / jnp.max(jnp.abs(exact))
    assert jnp.max(jnp.where(sol.ts >= 0.05, err, 0.0)) < 2e-3


def test_figure4_derivatives_match_central_differences():
    # d rms_acc/dα and d/d(geometry) by reverse mode through the fixed-step solve (exact
    # derivatives of the discrete solution) against central differences with relative step
    # 1e-4: truncation error ~1e-8 relative, rounding ~1e-12; bound 1e-5.
    point = {"alpha": 0.6, "D": 0.05, "d": 0.02, "r_h": 0.006, "P_h": 0.014}

    def fn(params, adjoint):
        return fractional.figure4_fractional_member(params, adjoint)["rms_acc"]

    grads = studies.gradient(fn, point)
    for name, value in point.items():
        h = 1e-4 * value
        up = fn({**point, name: value + h}, None)
        down = fn({**point, name: value - h}, None)
        fd = (up - down) / (2 * h)
        assert abs(grads[name] / fd - 1) < 1e-5, (name, float(grads[name]), float(fd))


def test_figure4_runs_under_simulate_batch_and_vmap():
    # A fractional element's states are ordinary aux states: simulate_batch over α gives what
    # vmap of simulate gives, to rounding (1e-12).
    alphas = jnp.array([0.3, 0.6, 0.9])
    member = fractional.FIGURE4_FRACTIONAL_DEFAULTS
    device = elements.FluidMemInerter(**{k: member[k] for k in ("D", "d", "r_h", "P_h", "w",
                                                                  "rho")})
    dampers = jax.vmap(lambda a: elements.FractionalMemDamper(
        elements.LinearDamper(member["c"]), a, min_rate=1e-3, max_rate=400.0))(alphas)
    system = fractional.figure4_fractional_system(dampers.n_states)
    state0 = jax.vmap(lambda d: system.initial_state(jnp.zeros(1), jnp.array([member["v0"]]),
                                                     d.initial_states()))(dampers)
    shared = {"device": device, "mass": member["mass"], "k": member["k"]}
    args = jax.tree.map(lambda leaf: jnp.broadcast_to(leaf, (3,) + jnp.shape(leaf)), shared)
    args["damper"] = dampers
    ts = jnp.linspace(0.0, 2.0, 11)
    batch = memjax.simulate_batch(system, state0, args, t1=2.0, steps=400, ts=ts)
    single = jax.vmap(lambda s, a: memjax.simulate(system, s, a, t1=2.0, ts=ts, steps=400))(
        state0, args)
    np.testing.assert_allclose(batch.state.x, single.state.x, rtol=1e-12, atol=1e-15)
    assert not np.allclose(batch.state.x[0], batch.state.x[2])


def _mass_on_spring_with(damper):
    # The usage example of docs/fractional.md: m = 10, k = 1000 (ω = 10 rad/s), v0 = 0.1.
    system = memjax.IntegratedLagrangian(
        lambda t, z, zd, a: 0.5 * 10.0 * zd[0] ** 2 - 0.5 * 1000.0 * z[0] ** 2, 1,
        forces=lambda t, s, d: -d.force(s.aux, s.x[0], s.v[0])[None],
        aux_rate=lambda t, s, d: d.state_rates(s.aux, s.x[0]),
        n_aux=damper.n_states)
    return system, system.initial_state(jnp.zeros(1), jnp.array([0.1]), damper.initial_states())


def test_default_fractional_damper_runs_under_simulate_defaults():
    # A fractional damper as constructed by default, in simulate as called by default
    # (adaptive Tsit5, 100 000 steps): the run reaches t1 = 5 s with every save point valid.
    # Reference: the kernel's full grid (rates to 1e6 /s, checked against Mittag-Leffler
    # above) under the implicit Kvaerno5 at rtol 1e-10. The default grid lumps the rates above
    # 1e4 /s into an instantaneous term; for this 10 rad/s oscillator that costs 1.4e-5 of the
    # peak (measured); bound 1e-4.
    import diffrax

    ts = jnp.linspace(0.0, 5.0, 20)
    default = elements.FractionalMemDamper(elements.LinearDamper(5.0), 0.5)
    assert default.kernel.rates[-1] <= elements.ELEMENT_MAX_RATE
    system, state0 = _mass_on_spring_with(default)
    sol = memjax.simulate(system, state0, default, t1=5.0, ts=ts)
    assert int(sol.status) == memjax.Status.SUCCESS and bool(jnp.all(sol.valid))
    assert int(sol.num_steps) < 100_000 // 2

    full = elements.FractionalMemDamper(elements.LinearDamper(5.0), 0.5,
                                        max_rate=elements.MAX_RATE)
    system, state0 = _mass_on_spring_with(full)
    ref = memjax.simulate(system, state0, full, t1=5.0, ts=ts, solver=diffrax.Kvaerno5(),
                          rtol=1e-10, atol=1e-12)
    assert int(ref.status) == memjax.Status.SUCCESS
    x, x_ref = sol.state.x[:, 0], ref.state.x[:, 0]
    assert float(jnp.max(jnp.abs(x - x_ref)) / jnp.max(jnp.abs(x_ref))) < 1e-4
