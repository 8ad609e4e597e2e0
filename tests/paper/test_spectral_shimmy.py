"""The shimmy model in the frequency domain (slow tier: the derivation of the 20-state model
compiles for a minute): its state space against the model's structure, the stationary
covariance against scipy, the exact sizing objective's gradient against central differences,
and a sizing with it."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
import scipy.linalg as sl

from memjax.elements import FluidMemInerter
from memjax.models import shimmy
from memjax.paper import spectral as shimmy_spectral
from memjax.paper import stability as st
from memjax.studies import size_meminerter, spectral

pytestmark = pytest.mark.slow


def test_shimmy_state_space_structure_and_methods():
    """A is the stability study's reduced linearisation; the road enters the wheel rows as
    k_t/m_w-type terms only through q (not its rate), DTL has D = k_t/1000 [kN/m]; both methods
    give the same matrices (the ½ Ḃ ẋ term has no linear part at rest)."""
    p = shimmy.ShimmyParams(v=20.0)
    ss = shimmy_spectral.shimmy_state_space(p)
    np.testing.assert_allclose(ss.A, st.shimmy_linearization(p).matrix, rtol=1e-12, atol=1e-9)
    assert np.all(np.asarray(ss.B[:, 2:]) == 0) and np.all(np.asarray(ss.D[:, 2:]) == 0)
    dtl = ss.output_names.index("DTL_L")
    np.testing.assert_allclose(ss.D[dtl, 0], float(p.k_t) / 1000.0, rtol=1e-12)
    classical = shimmy_spectral.shimmy_state_space(p, "classical")
    for m in ("A", "B", "C", "D"):
        np.testing.assert_allclose(getattr(classical, m), getattr(ss, m), rtol=1e-10,
                                   atol=1e-9)


def test_shimmy_stationary_against_scipy_and_status():
    p = shimmy.ShimmyParams(v=20.0)
    ss = shimmy_spectral.shimmy_road_state_space(p, "B")
    cov = spectral.stationary_covariance(ss)
    ref = sl.solve_continuous_lyapunov(np.asarray(ss.A), -np.asarray(ss.B @ ss.B.T))
    np.testing.assert_allclose(cov.state, ref, rtol=1e-7, atol=1e-9 * np.max(np.abs(ref)))
    above = shimmy_spectral.shimmy_rms(shimmy.ShimmyParams.for_load("full", v=30.0), "B")
    assert int(above.status) == spectral.SpectralStatus.UNSTABLE
    assert np.all(np.isnan(above.rms))


SPEEDS = jnp.array([10.0, 20.0, 10.0, 20.0])
CLASSES = jnp.array([0, 0, 1, 1])
OBJECTIVE = shimmy_spectral.spectral_ride_objective({"load": 0.5, "speed": SPEEDS,
                                              "road_class": CLASSES}, jnp.full(4, 0.25),
                                             horizon=2.0)


def test_spectral_objective_gradient_central_differences():
    device = FluidMemInerter()
    grad = jax.grad(lambda d: OBJECTIVE(d)[0])(device)
    for name, h in (("D", 1e-6), ("P_h", 1e-7), ("r_h", 1e-7)):
        def j(x, name=name):
            changed = eqx.tree_at(lambda m: getattr(m, name), device, jnp.asarray(x))
            return float(OBJECTIVE(changed)[0])

        x0 = float(getattr(device, name))
        fd = (j(x0 + h) - j(x0 - h)) / (2 * h)
        np.testing.assert_allclose(getattr(grad, name), fd, rtol=1e-6)


def test_spectral_sizing_improves_and_reports():
    """size_meminerter on the exact objective (the problem of test_shimmy_sizing.py, without
    the stroke bound: the time-domain optimum there is interior): the objective falls."""
    objective = lambda d, adjoint=None: OBJECTIVE(d)[0]  # noqa: E731
    bounds = {"D": (0.04, 0.07), "P_h": (0.008, 0.03), "r_h": (0.003, 0.008)}
    result = size_meminerter(objective, FluidMemInerter(), optax.adam(0.25), steps=30,
                             bounds=bounds)
    start = float(OBJECTIVE(FluidMemInerter())[0])
    print(f"\nspectral sizing: J {start:.6f} -> {result.objective:.6f} at step {result.step}, "
          f"b0 {float(FluidMemInerter().b0):.1f} -> {float(result.device.b0):.1f} kg/m")
    assert result.objective < 0.9 * start


def test_spectral_objective_against_shimmy_rms_per_condition():
    """Conditions that differ only in G_q share one Gramian pass and are scaled by their G_q
    ratio (here not powers of two): each condition's RMS and stroke against the separate
    horizon_covariance path of shimmy_rms and stroke_rms, one condition at a time."""
    speeds, gqs, weights = [10.0, 10.0, 20.0], [1.0e-5, 3.7e-5, 2.2e-5], [0.2, 0.5, 0.3]
    objective = shimmy_spectral.spectral_ride_objective(
        {"load": 0.5, "speed": jnp.array(speeds), "gq": jnp.array(gqs)}, jnp.array(weights),
        horizon=10.0)
    j, stroke = objective(FluidMemInerter())
    base = shimmy.ShimmyParams().with_load(780.0)
    rms = [float(shimmy_spectral.shimmy_rms(base.with_speed(v), gq=g, horizon=10.0).rms[0])
           for v, g in zip(speeds, gqs)]
    strokes = [float(jnp.max(shimmy_spectral.stroke_rms(base.with_speed(v), gq=g)))
               for v, g in zip(speeds, gqs)]
    np.testing.assert_allclose(float(j), np.dot(weights, rms), rtol=1e-11)
    np.testing.assert_allclose(float(stroke), 3.0 * max(strokes), rtol=1e-11)


def test_spectral_objective_default_doublings_and_guard():
    """The default doublings (18 for 10 s: ‖Ã‖₁ ≤ SERIES_NORM = 1000 /s) give the value and the
    gradient of 24 doublings to round-off; too few doublings for the design stop the call with an
    error instead of a value (Table 1's balanced ‖Ã‖₁ ≈ 448 /s needs 17 for 10 s)."""
    conditions = {"load": 0.5, "speed": SPEEDS, "road_class": CLASSES}
    device = FluidMemInerter()
    fine = shimmy_spectral.spectral_ride_objective(conditions, horizon=10.0, doublings=24)
    default = shimmy_spectral.spectral_ride_objective(conditions, horizon=10.0)
    for a, b in zip(default(device), fine(device)):
        np.testing.assert_allclose(a, b, rtol=1e-13)
    grads = [jax.grad(lambda d, f=f: f(d)[0])(device) for f in (default, fine)]
    for name in ("D", "P_h", "r_h"):
        np.testing.assert_allclose(getattr(grads[0], name), getattr(grads[1], name),
                                   rtol=1e-11)
    few = shimmy_spectral.spectral_ride_objective(conditions, horizon=10.0, doublings=16)
    with pytest.raises(Exception, match="leaves the series' range of 16 doublings"):
        jax.block_until_ready(few(device))
