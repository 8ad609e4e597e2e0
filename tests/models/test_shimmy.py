"""The shimmy model of paper Section 6 against equations written out by hand.

The reference is the force-level system (67)-(73) plus the two massless-node equations, typed in
NumPy from the paper (with this package's readings of its misprints: eq 66's caster signs, g in
eq 73), never derived with autodiff. It is a linear system ``M a = f`` in the accelerations.
memjax derives the same accelerations from L̄ (eqs 63-66) and, for the classical method, from
``T* = … + ½ B(x) ẋ²``.

Node i (the massless point between mem-inerter i and damper c4), derived by hand: the
mem-inerter force ``F_Mi = B(x_i) ẍ_i + κ Ḃ(x_i) ẋ_i`` (κ = 1 integrated, eq 24; κ = ½
classical, eq 28), ``x_i = r z_wi − z_si``, passes through the node into the damper,
``−F_Mi + c4 (ż_si − ż_b ∓ L_f θ̇_r) = 0``; the wheel equations (70)-(71) receive ``r F_Mi``.
"""

import logging

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import memjax
from memjax import Status
from memjax.elements import FluidMemInerter
from memjax.models.shimmy import (
    INDICATORS,
    STROKE_CONSTRAINTS,
    TABLE4,
    TABLE5,
    TABLE5_CASES,
    ShimmyParams,
    classical_system,
    compare,
    indicator_values,
    integrated_system,
    liftoff_fraction,
    peak_stroke,
    pulse_road,
    random_road,
    relative_error,
    simulate_shimmy,
    strokes,
    time_series,
)

# Table 3 and the text of Section 6, written out again (SI units).
J1, J3, MW, A, B = 8.0, 3.0, 45.0, 1.22, 1.473
LF, K1, K2, K3, K4, KT = 0.37, 2240e3, 2240e3, 60e3, 22e3, 192e3
C1, C2, C3, C4, CE = 630.0, 630.0, 100.0, 4500.0, 44.0
GAMMA, R, LA, LB, LC, LD, LE, LG, E = 0.06, 0.4, 0.125, 0.1, 0.612, 0.2, 0.14, 0.55, 0.07
SIGMA, AM, G, JBR = 0.65, 0.2, 9.81, 250.0
RLEV = LE / (LC - LD)
B0 = np.pi * 760 * (0.05**2 - 0.02**2) ** 2 * np.sqrt(0.014**2 + (np.pi * 0.05) ** 2) / (
    8 * 0.014 * 0.006**2)  # eq 57
W = 0.1


def fy_hand(alpha, fz):
    """Pacejka '89 (eqs 74-75, D = p_D1 F_z² + p_D2 F_z), opposing the slip, F_z > 0."""
    fz, a = fz / 1000.0, np.rad2deg(alpha)
    c, d, e = 1.65, -34.0 * fz**2 + 1250.0 * fz, -0.021 * fz + 0.7739
    b = 3036.0 * np.sin(2 * np.arctan(fz / 12.8)) / (c * d)
    return -d * np.sin(c * np.arctan(b * (1 - e) * a + e * np.arctan(b * a)))


def pulse_hand(t, amp=0.08, length=5.0, v=10.0):
    return 0.5 * amp * (1 - np.cos(2 * np.pi * v * t / length)) if 0 <= t <= length / v else 0.0


