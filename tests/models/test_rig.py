"""The test rig: its equations against a hand derivation, its measurements, bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax.elements import FluidMemInerter, LinearMemInerter
from memjax.models.rig import (
    DISPLACEMENT_RIG,
    FORCE_RIG,
    MultiSine,
    Rig,
    TanhMemInerter,
    measure,
    simulate_rig,
)


def test_tanh_law_closed_forms():
    law = TanhMemInerter()
    x = jnp.linspace(-0.08, 0.08, 33)
    np.testing.assert_allclose(jax.vmap(jax.grad(law.co_energy))(x), law.delta(x), atol=1e-14)
    np.testing.assert_allclose(jax.vmap(jax.grad(law.delta))(x), law.inertance(x), rtol=1e-12)
    np.testing.assert_allclose(law.displacement(law.delta(x)), x, atol=1e-12)
    assert float(law.inertance(0.0)) == pytest.approx(30.0)


@pytest.mark.parametrize("kind", ["displacement", "force"])
def test_rig_accelerations_match_newton(kind):
    # Hand derivation (Newton, eq 24 for the device): with stroke x, its rate and acceleration,
    # M ÿ = −(B(x) ẍ + B'(x) ẋ² + c ẋ + k x) + F for both variants (F = 0 and x = y − u with
    # the base motion u; or u = 0 and the force F on the mass).
    device, rig = FluidMemInerter(), Rig()
    exc = MultiSine([0.01, 0.004], [0.9, 2.3], [0.3, 1.1])
    t, y, v = 0.37, 0.004, 0.05
    if kind == "displacement":
        system = DISPLACEMENT_RIG
        u, ud, udd = (float(f(t)) for f in (exc.value, jax.grad(exc.value),
                                             jax.grad(jax.grad(exc.value))))
        F = 0.0
    else:
        system, u, ud, udd, F = FORCE_RIG, 0.0, 0.0, 0.0, float(exc.value(t))
    zeta = 0.0012
    x, xd = y - u, v - ud
    state = system.initial_state(x0=[y], v0=[v], zeta0=[zeta])
    a = float(system.accelerations(t, state, (device, rig, exc))[0])
    # d/dt of (B ẋ + M ẏ + c x + k ∫x) = 0 with the force F added:
    B, dB = float(device.inertance(x)), float(jax.grad(device.inertance)(x))
    xdd = a - udd
    lhs = B * xdd + dB * xd**2 + float(rig.mass) * a + float(rig.damping) * xd
    lhs += float(rig.stiffness) * x
    assert lhs == pytest.approx(F, abs=1e-9 * (abs(B * xdd) + abs(float(rig.mass) * a) + 1))


def test_rig_histories_of_a_linear_inerter_match_the_exact_solution():
    # A linear inerter b on the force rig is a mass-spring-damper of mass M + b: compare the
    # stroke with the linear ODE solved by a classical 4th-order Runge-Kutta of 40 000 steps.
    b, rig = 15.0, Rig()
    exc = MultiSine([10.0], [1.3], offset=-2.0)
    h = simulate_rig(LinearMemInerter(b), exc, kind="force", duration=2.0, samples=21,
                     steps=800)
    m, c, k = float(rig.mass) + b, float(rig.damping), float(rig.stiffness)

    def f(t, s):
        force = 10.0 * np.sin(2 * np.pi * 1.3 * t) - 2.0
        return np.array([s[1], (force - c * s[1] - k * s[0]) / m])

    s, dt, ref = np.zeros(2), 2.0 / 40_000, [0.0]
    for i in range(40_000):
        t = i * dt
        k1 = f(t, s)
        k2 = f(t + dt / 2, s + dt / 2 * k1)
        k3 = f(t + dt / 2, s + dt / 2 * k2)
        k4 = f(t + dt, s + dt * k3)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        if (i + 1) % 2000 == 0:
            ref.append(s[0])
    np.testing.assert_allclose(h.stroke, ref, atol=1e-8)
    assert int(h.status) == 0


def test_fluid_run_stops_at_the_end_of_stroke():
    h = simulate_rig(FluidMemInerter(), MultiSine([40.0], [0.5], offset=30.0), kind="force",
                     duration=4.0, samples=41, steps=800)
    assert int(h.status) != 0
    assert bool(jnp.all(jnp.nan_to_num(h.stroke[h.valid]) < 0.05))
    assert bool(jnp.all(jnp.isnan(h.stroke[~h.valid])))


def test_measure_noise_level_and_seed():
    clean = jnp.stack([jnp.sin(jnp.linspace(0, 20, 20_001)), 5 * jnp.cos(jnp.linspace(0, 20,
                                                                                      20_001))])
    m = measure(clean, 0.01, jax.random.key(0))
    rms = np.sqrt(np.mean(np.asarray(clean) ** 2, axis=1))
    np.testing.assert_allclose(np.std(np.asarray(m - clean), axis=1), 0.01 * rms, rtol=0.03)
    np.testing.assert_array_equal(m, measure(clean, 0.01, jax.random.key(0)))
    np.testing.assert_array_equal(measure(clean, 0.0, jax.random.key(0)), clean)


@pytest.mark.bad_input
@pytest.mark.parametrize("noise", [-0.01, float("nan")])
def test_measure_rejects_bad_noise(noise):
    with pytest.raises(ValueError, match="noise must be finite and >= 0"):
        measure(jnp.ones((2, 5)), noise, jax.random.key(0))


@pytest.mark.bad_input
def test_multisine_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="amplitudes, frequencies and phases must be 1-D"):
        MultiSine([0.01, 0.02], [1.0])


@pytest.mark.bad_input
def test_simulate_rig_rejects_unknown_kind():
    with pytest.raises(ValueError, match="kind must be one of"):
        simulate_rig(FluidMemInerter(), MultiSine([0.01], [1.0]), kind="velocity")
