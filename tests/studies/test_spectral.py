"""Random vibration in the frequency domain (memjax.studies.spectral), against independent
results: textbook closed forms, scipy's Lyapunov solver, quadrature, central differences, and
(slow tier) memjax's own time simulation over many road seeds."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate as si
import scipy.linalg as sl
from spectral_systems import (
    QUARTER,
    SDOF,
    quarter_by_hand,
    quarter_state_space,
    sdof_state_space,
)

from memjax.models import shimmy
from memjax.paper import spectral as shimmy_spectral
from memjax.studies import spectral


def _stable(n, seed, batch=()):
    rng = np.random.default_rng(seed)
    a = rng.standard_normal(batch + (n, n))
    # Shift the spectrum left of the imaginary axis.
    lam = np.max(np.linalg.eigvals(a).real, axis=-1)
    a = a - (np.asarray(lam)[..., None, None] + 0.5) * np.eye(n)
    b = rng.standard_normal(batch + (n, 2))
    return a, b @ np.swapaxes(b, -1, -2)


# -- closed forms -------------------------------------------------------------------------------

def test_sdof_force_white_noise_textbook():
    """m ẍ + c ẋ + k x = F, F white with intensity W: σ_x² = W/(2kc), σ_v² = W/(2cm)
    (e.g. Crandall & Mark, Random Vibration, with W = 2π S0), E x v = 0."""
    ss = sdof_state_space()
    w = 3.0
    cov = spectral.stationary_covariance(ss, w)
    m, k, c = SDOF["m"], SDOF["k"], SDOF["c"]
    assert int(cov.status) == spectral.SpectralStatus.STABLE
    np.testing.assert_allclose(cov.output[0, 0], w / (2 * k * c), rtol=1e-12)
    np.testing.assert_allclose(cov.output[1, 1], w / (2 * c * m), rtol=1e-12)
    assert abs(float(cov.output[0, 1])) < 1e-12 * float(cov.output[1, 1])


def test_sdof_base_velocity_white_noise_textbook():
    """A mass on a spring and damper to a base whose velocity is white (intensity W), in the
    relative displacement u = x − y and absolute velocity v: σ_u² = W/(4ζω) (= πS0/(2ζω)),
    σ_v² = W ω (1 + 4ζ²)/(4ζ). By hand: u̇ = v − w, v̇ = −ω² u − 2ζω (v − w); the (1,1),
    (2,2) and (1,2) entries of the 2×2 Lyapunov equation give E u v = −W/2, then σ_v², then
    σ_u²."""
    omega, zeta, w = 7.0, 0.05, 0.4
    a = np.array([[0.0, 1.0], [-omega**2, -2 * zeta * omega]])
    b = np.array([[-1.0], [2 * zeta * omega]])
    ss = spectral.StateSpace(A=a, B=b, C=np.eye(2), D=np.zeros((2, 1)),
                             state_names=("u", "v"), input_names=("dy/dt",),
                             output_names=("u", "v"))
    for method in ("eig", "kronecker"):
        cov = spectral.stationary_covariance(ss, w, method=method)
        np.testing.assert_allclose(cov.output[0, 0], w / (4 * zeta * omega), rtol=1e-11)
        np.testing.assert_allclose(cov.output[1, 1], w * omega * (1 + 4 * zeta**2) / (4 * zeta),
                                   rtol=1e-11)


def test_sdof_frequency_response_and_parseval():
    """H(iω) = 1/(k − mω² + icω) from F to x; ∫ S_x dω with S_F = W/(2π) (two-sided) equals
    the Lyapunov variance (trapezoid on a fine grid, both halves of the axis)."""
    ss = sdof_state_space()
    m, k, c = SDOF["m"], SDOF["k"], SDOF["c"]
    omega = np.linspace(0.0, 400.0, 400_001)
    h = np.asarray(spectral.frequency_response(ss, omega))[:, 0, 0]
    np.testing.assert_allclose(h, 1.0 / (k - m * omega**2 + 1j * c * omega), rtol=1e-10)
    w = 2.0
    psd = np.asarray(spectral.output_psd(ss, omega, w / (2 * np.pi)))[:, 0]
    variance = 2 * np.trapezoid(psd, omega)
    # The tail beyond 400 rad/s holds ∫ 2 W/(2π m² ω⁴) ≈ 1.6e-9 of the variance's 1e-4.
    np.testing.assert_allclose(variance, w / (2 * k * c), rtol=1e-4)


# -- scipy as the oracle -----------------------------------------------------------------------

@pytest.mark.parametrize("method", ["eig", "kronecker"])
def test_lyapunov_against_scipy_batched(method):
    a, q = _stable(6, 0, batch=(3,))
    p = np.asarray(spectral.solve_lyapunov(a, q, method=method))
    for i in range(3):
        ref = sl.solve_continuous_lyapunov(a[i], -q[i])
        np.testing.assert_allclose(p[i], ref, rtol=1e-10, atol=1e-12 * np.max(np.abs(ref)))
    assert np.all(np.asarray(spectral.lyapunov_residual(a, q, p)) < 1e-13)


def test_horizon_gramians_against_quadrature():
    """G(T) = ∫₀ᵀ e^{As} Q e^{Aᵀs} ds and S(T) = ∫₀ᵀ (T − s) e^{As} Q e^{Aᵀs} ds by adaptive
    quadrature of scipy's expm, for a stable and for an unstable A (no stationary response,
    but the finite horizon exists)."""
    a, q = _stable(5, 1)
    for shift in (0.0, 0.9):  # the second makes A unstable (largest real part +0.4)
        a_ = a + shift * np.eye(5)
        t = 2.5
        g_ref = si.quad_vec(lambda s: sl.expm(a_ * s) @ q @ sl.expm(a_.T * s), 0, t,
                            epsabs=0, epsrel=1e-13)[0]
        s_ref = si.quad_vec(lambda s: (t - s) * sl.expm(a_ * s) @ q @ sl.expm(a_.T * s), 0,
                            t, epsabs=0, epsrel=1e-13)[0]
        g, s, phi = spectral.horizon_gramians(a_, q, t)
        np.testing.assert_allclose(g, g_ref, rtol=1e-11, atol=1e-13 * np.max(np.abs(g_ref)))
        np.testing.assert_allclose(s, s_ref, rtol=1e-11, atol=1e-13 * np.max(np.abs(s_ref)))
        np.testing.assert_allclose(phi, sl.expm(a_ * t), rtol=1e-12, atol=1e-14)


def test_horizon_gramians_second_matrix_against_quadrature():
    """The Gramian of a second matrix carried through the same doublings (`q0`, here the
    z₀ z₀ᵀ of a deterministic start) against quadrature, with G and S of `q` as without it;
    for a stable and an unstable A."""
    a, q = _stable(4, 5)
    z0 = np.array([0.4, -0.2, 0.1, 0.3])
    q0 = np.outer(z0, z0)
    for shift in (0.0, 1.2):
        a_ = a + shift * np.eye(4)
        t = 3.0
        ref = si.quad_vec(lambda s: sl.expm(a_ * s) @ q0 @ sl.expm(a_.T * s), 0, t,
                          epsabs=0, epsrel=1e-13)[0]
        g, s, phi, g0 = spectral.horizon_gramians(a_, q, t, q0=q0)
        np.testing.assert_allclose(g0, ref, rtol=1e-11, atol=1e-13 * np.max(np.abs(ref)))
        alone = spectral.horizon_gramians(a_, q, t)
        for x, y in zip((g, s, phi), alone):
            np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-15 * np.max(np.abs(y)))


def test_balance_scaling_is_exact_and_shrinks_the_norm():
    """A = D M D⁻¹ with M well scaled and D = diag(2^(0, 12, −9, 20, 3)) (states in very
    different units): the balancing is powers of two, brings ‖Ã‖₁ within a factor 2 of ‖M‖₁ (from
    ~10⁶ times it), and the Gramians in balanced coordinates equal the unbalanced ones and
    quadrature, with Φ = e^{AT}."""
    m, q_m = _stable(5, 7)
    d = 2.0 ** np.array([0, 12, -9, 20, 3])
    a, q = d[:, None] * m / d[None, :], d[:, None] * q_m * d[None, :]
    scale = np.asarray(spectral.balance_scaling(a))
    assert np.all(np.log2(scale) == np.round(np.log2(scale)))
    balanced = a * scale[None, :] / scale[:, None]
    assert np.max(np.abs(balanced).sum(0)) < 2 * np.max(np.abs(m).sum(0))
    assert np.max(np.abs(a).sum(0)) > 1e5 * np.max(np.abs(m).sum(0))
    t = 2.0
    g_ref = d[:, None] * si.quad_vec(lambda s: sl.expm(m * s) @ q_m @ sl.expm(m.T * s), 0, t,
                                     epsabs=0, epsrel=1e-13)[0] * d[None, :]
    k = spectral.horizon_doublings(a, t)
    g, s, phi = spectral.horizon_gramians(a, q, t, doublings=k)
    g_off, s_off, _ = spectral.horizon_gramians(a, q, t, doublings=40, balance=False)
    np.testing.assert_allclose(g, g_ref, rtol=1e-10, atol=1e-12 * np.abs(g_ref).max())
    np.testing.assert_allclose(g, g_off, rtol=1e-10, atol=1e-12 * np.abs(g_ref).max())
    np.testing.assert_allclose(s, s_off, rtol=1e-10, atol=1e-12 * np.abs(s_off).max())
    np.testing.assert_allclose(phi, sl.expm(a * t), rtol=1e-10, atol=1e-12 * np.abs(phi).max())
    assert k < spectral.horizon_doublings(a, t, balance=False) - 15


def test_horizon_doublings_by_hand():
    """A = diag(−1, −100) has no off-diagonal entries to balance: ‖A‖₁ T/2^k ≤ 0.05 for T = 1
    first at k = 11 (100/2048 = 0.049; 100/1024 = 0.098)."""
    a = np.diag([-1.0, -100.0])
    assert spectral.horizon_doublings(a, 1.0) == 11
    assert float(spectral.series_norm(a, 1.0, 11)) == pytest.approx(100 / 2048, rel=1e-15)
    assert float(spectral.series_norm(a, 1.0, 10)) > spectral.SERIES_BOUND
    assert spectral.horizon_doublings(np.zeros((2, 2)), 1.0) == 0


def test_horizon_tends_to_stationary():
    """For a stable A, G(T) → P as T → ∞ (here e^{−T} below round-off)."""
    a, q = _stable(4, 2)
    g, _, _ = spectral.horizon_gramians(a, q, 80.0)
    np.testing.assert_allclose(g, sl.solve_continuous_lyapunov(a, -q), rtol=1e-10)


def test_horizon_initial_state_mean_square():
    """The mean part of the time-averaged second moment, (1/T)∫₀ᵀ (C e^{At} z₀)² dt, against
    quadrature (no noise: intensity 0)."""
    a, _ = _stable(3, 3)
    ss = spectral.StateSpace(A=a, B=np.ones((3, 1)), C=np.array([[1.0, -2.0, 0.5]]),
                             D=np.zeros((1, 1)), state_names=("a", "b", "c"),
                             input_names=("w",), output_names=("y",))
    z0, t = np.array([0.3, -0.1, 0.2]), 4.0
    cov = spectral.horizon_covariance(ss, 0.0, t, initial_state=z0)
    ref = si.quad(lambda s: float(ss.C[0] @ sl.expm(a * s) @ z0) ** 2, 0, t,
                  epsabs=0, epsrel=1e-13)[0] / t
    np.testing.assert_allclose(cov.output[0, 0], ref, rtol=1e-11)
    end = spectral.horizon_covariance(ss, 0.0, t, initial_state=z0, average=False)
    np.testing.assert_allclose(end.output[0, 0], float(ss.C[0] @ sl.expm(a * t) @ z0) ** 2,
                               rtol=1e-11)


# -- derivatives against central differences ---------------------------------------------------

def _central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("method", ["eig", "kronecker"])
def test_lyapunov_derivatives_central_differences(method):
    """d/dε of a weighted sum of P(A + ε E, Q + ε F) in forward and reverse mode against a
    central difference (step 1e-5: truncation ~1e-10 relative)."""
    a, q = _stable(5, 4)
    rng = np.random.default_rng(5)
    e, f = rng.standard_normal((5, 5)), rng.standard_normal((5, 5))
    f = f + f.T
    wgt = rng.standard_normal((5, 5))

    def fn(eps):
        return jnp.sum(wgt * spectral.solve_lyapunov(a + eps * e, q + eps * f, method=method))

    fd = _central(lambda x: float(fn(x)), 0.0, 1e-5)
    np.testing.assert_allclose(jax.grad(fn)(0.0), fd, rtol=1e-7)
    np.testing.assert_allclose(jax.jacfwd(fn)(0.0), fd, rtol=1e-7)


def test_sdof_rms_gradient_central_differences():
    """d σ_x / d(k, c) through the derivation (jacfwd of the model), the implicit Lyapunov
    rule, stationary and over a finite horizon, against central differences and the closed
    form σ_x = √(W/(2kc))."""

    def rms(p, horizon):
        ss = sdof_state_space({"m": SDOF["m"], "k": p[0], "c": p[1]})
        if horizon is None:
            return spectral.stationary_covariance(ss, 1.0).rms[0]
        return spectral.horizon_covariance(ss, 1.0, horizon).rms[0]

    p0 = jnp.array([SDOF["k"], SDOF["c"]])
    exact = -0.5 * np.sqrt(1.0 / (2 * p0[0] * p0[1])) / np.asarray(p0)
    for horizon in (None, 3.0):
        grad = np.asarray(jax.grad(rms)(p0, horizon))
        for i, h in enumerate((1e-2, 1e-5)):
            step = np.zeros(2)
            step[i] = h
            fd = (float(rms(p0 + step, horizon)) - float(rms(p0 - step, horizon))) / (2 * h)
            np.testing.assert_allclose(grad[i], fd, rtol=1e-6)
        if horizon is None:
            np.testing.assert_allclose(grad, exact, rtol=1e-10)


# -- derivation of (A, B, C, D) -----------------------------------------------------------------

def test_quarter_car_state_space_by_hand():
    """The integrated method's road input (through ξ = ∫ q in V̄, eq 62) gives the matrices of
    Newton's law; the rate input does not enter."""
    ss = quarter_state_space(20.0)
    a, bq, c, d = quarter_by_hand()
    np.testing.assert_allclose(ss.A, a, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ss.B[:, 0], bq, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ss.C, c, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ss.D[:, 0], d, rtol=1e-12, atol=1e-9)
    assert np.all(np.asarray(ss.B[:, 1:]) == 0) and np.all(np.asarray(ss.D[:, 1:]) == 0)
    assert ss.state_names == ("z_b", "z_w", "d(z_b)/dt", "d(z_w)/dt")