def hand_accelerations(t, x, v, alpha, mb, kappa, caster_sign=1.0, reciprocal=False,
                       roll_g=G):
    """Solve eqs (67)-(73) + node equations for the nine accelerations (see module docstring)."""
    th1, th2, th3, zb, zw1, zw2, zs1, zs2, thr = x
    dth1, dth2, dth3, dzb, dzw1, dzw2, dzs1, dzs2, dthr = v
    q1 = q2 = pulse_hand(t)
    ff0 = 0.5 * A / (A + B) * (mb + 4 * MW) * G  # eq 77 as printed
    fy1 = fy_hand(alpha[0], ff0 - KT * (zw1 - q1))
    fy2 = fy_hand(alpha[1], ff0 - KT * (zw2 - q2))
    x1, x2 = RLEV * zw1 - zs1, RLEV * zw2 - zs2
    dx1, dx2 = RLEV * dzw1 - dzs1, RLEV * dzw2 - dzs2
    b1, b2 = 0.5 * B0 * (W - 2 * x1), 0.5 * B0 * (W - 2 * x2)  # eq 53
    # velocity-dependent part of the mem-inerter force, κ Ḃ ẋ with Ḃ = dB/dx ẋ = −b0 ẋ
    g1, g2 = kappa * (-B0 * dx1) * dx1, kappa * (-B0 * dx2) * dx2
    s = caster_sign * KT * LD * GAMMA
    damp1 = C4 * (dzs1 - dzb - LF * dthr)
    damp2 = C4 * (dzs2 - dzb + LF * dthr)
    spr1 = K4 * (RLEV * zw1 - zb - LF * thr)
    spr2 = K4 * (RLEV * zw2 - zb + LF * thr)
    tq1 = -s * (zw1 - q1) if reciprocal else 0.0
    tq2 = s * (zw2 - q2) if reciprocal else 0.0

    m = np.zeros((9, 9))
    f = np.zeros(9)
    # (67), (68): J1 θ̈ + (ce + c la²) θ̇ + k la² θ − c la lb θ̇3 − k la lb θ3 + F_Y (Rγ + e) = Q
    m[0, 0] = m[1, 1] = J1
    f[0] = -((CE + C1 * LA**2) * dth1 + K1 * LA**2 * th1 - C1 * LA * LB * dth3
             - K1 * LA * LB * th3 + fy1 * (R * GAMMA + E)) + tq1
    f[1] = -((CE + C2 * LA**2) * dth2 + K2 * LA**2 * th2 - C2 * LA * LB * dth3
             - K2 * LA * LB * th3 + fy2 * (R * GAMMA + E)) + tq2
    # (69)
    m[2, 2] = J3
    f[2] = -((C1 * LB**2 + C2 * LB**2 + C3) * dth3 + (K1 * LB**2 + K2 * LB**2 + K3) * th3
             - C1 * LA * LB * dth1 - C2 * LA * LB * dth2 - K1 * LA * LB * th1
             - K2 * LA * LB * th2)
    # (72)
    m[3, 3] = mb
    f[3] = damp1 + damp2 + spr1 + spr2
    # (70), (71): m_w z̈_w + r (B ẍ + κ Ḃ ẋ) + k_t (z_w − q) + k4 r (…) = Q_zw,
    # Q_zw1 = −s θ1, Q_zw2 = +s θ2 (eq 66 for caster_sign = +1)
    m[4, 4], m[4, 6] = MW + RLEV**2 * b1, -RLEV * b1
    f[4] = -(RLEV * g1 + KT * (zw1 - q1) + RLEV * spr1) - s * th1
    m[5, 5], m[5, 7] = MW + RLEV**2 * b2, -RLEV * b2
    f[5] = -(RLEV * g2 + KT * (zw2 - q2) + RLEV * spr2) + s * th2
    # nodes: −(B ẍ + κ Ḃ ẋ) + c4 (ż_s − ż_b ∓ L_f θ̇_r) = 0
    m[6, 4], m[6, 6] = -RLEV * b1, b1
    f[6] = g1 - damp1
    m[7, 5], m[7, 7] = -RLEV * b2, b2
    f[7] = g2 - damp2
    # (73) with the gravity moment −m_b g l_g θ_r (eq 64)
    m[8, 8] = mb * LG**2 + JBR
    f[8] = LF * damp1 - LF * damp2 + LF * spr1 - LF * spr2 + mb * roll_g * LG * thr
    return np.linalg.solve(m, f)


def random_states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        t = rng.uniform(0.02, 0.48)  # inside the pulse
        q = pulse_hand(t)
        x = np.concatenate([rng.normal(0, 0.02, 3), rng.normal(0, 0.02, 1), [0.0, 0.0, 0.0, 0.0],
                            rng.normal(0, 0.01, 1)])
        # wheels within ±6 mm of the road (tire loaded: F_z > 0.6 kN), strokes in the usable
        # range, of both signs
        x[4:6] = q + rng.uniform(-0.006, 0.006, 2)
        x[6:8] = RLEV * x[4:6] - rng.uniform(-0.04, 0.045, 2)
        v = np.concatenate([rng.normal(0, 0.5, 3), rng.normal(0, 0.3, 6)])
        yield t, x, v, rng.normal(0, 0.02, 2), rng.normal(0, 0.01, 9)


