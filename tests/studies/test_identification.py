"""Identification against the ground truth: laws and geometry fitted to synthetic rig
histories of known devices, their intervals' coverage, out-of-sample prediction, and the
learned element in the shimmy model (Table 4's pulse indicators)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax.elements import FluidMemInerter, SplineMemInerter
from memjax.models.rig import measure
from memjax.studies import identification as idf

#: A short programme: the training records, 2 s each. (Every fit compiles a Levenberg-
#: Marquardt loop around forward-mode derivatives of the simulation, tens of seconds, so the
#: fits are in the slow tier; the default tier checks the input validation.)
SMALL = idf.Programme(idf.TRAINING_RECORDS, duration=2.0, samples=81, steps=400)
TRUE = FluidMemInerter()


@pytest.fixture(scope="module")
def small_clean():
    return SMALL.simulate(TRUE)


@pytest.mark.slow
def test_small_geometry_fit_at_one_percent_noise(small_clean):
    # The truth is the Table 1 geometry; the fit starts 25 % / 15 % off it.
    measured = measure(small_clean, 0.01, jax.random.key(3))
    fit = idf.fit_geometry(SMALL, measured, start=idf.GEOMETRY_START)
    assert bool(fit.converged)
    est = np.exp(np.asarray(fit.theta))
    truth = np.array([float(TRUE.r_h), float(TRUE.w)])
    se_rel = np.asarray(fit.standard_errors)  # of log values: relative errors
    assert np.all(np.abs(np.log(est / truth)) < 4 * se_rel)  # within 4 standard errors
    assert np.all(se_rel < 0.01)
    # the residual variance estimates the (relative) noise variance
    assert float(fit.sigma2) == pytest.approx(1e-4, rel=0.25)


@pytest.mark.slow
def test_small_law_fit_recovers_the_fluid_law_exactly_without_noise(small_clean):
    # B of the fluid law is linear in x, which the spline represents exactly (no penalty):
    # without noise the fit must return the law to solver tolerance.
    lo, hi = float(jnp.min(small_clean[:, 0])), float(jnp.max(small_clean[:, 0]))
    learned, fit = idf.fit_law(SMALL, small_clean, np.linspace(-0.048, 0.048, 13))
    assert bool(fit.converged)
    errors = idf.law_errors(learned, TRUE, lo, hi)
    assert errors["B"] < 1e-6 and errors["delta"] < 1e-6


@pytest.mark.slow
def test_geometry_spectrum_shows_two_unidentifiable_directions(small_clean):
    # D, P_h and r_h enter the law only through b0 (eq 57): the Gauss-Newton Hessian in
    # log(D, P_h, r_h, w) has rank 2, and its null space is orthogonal to w and to
    # ∇ log b0 = (∂ log b0/∂ log D, ∂ log b0/∂ log P_h, −2, 0).
    J = idf.geometry_jacobian(SMALL, small_clean)
    values, vectors, cond = idf.hessian_spectrum(J)
    assert values[1] / values[-1] < 1e-12 and values[2] / values[-1] > 1e-6
    null = vectors[:, :2]
    assert np.all(np.abs(null[3]) < 1e-8)  # w is not in the null space
    g = jax.grad(lambda th: jnp.log(idf.geometry_device(th, idf.ASKED, TRUE).b0))(
        jnp.log(jnp.array([TRUE.D, TRUE.P_h, TRUE.r_h, TRUE.w])))
    np.testing.assert_allclose(float(g[2]), -2.0, rtol=1e-12)
    assert np.all(np.abs(np.asarray(g) @ null) < 1e-8 * np.linalg.norm(g))
    assert cond > 1e12


@pytest.mark.bad_input
def test_fits_reject_bad_data():
    # validated before anything is simulated or compiled
    small_clean = jnp.zeros(SMALL.shape)
    with pytest.raises(ValueError, match=r"measured must have shape \(records, 2, samples\)"):
        idf.fit_geometry(SMALL, small_clean[:, :, :-1])
    with pytest.raises(ValueError, match="measured must be finite"):
        idf.fit_law(SMALL, small_clean.at[0, 0, 3].set(jnp.nan), np.linspace(-0.048, 0.048, 5))
    with pytest.raises(ValueError, match="knots must be strictly increasing"):
        idf.fit_law(SMALL, small_clean, [-0.04, 0.03, 0.02, 0.04])
    with pytest.raises(ValueError, match="names must be distinct fields"):
        idf.fit_geometry(SMALL, small_clean, names=("r_h", "width"))
    with pytest.raises(ValueError, match="smoothness must be finite and >= 0"):
        idf.fit_law(SMALL, small_clean, np.linspace(-0.048, 0.048, 5), smoothness=-1.0)


@pytest.mark.bad_input
def test_coverage_rejects_bad_noise():
    with pytest.raises(ValueError, match="noise must be finite and > 0"):
        idf.coverage(SMALL, TRUE, -0.01, 50, jax.random.key(0))


# -- slow tier: the full training programme ----------------------------------------------------

@pytest.fixture(scope="module")
def table():
    return {(r["target"], r["noise"]): r for r in idf.recovery_table()}


@pytest.mark.slow
def test_recovery_table_against_ground_truth(table):
    # Thresholds, by noise level: the fluid law is represented exactly by the spline, so its
    # errors come from the noise only; the tanh law's from the spline's resolution (17 knots,
    # h = 8 mm against x_s = 20 mm) as well, which sets its floor at noise 0.
    limits = {("law: fluid", 0.0): 1e-6, ("law: fluid", 0.01): 0.05, ("law: fluid", 0.05): 0.2,
              ("law: tanh", 0.0): 0.05, ("law: tanh", 0.01): 0.05, ("law: tanh", 0.05): 0.1}
    for key, limit in limits.items():
        row = table[key]
        assert row["converged"], key
        assert row["law_B"] < limit and row["law_delta"] < limit, (key, row)
    for noise, limit in ((0.0, 1e-8), (0.01, 0.01), (0.05, 0.05)):
        row = table[("geometry: r_h, w", noise)]
        for name in idf.IDENTIFIABLE:
            assert row[name]["error"] < limit, (noise, name, row[name])
            if noise > 0:
                truth = float(getattr(TRUE, name))
                assert row[name]["low"] - 1e-12 <= truth <= row[name]["high"] + 1e-12


@pytest.mark.slow
def test_learned_laws_predict_another_excitation(table):
    # Out of sample: the validation programme (other frequencies, amplitudes, phases and
    # force offset) predicted by the law learned at 1 % noise, against the true law's
    # noise-free histories: relative RMS error per signal, the worst record.
    fluid, tanh = table[("law: fluid", 0.01)], table[("law: tanh", 0.01)]
    assert fluid["predict_stroke"] < 0.01 and fluid["predict_force"] < 0.01
    assert tanh["predict_stroke"] < 0.03 and tanh["predict_force"] < 0.03


@pytest.mark.slow
def test_geometry_intervals_cover_the_truth():
    # 50 noise realisations at 1 %: the 95 % Gauss-Newton interval must hold the truth in at
    # least 90 % of them, for each parameter.
    result = idf.coverage(idf.Programme(idf.TRAINING_RECORDS), TRUE, 0.01, 50,
                          jax.random.key(7), start=idf.GEOMETRY_START)
    assert result["converged"] == 1.0
    assert np.all(result["covered"] >= 0.9), result["covered"]


@pytest.mark.slow
def test_learned_element_reproduces_table4_pulse_indicators(table):
    # The spline learned at 1 % noise in place of the Table 1 device: every indicator of
    # Table 4 (both methods, all three loads) within 1 % of the true device's.
    from memjax.paper.reproduction import pulse_cases

    learned = table[("law: fluid", 0.01)]["learned"]
    assert isinstance(learned, SplineMemInerter)
    truth = pulse_cases(keep_series=())
    fitted = pulse_cases(keep_series=(), meminerter=learned)
    for load in truth:
        assert fitted[load].ok, fitted[load].message
        for method in ("integrated", "classical"):
            a, b = getattr(fitted[load], method), getattr(truth[load], method)
            for name in a:
                assert abs(a[name] - b[name]) <= 0.01 * abs(b[name]), (load, method, name)