def test_road_filter_variance_and_psd():
    """The filter's stationary variance is the time-domain road's (stationary_variance), and
    its one-sided PSD per Hz at f ≫ f0 is the ISO 8608 target G_q(n0)(n/n0)⁻²/v."""
    speed, gq = 20.0, shimmy.road_class_gq("B")
    for independent in (True, False):
        road = shimmy_spectral.iso8608_filter(speed, gq, independent=independent)
        cov = spectral.stationary_covariance(road)
        np.testing.assert_allclose(cov.output[0, 0], shimmy.stationary_variance(gq, 0.1, 0.011),
                                   rtol=1e-12)
        np.testing.assert_allclose(cov.output[0, 1], cov.output[0, 0] if not independent
                                   else 0.0, atol=1e-20)
    f = np.array([5.0, 20.0])  # Hz; f0 = n00 v = 0.22 Hz
    road = shimmy_spectral.iso8608_filter(speed, gq)
    # One-sided per Hz: 2 · 2π · (two-sided per rad/s, white W/(2π) with W = 1).
    psd = np.asarray(spectral.output_psd(road, 2 * np.pi * f, 1 / (2 * np.pi)))[:, 0] * 4 * np.pi
    target = np.asarray(shimmy.iso8608_psd(f / speed, "B")) / speed
    np.testing.assert_allclose(psd, target, rtol=(0.011 * speed / 5.0) ** 2 * 1.01)