@pytest.fixture(scope="module")
def jitted_accelerations():
    return {name: eqx.filter_jit(system.accelerations)
            for name, system in (("integrated", integrated_system()),
                                 ("classical", classical_system()))}


VARIANTS = [
    dict(load="none"),
    dict(load="full", caster_sign=-1.0),
    dict(load="half", reciprocal_caster_torque=True),
    dict(load="none", roll_gravity_as_printed=True),
]


@pytest.mark.parametrize("variant", VARIANTS, ids=["default", "eqs70-71-sign", "reciprocal",
                                                    "eq73-printed"])
@pytest.mark.parametrize("method", ["integrated", "classical"])
def test_accelerations_equal_hand_equations(jitted_accelerations, method, variant):
    """memjax's ẍ from L̄ (or L) equal the hand equations to 1e-10 relative at random states
    inside the pulse (both are exact; the residual is rounding in two different 9×9 solves,
    observed ~1e-14)."""
    variant = dict(variant)
    load = variant.pop("load")
    params = ShimmyParams.for_load(load, **variant)
    road = pulse_road(params)
    system = integrated_system() if method == "integrated" else classical_system()
    kappa = 1.0 if method == "integrated" else 0.5
    for t, x, v, alpha, zeta in random_states(6, seed=hash(str(variant)) % 1000):
        state = system.initial_state(x, v, alpha, zeta0=zeta if method == "integrated" else None)
        got = np.asarray(jitted_accelerations[method](jnp.asarray(t), state, (params, road)))
        ref = hand_accelerations(
            t, x, v, alpha, float(params.m_b), kappa,
            caster_sign=float(params.caster_sign),
            reciprocal=params.reciprocal_caster_torque,
            roll_g=1.0 if params.roll_gravity_as_printed else G)
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))


def test_methods_differ_by_half_bdot_term(jitted_accelerations):
    """The two methods differ exactly by ½ Ḃ ẋ (eqs 24 vs 28): equal at zero stroke rate."""
    params = ShimmyParams()
    road = pulse_road(params)
    t, x, v, alpha, zeta = next(random_states(1, seed=3))
    v[6:8] = RLEV * v[4:6]  # ẋ_i = 0
    a = [np.asarray(jitted_accelerations[m](jnp.asarray(t), s.initial_state(x, v, alpha),
                                            (params, road)))
         for m, s in (("integrated", integrated_system()), ("classical", classical_system()))]
    np.testing.assert_allclose(a[0], a[1], rtol=1e-12, atol=1e-12 * np.max(np.abs(a[0])))
    v[6] += 0.3
    a = [np.asarray(jitted_accelerations[m](jnp.asarray(t), s.initial_state(x, v, alpha),
                                            (params, road)))
         for m, s in (("integrated", integrated_system()), ("classical", classical_system()))]
    assert np.max(np.abs(a[0] - a[1])) > 1e-3


def test_caster_sign_default_is_eq66(jitted_accelerations):
    """From rest on a flat road with θ1 = θ2 = θ0 only: the wheel/node block gives
    z̈_w = Q_zw / m_w exactly, so z̈_w1 = −k_t l_d γ θ0/m_w (eq 66) by default and the
    opposite with caster_sign = −1 (eqs 70-71)."""
    theta0 = 0.01
    x = np.zeros(9)
    x[:2] = theta0
    expected = KT * LD * GAMMA * theta0 / MW
    for sign in (1.0, -1.0):
        params = ShimmyParams(caster_sign=sign)
        road = pulse_road(params, delay=10.0)  # flat until t = 10 s
        state = integrated_system().initial_state(x, np.zeros(9), np.zeros(2))
        a = np.asarray(jitted_accelerations["integrated"](jnp.asarray(0.0), state,
                                                          (params, road)))
        np.testing.assert_allclose(a[4:6], [-sign * expected, sign * expected], rtol=1e-12)