# -- status where no stationary response exists --------------------------------------------------

def test_status_unstable_and_marginal():
    a, q = _stable(3, 6)
    b = np.linalg.cholesky(q + 1e-9 * np.eye(3))
    base = dict(B=b, C=np.eye(3), D=np.zeros((3, 3)), state_names=("a", "b", "c"),
                input_names=("w1", "w2", "w3"), output_names=("a", "b", "c"))
    unstable = spectral.StateSpace(A=a + 2.0 * np.eye(3), **base)
    marginal = spectral.StateSpace(A=np.diag([0.0, -1.0, -2.0]), **base)
    for ss, code in ((unstable, spectral.SpectralStatus.UNSTABLE),
                     (marginal, spectral.SpectralStatus.MARGINAL),
                     (spectral.StateSpace(A=a, **base), spectral.SpectralStatus.STABLE)):
        cov = spectral.stationary_covariance(ss)
        assert int(cov.status) == code
        assert np.all(np.isnan(cov.rms)) == (code != spectral.SpectralStatus.STABLE)
        # The finite horizon exists either way.
        assert np.all(np.isfinite(spectral.horizon_covariance(ss, 1.0, 2.0).rms))


def test_white_feedthrough_has_infinite_variance():
    ss = spectral.StateSpace(A=-np.eye(1), B=np.ones((1, 1)), C=np.ones((2, 1)),
                             D=np.array([[0.0], [1.0]]), state_names=("z",),
                             input_names=("w",), output_names=("y", "y + w"))
    rms = np.asarray(spectral.stationary_covariance(ss).rms)
    assert np.isfinite(rms[0]) and np.isinf(rms[1])


# -- bad input ----------------------------------------------------------------------------------

@pytest.mark.bad_input
def test_bad_nonsquare_a():
    with pytest.raises(ValueError, match="a must be a square matrix"):
        spectral.solve_lyapunov(np.ones((3, 2)), np.eye(3))


@pytest.mark.bad_input
def test_bad_q_size():
    with pytest.raises(ValueError, match="q must have the size of a"):
        spectral.solve_lyapunov(-np.eye(3), np.eye(2))


@pytest.mark.bad_input
def test_bad_state_space_shapes():
    with pytest.raises(ValueError, match="B must have 2 rows"):
        spectral.StateSpace(A=-np.eye(2), B=np.ones((3, 1)), C=np.ones((1, 2)),
                            D=np.zeros((1, 1)), state_names=("a", "b"), input_names=("u",),
                            output_names=("y",))


@pytest.mark.bad_input
def test_bad_negative_frequency():
    with pytest.raises(ValueError, match="omega must be finite and >= 0"):
        spectral.frequency_response(sdof_state_space(), [-1.0, 2.0])


@pytest.mark.bad_input
def test_bad_horizon():
    with pytest.raises(ValueError, match="horizon must be finite and > 0"):
        spectral.horizon_gramians(-np.eye(2), np.eye(2), 0.0)