# -- simulations: one compiled program per method, shared through fixed shapes ------------
T_SHORT = 1.0
TS_SHORT = jnp.linspace(0.0, T_SHORT, 501)


@pytest.fixture(scope="module")
def pulse_runs():
    """Short pulse runs (1 s: the pulse lasts 0.5 s) of both methods, default parameters."""
    params = ShimmyParams()
    road = pulse_road(params)
    return params, road, {m: simulate_shimmy(params, road, method=m, t1=T_SHORT, ts=TS_SHORT)
                          for m in ("integrated", "classical")}


def test_symmetric_pulse_without_shimmy_keeps_theta_zero(pulse_runs):
    """Identical pulse left and right, zero initial shimmy: θ1 = θ2 = θ3 = 0 and θ_r = 0 for
    all t (nothing drives θ: F_Y(α = 0) = 0, and eq 66 couples θ into z_w only; the roll
    moments of two identical sides cancel), and left/right responses are identical. Holds for
    either caster sign."""
    params0, road, _ = pulse_runs
    for sign in (1.0, -1.0):
        params = ShimmyParams(theta1_0=0.0, theta2_0=0.0, caster_sign=sign)
        for method in ("integrated", "classical"):
            sol = simulate_shimmy(params, road, method=method, t1=T_SHORT, ts=TS_SHORT)
            assert sol.message() == "success"
            x = np.asarray(sol.state.x)
            assert np.max(np.abs(x[:, :3])) == 0.0
            assert np.max(np.abs(x[:, 8])) < 1e-15
            np.testing.assert_allclose(x[:, 4], x[:, 5], rtol=0, atol=1e-13)
            assert np.ptp(x[:, 4]) > 0.05  # the wheels did ride over the 8 cm bump


def test_pulse_runs_and_indicators(pulse_runs):
    """Both runs succeed; the indicators are finite, the methods differ, the errors are the
    relative differences, and the default initial shimmy decays."""
    params, road, sols = pulse_runs
    for sol in sols.values():
        assert sol.message() == "success"
    table = compare(sols["integrated"], sols["classical"], params, road, "ptp")
    assert tuple(table) == INDICATORS
    for name, (vi, vc, err) in table.items():
        assert np.isfinite(float(vi)) and np.isfinite(float(vc)) and float(vi) > 0
        np.testing.assert_allclose(float(err), abs(float(vc) - float(vi)) / float(vi),
                                   rtol=1e-14)
    assert float(table["BA"][2]) > 1e-4  # the ½Ḃẋ term matters
    series = time_series(sols["integrated"], params, road)
    th = np.asarray(series["theta1"])
    assert abs(th[0] - 0.02) < 1e-15 and np.max(np.abs(th[-50:])) < 0.02
    # DTL = −k_t (z_w − q) in kN
    x = np.asarray(sols["integrated"].state.x)
    q = np.array([pulse_hand(t) for t in np.asarray(TS_SHORT)])
    np.testing.assert_allclose(np.asarray(series["DTL_L"]), -KT * (x[:, 4] - q) / 1000, rtol=1e-12,
                               atol=1e-12)
    stroke = np.asarray(peak_stroke(sols["integrated"], params))
    assert np.all(stroke < W / 2)
    assert np.all(np.asarray(liftoff_fraction(sols["integrated"], params, road)) == 0.0)


def test_stroke_limit_and_per_member_status():
    """A device with a narrower piston (w = 0.06 m, domain |x| < 0.03 m < the ~0.04 m the pulse
    needs) stops the run with the stroke constraint named; under vmap only that member fails,
    the other finishes; states after the stop are NaN."""
    p_ok = ShimmyParams()
    p_bad = ShimmyParams(meminerter=FluidMemInerter(w=0.06))
    batch = jax.tree.map(lambda a, b: jnp.stack([a, b]), p_ok, p_bad)
    road = pulse_road(p_ok)

    def run(p):
        return simulate_shimmy(p, road, t1=T_SHORT, ts=TS_SHORT)

    sols = jax.vmap(run)(batch)
    status = np.asarray(sols.status)
    assert status[0] == Status.SUCCESS
    assert status[1] in (Status.FIRST_CONSTRAINT, Status.FIRST_CONSTRAINT + 1)
    message = sols.message()[1]
    assert message.startswith("constraint violated: meminerter stroke")
    assert message.split(": ", 1)[1] in STROKE_CONSTRAINTS
    t_final = float(sols.t_final[1])
    assert t_final < T_SHORT
    x = np.asarray(sols.state.x[1])
    ts = np.asarray(TS_SHORT)
    assert np.all(np.isnan(x[ts > t_final])) and np.all(np.isfinite(x[ts <= t_final]))
    # the last saved stroke is close to one end of the domain −0.03 < x < 0.03 m (with the
    # domain checked on both sides, the pulse reaches the lower end, −w/2, first)
    last = np.asarray(strokes(p_bad, x[ts <= t_final][-1]))
    assert 0.025 < np.max(np.abs(last)) < 0.03


@pytest.fixture(scope="module")
def rough_run():
    """Class C at 30 m/s, 1.5 s, integrated method (constant step on the road grid)."""
    params = ShimmyParams(v=30.0)
    road = random_road(jax.random.key(0), "C", params=params, duration=1.5)
    sol = simulate_shimmy(params, road)
    return params, road, sol


def test_liftoff_run_finite(rough_run):
    """On a rough road the wheels lift off (F_z ≤ 0): the run stays finite, the lift-off
    fraction is in [0, 1] and agrees with a direct count; the lateral force is zero there."""
    params, road, sol = rough_run
    assert int(sol.num_steps) <= int(np.ceil(1.5 / 5e-4)) + 2  # constant step, no rejections
    valid = np.asarray(sol.valid)
    assert np.all(np.isfinite(np.asarray(sol.state.x)[valid]))
    assert np.all(np.isfinite(np.asarray(sol.accelerations)[valid]))
    frac = np.asarray(liftoff_fraction(sol, params, road))
    assert np.all((frac >= 0) & (frac <= 1))
    fz = (0.5 * A / (A + B) * (600 + 4 * MW) * G
          - KT * (np.asarray(sol.state.x)[:, 4:6] - np.asarray(jax.vmap(road.profile)(sol.ts))))
    lifted = (fz <= 0) & valid[:, None]
    np.testing.assert_allclose(frac, lifted.sum(0) / valid.sum(), rtol=1e-14)
    assert lifted.any(), "class C at 30 m/s is expected to lift the wheels off"
    assert np.all(frac > 0)
    values = indicator_values(sol, params, road, "rms")
    assert all(np.isfinite(float(v)) for v in values.values())


def test_second_call_does_not_recompile(pulse_runs, rough_run):
    """New parameter values and a new road of the same shapes reuse the compiled programs."""
    params, road, _ = pulse_runs
    with jax.log_compiles():
        records = []
        handler = logging.Handler()
        handler.emit = records.append
        logger = logging.getLogger("jax")
        logger.addHandler(handler)
        try:
            p2 = ShimmyParams.for_load("full", k4=25e3, pulse_length=2.5)
            simulate_shimmy(p2, pulse_road(p2), t1=T_SHORT, ts=TS_SHORT).status.block_until_ready()
            rp, rroad, _ = rough_run
            road2 = random_road(jax.random.key(9), "B", params=rp, duration=1.5)
            simulate_shimmy(rp, road2).status.block_until_ready()
            # positive control: a new program is seen by this logger
            jax.jit(lambda a: a + 1.0)(jnp.ones(3)).block_until_ready()
        finally:
            logger.removeHandler(handler)
    compiled = [r.getMessage() for r in records if r.getMessage().startswith("Compiling")]
    assert any("<lambda>" in m for m in compiled)
    assert [m for m in compiled if "_simulate" in m] == []


def test_relative_error_and_paper_tables():
    """The error definition reproduces the printed errors from the printed values (within the
    rounding of the 2-4 printed digits), and all four cases of Table 5 are there."""
    assert set(TABLE5) == {1, 2, 3, 4} and TABLE5_CASES[4]["load"] == "full"
    for table in (TABLE4, TABLE5):
        for rows in table.values():
            assert tuple(rows) == INDICATORS
            for vi, vc, err in rows.values():
                # values printed to 4 decimals: ±5e-5 each moves the ratio by at most this
                bound = 5e-5 * (1 + vc / vi) / vi + 5e-5  # + the rounding of the printed error
                assert abs(float(relative_error(vc, vi)) - err) <= bound
    assert float(relative_error(11.7546, 9.4783)) == pytest.approx(0.2401, abs=1e-4)
    assert memjax.models.shimmy.SPRUNG_MASS == {"none": 600.0, "half": 780.0, "full": 960.0}