@pytest.mark.bad_input
def test_bad_asymmetric_intensity():
    with pytest.raises(ValueError, match="q must be symmetric"):
        spectral.horizon_gramians(-np.eye(2), np.array([[1.0, 0.5], [0.0, 1.0]]), 1.0)
    with pytest.raises(ValueError, match="q0 must be symmetric"):
        spectral.horizon_gramians(-np.eye(2), np.eye(2), 1.0, q0=np.triu(np.ones((2, 2))))


@pytest.mark.bad_input
def test_bad_method():
    with pytest.raises(ValueError, match="method must be one of"):
        spectral.solve_lyapunov(-np.eye(2), np.eye(2), method="bartels")


@pytest.mark.bad_input
def test_bad_input_psd_shape():
    with pytest.raises(ValueError, match="input_psd of shape"):
        spectral.output_psd(sdof_state_space(), [1.0], np.ones(3))


@pytest.mark.bad_input
def test_bad_series_names():
    with pytest.raises(ValueError, match="shaping outputs"):
        spectral.series(sdof_state_space(), shimmy_spectral.iso8608_filter(20.0, 64e-6))


# -- against memjax's own time simulation (slow tier) ------------------------------------------

@pytest.mark.slow
def test_quarter_car_monte_carlo_agrees_and_error_shrinks():
    """256 road seeds of the quarter car (memjax.simulate_batch over shimmy.random_road, from
    rest) against the exact 5-s value of each output's time-averaged ``y²``.

    - Agreement within the sampling error, for nested N: the mean of the first N = 8, 16, ...,
      256 seeds lies within ``t · SE_N`` of the exact value, ``SE_N`` its standard error from
      the same N seeds and ``t`` the two-sided 1e-3 quantile of Student's t with N − 1 degrees
      of freedom (3.3 at N = 256, 5.4 at N = 8).
    - The error shrinks like 1/√N: over the ``K = 256/N`` disjoint blocks of N seeds
      (N = 1, 2, ..., 32, so K >= 8), the RMS deviation ``e_N`` of the block means from the
      exact value times ``√N/σ`` (σ the spread of one seed's value) lies within the two-sided
      1e-3 χ²_K bounds of a 1/√N law, and the slope of ``log e_N`` against ``log N`` is −½
      within ±0.15. A bias of the time simulation would flatten both.
    """
    from scipy import stats
    from spectral_systems import QUARTER_OUTPUTS, quarter_car, quarter_outputs

    import memjax

    speed, duration, seeds = 20.0, 5.0, 256
    ss = spectral.series(quarter_state_space(speed), shimmy_spectral.iso8608_filter(speed, 64e-6))
    exact = np.asarray(jnp.diagonal(spectral.horizon_covariance(ss, 1.0, duration).output))
    roads = [shimmy.random_road(jax.random.key(s), "B", speed=speed, duration=duration)
             for s in range(seeds)]
    roads = jax.tree.map(lambda *x: jnp.stack(x), *roads)
    system = quarter_car()
    params = jax.tree.map(lambda v: jnp.full((seeds,), v), QUARTER)
    state0 = system.initial_state(jnp.zeros(2), jnp.zeros(2))
    state0 = jax.tree.map(lambda v: jnp.broadcast_to(v, (seeds,) + v.shape), state0)
    outputs = quarter_outputs(system)
    ts = jnp.linspace(0.0, duration, int(duration / 1e-3) + 1)
    sol = memjax.simulate_batch(system, state0, (params, roads), t1=duration,
                                steps=int(duration / 1e-3) * 2, ts=ts,
                                save_fn=lambda t, s, a: outputs(t, s, a) ** 2,
                                reduction=memjax.Mean())
    ms = np.asarray(sol.saved)  # (seeds, outputs): time-mean of y² per run
    assert ms.shape == (seeds, len(QUARTER_OUTPUTS))
    alpha = 1e-3
    for n in 2 ** np.arange(3, 9):  # nested: the first n seeds
        first = ms[:n]
        z = np.abs(first.mean(axis=0) - exact) / (first.std(axis=0, ddof=1) / np.sqrt(n))
        print(f"N={n:3d} |mean - exact|/SE:", np.round(z, 2))
        assert np.all(z < stats.t.ppf(1 - alpha / 2, n - 1)), (n, z)
    sigma = ms.std(axis=0, ddof=1)
    sizes = 2 ** np.arange(0, 6)
    for j, name in enumerate(QUARTER_OUTPUTS):
        err = []
        for n in sizes:
            k = seeds // n
            e = np.sqrt(np.mean((ms[:, j].reshape(k, n).mean(axis=1) - exact[j]) ** 2))
            ratio2 = (e * np.sqrt(n) / sigma[j]) ** 2
            lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], k) / k
            assert lo < ratio2 < hi, (name, n, ratio2, lo, hi)
            err.append(e)
        slope = np.polyfit(np.log(sizes), np.log(err), 1)[0]
        print(f"{name}: exact {exact[j]:.4g}, mean {ms[:, j].mean():.4g}, sigma/exact "
              f"{sigma[j] / exact[j]:.3f}, e_N/exact {np.round(np.array(err) / exact[j], 4)}, "
              f"slope {slope:.3f}")
        assert -0.65 < slope < -0.35, (name, slope, err)


@pytest.mark.bad_input
@pytest.mark.parametrize("kwargs, needle", [
    (dict(conditions={"seed": [0, 1]}), "unknown conditions"),
    (dict(conditions={"speed": [10.0, 20.0]}, weights=[1.0]), "weights must have shape"),
    (dict(conditions={"speed": 20.0}, horizon=-1.0), "horizon must be None"),
    (dict(conditions={"speed": 20.0}, indicator="BX"), "indicator must be one of"),
    (dict(conditions={"speed": 20.0}, doublings=-1), "doublings must be None or an integer"),
])
def test_bad_spectral_objective(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        shimmy_spectral.spectral_ride_objective(**kwargs)