def test_relative_error_of_numbers_on_the_host_matches_jax():
    """Python and NumPy numbers are compared on the host (no JAX array, so no program
    compiled), to the same value as JAX arrays (IEEE division either way), with inf and NaN
    where the integrated value is zero."""
    import numpy as np

    pairs = [(11.7546, 9.4783), (0.3, 0.0), (0.0, 0.0), (-2.5, 4.0)]
    expected = [abs(11.7546 - 9.4783) / 9.4783, np.inf, np.nan, 6.5 / 4.0]
    got = [relative_error(c, i) for c, i in pairs]
    assert not any(isinstance(g, jax.Array) for g in got)
    np.testing.assert_array_equal(np.array(got, float), np.array(expected))
    traced = [relative_error(jnp.asarray(c), jnp.asarray(i)) for c, i in pairs]
    np.testing.assert_array_equal(np.array(got, float), np.array(traced, float))


def test_input_checks():
    """Mismatched speeds and a horizon off the road grid are refused before any compilation."""
    params = ShimmyParams(v=20.0)
    with pytest.raises(ValueError, match="params.v"):
        simulate_shimmy(params, pulse_road(ShimmyParams()))
    road = random_road(jax.random.key(0), "B", params=params, duration=0.1)
    with pytest.raises(ValueError, match="multiple of road.dt"):
        simulate_shimmy(params, road, t1=0.0995)
    with pytest.raises(ValueError, match="road duration"):
        simulate_shimmy(params, road, t1=0.2)
    with pytest.raises(ValueError, match="method"):
        simulate_shimmy(params, road, method="newton")


@pytest.mark.slow
def test_gradient_through_a_run():
    """d RMS(SWS_L)/d k4 over a 0.5 s pulse run on fixed steps (diffrax.StepTo) equals a
    central finite difference to 1e-6 relative (the FD's truncation error at h = 1 N/m is
    ~1e-9, its rounding ~1e-10)."""
    import diffrax

    ts = jnp.linspace(0.0, 0.5, 251)
    controller = diffrax.StepTo(ts=jnp.linspace(0.0, 0.5, 1001))

    def objective(k4):
        params = ShimmyParams(k4=k4)
        sol = simulate_shimmy(params, pulse_road(ShimmyParams()), t1=0.5, ts=ts,
                              stepsize_controller=controller)
        return indicator_values(sol, params, pulse_road(ShimmyParams()), "rms")["SWS_L"]

    g = float(jax.grad(objective)(22e3))
    h = 1.0
    fd = (float(objective(22e3 + h)) - float(objective(22e3 - h))) / (2 * h)
    np.testing.assert_allclose(g, fd, rtol=1e-6)


@pytest.mark.parametrize("method", ["integrated", "classical"])
def test_stated_mass_pattern_is_the_detected_one(method):
    """MASS_PATTERN, which both systems state instead of detecting, equals the pattern found
    numerically at random states (two parameter sets, both road types), so no entry that can
    be non-zero is taken as zero; the pattern is not the dense one."""
    import dataclasses

    from memjax.models.shimmy import MASS_PATTERN, system_for

    system = system_for(method)
    bare = dataclasses.replace(system, mass_structure=None)
    assert np.array_equal(np.asarray(system.mass_structure.pattern), MASS_PATTERN)
    assert not system.mass_structure.dense
    for params, road in (
            (ShimmyParams(), pulse_road(ShimmyParams())),
            (ShimmyParams.for_load("full", v=30.0),
             random_road(jax.random.key(3), "B", params=ShimmyParams.for_load("full", v=30.0),
                         duration=1.0))):
        detected = bare.with_mass_structure((params, road), seed=7, samples=4)
        assert detected.mass_structure == system.mass_structure
