"""The engine against hand derivations, exact solutions and conservation laws (paper §3-5).

The reference equations here are written out by hand (Newton's law, eqs 20-27), never derived
with memjax's own automatic differentiation.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import FLUID, C, K, M, fluid_system

import memjax
from memjax import ClassicalLagrangian, IntegratedLagrangian, simulate
from memjax.elements import FluidMemInerter

# The Figure 4 system: a mem-inerter (the Table 1 fluid device), a mass M, a spring k and,
# optionally, a damper c in parallel.
B0, W = float(FLUID.b0), float(FLUID.w)


def delta(x):  # eq 52, written out again here so that the test does not trust the library
    return 0.5 * B0 * (W - x) * x


def inertance(x):  # eq 53
    return 0.5 * B0 * (W - 2 * x)


def inertance_slope(x):
    return -B0


def co_energy(x):  # ∫₀ˣ δ, eq 35
    return 0.5 * B0 * (W * x**2 / 2 - x**3 / 3)


def fig4_integrated(c):
    def lbar(t, zeta, zeta_dot, args):  # eq 43
        return co_energy(zeta_dot[0]) + 0.5 * M * zeta_dot[0] ** 2 - 0.5 * K * zeta[0] ** 2

    def dbar(t, zeta, zeta_dot, args):  # eq 48 with a linear damper: D̄ = ½ c ζ̇²
        return 0.5 * c * zeta_dot[0] ** 2

    return IntegratedLagrangian(lbar, 1, dissipation=dbar)


def fig4_classical(c):
    def lag(t, x, v, args):  # eq 26
        return 0.5 * inertance(x[0]) * v[0] ** 2 + 0.5 * M * v[0] ** 2 - 0.5 * K * x[0] ** 2

    def diss(t, x, v, args):
        return 0.5 * c * v[0] ** 2

    return ClassicalLagrangian(lag, 1, dissipation=diss)


def random_states(n=20, seed=0):
    rng = np.random.default_rng(seed)
    # strokes inside the usable range x < w/2, both signs of velocity
    return rng.uniform(-0.04, 0.045, n), rng.normal(0.0, 2.0, n), rng.normal(0.0, 0.1, n)


@pytest.mark.parametrize("c", [0.0, C])
@pytest.mark.parametrize("formulation_check", ["accelerations", "momentum-solve"])
def test_fig4_integrated_equals_newton(c, formulation_check):
    """Eq 43 → eq 45 ≡ Newton's eq 25 (with an optional damper), to 1e-12 relative."""
    system = fig4_integrated(c)
    for x, v, zeta in zip(*random_states()):
        newton = -(inertance_slope(x) * v**2 + c * v + K * x) / (M + inertance(x))  # eq 25
        state = system.initial_state([x], [v], zeta0=[zeta])
        if formulation_check == "accelerations":
            a = system.accelerations(0.0, state)[0]
        else:
            # the momentum level: Π̇ = Q = 0, so ẍ follows from differentiating M v + h = Π
            y = system.to_ode(0.0, state, None, "momentum")
            dy, ok = system.ode_rhs(0.0, y, None, "momentum")
            assert bool(ok)
            np.testing.assert_allclose(dy[1][0], v, rtol=1e-13)  # ẋ = v recovered from Π
            a = system.accelerations(0.0, state)[0]
        np.testing.assert_allclose(a, newton, rtol=1e-12)


@pytest.mark.parametrize("c", [0.0, C])
def test_fig4_classical_gives_eq27_with_factor_half(c):
    system = fig4_classical(c)
    for x, v, _ in zip(*random_states(seed=1)):
        eq27 = -(0.5 * inertance_slope(x) * v**2 + c * v + K * x) / (M + inertance(x))
        a = system.accelerations(0.0, system.initial_state([x], [v]))[0]
        np.testing.assert_allclose(a, eq27, rtol=1e-12)
        # and the factor ½ is really the difference to the correct eq 25
        eq25 = -(inertance_slope(x) * v**2 + c * v + K * x) / (M + inertance(x))
        if abs(v) > 0.1:
            assert abs(a - eq25) > 1e-3 * abs(eq25)


def test_fig3_lagrangian_and_co_lagrangian():
    """Eq 20 gives (M + b) ẍ + f̂(x) = 0; the dual co-Lagrangian 21 gives x̂′(ṗ) p̈ + p/b + p/M = 0."""
    b, k, k3 = 2.0, 50.0, 400.0

    def lag20(t, x, v, args):  # f̂(x) = k x + k3 x³, ∫f̂ = ½ k x² + ¼ k3 x⁴
        return 0.5 * M * v[0] ** 2 + 0.5 * b * v[0] ** 2 - (0.5 * k * x[0] ** 2
                                                            + 0.25 * k3 * x[0] ** 4)

    alpha = 1e-4

    def lag21(t, p, pdot, args):  # x̂(f) = f/k + α f³, ∫x̂ = f²/(2k) + α f⁴/4
        f = pdot[0]
        return f**2 / (2 * k) + alpha * f**4 / 4 - p[0] ** 2 / (2 * b) - p[0] ** 2 / (2 * M)

    s20 = ClassicalLagrangian(lag20, 1)
    s21 = ClassicalLagrangian(lag21, 1)
    rng = np.random.default_rng(3)
    for x, v in rng.normal(size=(10, 2)):
        a = s20.accelerations(0.0, s20.initial_state([x], [v]))[0]
        np.testing.assert_allclose(a, -(k * x + k3 * x**3) / (M + b), rtol=1e-12)
        p, f = 3 * x, 30 * v
        pdd = s21.accelerations(0.0, s21.initial_state([p], [f]))[0]
        np.testing.assert_allclose(pdd, -(p / b + p / M) / (1 / k + 3 * alpha * f**2),
                                   rtol=1e-12)


@pytest.mark.parametrize("formulation", ["momentum", "force"])
def test_linear_meminerter_is_an_inerter(formulation):
    """δ = b x: free vibration x₀ cos ωt with ω² = k/(M + b), over ten periods, 1e-8 relative."""
    b = 20.0

    def lbar(t, zeta, zeta_dot, args):
        return 0.5 * b * zeta_dot[0] ** 2 + 0.5 * M * zeta_dot[0] ** 2 - 0.5 * K * zeta[0] ** 2

    system = IntegratedLagrangian(lbar, 1)
    omega = np.sqrt(K / (M + b))
    t1 = 10 * 2 * np.pi / omega
    ts = jnp.linspace(0.0, t1, 401)
    x0 = 0.02
    sol = simulate(system, system.initial_state([x0], [0.0]), t1=t1, ts=ts, rtol=1e-12,
                   atol=1e-14, formulation=formulation, max_steps=200_000)
    assert int(sol.status) == 0
    err = np.max(np.abs(sol.state.x[:, 0] - x0 * np.cos(omega * ts))) / x0
    assert err < 1e-8, err
    np.testing.assert_allclose(sol.accelerations[:, 0], -(omega**2) * sol.state.x[:, 0],
                               rtol=1e-9, atol=1e-9 * omega**2 * x0)


def integrated_energy(system, sol, pi):
    """Noether invariant of L̄(ζ, ζ̇) + Π·ζ: E = ζ̇·∂L̄/∂ζ̇ − L̄ − Π·ζ (constant when D̄ = Q = 0).

    Written with L̄ of the test (co_energy, M, K), not with the library's derivatives.
    """
    zeta, x = sol.state.zeta[:, 0], sol.state.x[:, 0]
    lbar = co_energy(x) + 0.5 * M * x**2 - 0.5 * K * zeta**2
    momentum = delta(x) + M * x  # ∂L̄/∂ζ̇ = δ̂(ζ̇) + M ζ̇
    return x * momentum - lbar - pi * zeta


@pytest.fixture(scope="module")
def energy_runs():
    ts = jnp.linspace(0.0, 20.0, 2001)  # about 30 periods of the 1.5 Hz oscillation
    out = {}
    for c in (0.0, C):
        system = fig4_integrated(c)
        state0 = system.initial_state([0.01], [0.12])
        sol = simulate(system, state0, t1=20.0, ts=ts, rtol=1e-11, atol=1e-13)
        pi = float(system.momentum_residual(0.0, state0)[0])
        out[c] = (system, sol, pi)
    return out


def test_energy_conserved_without_damper(energy_runs):
    system, sol, pi = energy_runs[0.0]
    assert int(sol.status) == 0
    e = integrated_energy(system, sol, pi)
    drift = np.max(np.abs(e - e[0])) / np.max(np.abs(e))
    assert drift < 1e-8, drift
    # the nonlinearity is exercised: the stroke spans a good part of the usable range
    assert np.ptp(sol.state.x[:, 0]) > 0.01


def test_energy_never_increases_with_damper(energy_runs):
    system, sol, pi = energy_runs[C]
    assert int(sol.status) == 0
    e = np.asarray(integrated_energy(system, sol, pi))
    scale = np.max(np.abs(e))
    assert np.all(np.diff(e) <= 1e-10 * scale)
    assert e[-1] < e[0] - 0.1 * abs(e[0] - np.min(e))  # it does dissipate


def test_momentum_and_force_formulations_agree():
    system = fig4_integrated(C)
    state0 = system.initial_state([0.01], [0.3])
    ts = jnp.linspace(0.0, 2.0, 51)
    a = simulate(system, state0, t1=2.0, ts=ts, rtol=1e-12, atol=1e-14)
    b = simulate(system, state0, t1=2.0, ts=ts, rtol=1e-12, atol=1e-14, formulation="force")
    np.testing.assert_allclose(a.state.x, b.state.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.state.v, b.state.v, rtol=0, atol=1e-9)


# --- gradients through the simulation w.r.t. the mem-inerter geometry -----------------------
def test_grad_wrt_geometry_matches_finite_differences():
    system = fluid_system()
    state0 = system.initial_state([0.0], [0.1])  # peak stroke ≈ 0.02 m, inside w/2
    ts = jnp.linspace(0.0, 1.0, 101)
    # A fixed step: the derivative of the discrete solution is then what both jax.grad and a
    # finite difference see (an adaptive step-size choice would add non-smooth noise to FD).
    kwargs = dict(t1=1.0, ts=ts, steps=1000)

    def objective(geom):
        device = FluidMemInerter(D=geom[0], P_h=geom[1], r_h=geom[2])
        sol = simulate(system, state0, device, **kwargs)
        sol = eqx.error_if(sol, ~sol.ok, "the gradient test run must not fail")
        return jnp.sqrt(jnp.mean(sol.accelerations[:, 0] ** 2))  # RMS acceleration

    geom = jnp.array([FLUID.D, FLUID.P_h, FLUID.r_h])
    grad = jax.jit(jax.grad(objective))(geom)
    f = jax.jit(objective)
    for i in range(3):
        h = 1e-5 * geom[i]
        e = jnp.zeros(3).at[i].set(h)
        fd = (f(geom + e) - f(geom - e)) / (2 * h)
        np.testing.assert_allclose(grad[i], fd, rtol=1e-5)
        assert abs(float(grad[i])) > 0


def test_fixed_steps_gradient():
    """``steps=`` gives the exact gradient of the discrete solution (see ``simulate``'s doc)."""

    def lag(t, x, v, k):
        return 0.5 * v[0] ** 2 - 0.5 * k * x[0] ** 2 - 0.025 * x[0] ** 4

    system = ClassicalLagrangian(lag, 1)
    ts = jnp.linspace(0.0, 1.0, 101)

    def f(k):
        sol = simulate(system, system.initial_state([0.0], [1.0]), k, t1=1.0, ts=ts, steps=1000,
                       accelerations=False)
        return jnp.sum(sol.state.x**2)

    g = jax.jit(jax.grad(f))(3.0)
    fd = (jax.jit(f)(3.0 + 1e-5) - jax.jit(f)(3.0 - 1e-5)) / 2e-5
    np.testing.assert_allclose(g, fd, rtol=1e-7)


# --- failures are statuses, never NaN garbage, never exceptions ----------------------------
def test_stroke_limit_gives_failed_status_not_nan():
    system = fluid_system()
    ts = jnp.linspace(0.0, 1.0, 101)
    sol = simulate(system, system.initial_state([0.0], [3.0]), FLUID, t1=1.0, ts=ts)
    assert int(sol.status) == memjax.Status.FIRST_CONSTRAINT
    assert "stroke |x| < w/2" in sol.message()
    assert 0.0 < float(sol.t_final) < 1.0
    reached = np.asarray(sol.valid)
    assert reached.sum() >= 2
    assert np.all(np.isfinite(np.asarray(sol.state.x)[reached]))
    assert np.all(np.asarray(sol.state.x)[reached, 0] < W / 2)


def test_singular_mass_matrix_is_reported():
    """Without the stroke constraint the mem-inerter's B(x) turns negative; M + B → 0."""
    system = fig4_integrated(0.0)
    sol = simulate(system, system.initial_state([0.049], [2.0]), t1=1.0,
                   ts=jnp.linspace(0.0, 1.0, 11))
    assert int(sol.status) == memjax.Status.MASS_MATRIX
    assert "mass matrix" in sol.message()


def test_vmap_flags_failing_member_and_keeps_others():
    system = fluid_system()
    ts = jnp.linspace(0.0, 1.0, 21)
    v0s = jnp.array([0.1, 3.0, 0.2])

    def run(v0):
        return simulate(system, system.initial_state(jnp.zeros(1), v0[None]), FLUID, t1=1.0,
                        ts=ts)

    batch = jax.vmap(run)(v0s)
    assert batch.status.tolist() == [0, memjax.Status.FIRST_CONSTRAINT, 0]
    for i in (0, 2):
        single = run(v0s[i])
        np.testing.assert_allclose(batch.state.x[i], single.state.x, rtol=1e-12, atol=1e-15)


def test_max_steps_is_a_status():
    system = fig4_integrated(C)
    sol = simulate(system, system.initial_state([0.01], [0.0]), t1=5.0, max_steps=5)
    assert int(sol.status) == memjax.Status.MAX_STEPS


@pytest.mark.parametrize("bad, match", [
    (dict(t1=0.0), "t1 must be greater than t0"),
    (dict(t1=1.0, rtol=-1.0), "rtol must be > 0"),
    (dict(t1=1.0, formulation="energy"), "formulation"),
    (dict(t1=1.0, max_steps=0), "max_steps"),
    (dict(t1=1.0, stepsize_controller=diffrax.ConstantStepSize()), "dt0"),
])
def test_invalid_simulate_arguments(bad, match):
    system = fig4_integrated(C)
    with pytest.raises(ValueError, match=match):
        simulate(system, system.initial_state([0.0], [0.0]), **bad)


def test_invalid_system_definitions():
    lbar = fig4_integrated(0.0).lagrangian
    with pytest.raises(ValueError, match="n_dof"):
        IntegratedLagrangian(lbar, 0)
    with pytest.raises(ValueError, match="aux_rate"):
        IntegratedLagrangian(lbar, 1, n_aux=2)
    with pytest.raises(ValueError, match="names"):
        IntegratedLagrangian(lbar, 1, names=("a", "b"))
    with pytest.raises(ValueError, match="x0 must have shape"):
        IntegratedLagrangian(lbar, 1).initial_state([0.0, 1.0], [0.0])


# --- the valid window: only states inside the model's domain --------------------------------
@pytest.mark.parametrize("steps", [None, 40])
def test_valid_window_ends_at_the_last_state_inside_the_domain(steps):
    """A run driven through the stroke limit, saved more finely than it steps: every save
    time in the window has a stroke below w/2, the first reached save time after the window is
    outside the domain, and nothing outside the window is a number."""
    system = fluid_system()
    ts = jnp.linspace(0.0, 1.0, 401)
    sol = simulate(system, system.initial_state([0.0], [3.0]), FLUID, t1=1.0, ts=ts,
                   steps=steps)
    assert int(sol.status) == memjax.Status.FIRST_CONSTRAINT
    valid, x = np.asarray(sol.valid), np.asarray(sol.state.x)[:, 0]
    n = int(valid.sum())
    assert n >= 2 and np.all(valid[:n]) and not np.any(valid[n:])  # a prefix
    assert np.all(x[:n] < W / 2)
    assert np.all(np.isnan(x[n:])) and np.all(np.isnan(np.asarray(sol.accelerations)[n:]))
    assert float(sol.final_state.x[0]) >= W / 2  # where it stopped: outside, kept for the cause
    assert float(ts[n - 1]) < float(sol.t_final)


def test_lockstep_valid_window_and_reductions_equal_simulate():
    """simulate_batch (history and in-loop reduction) has the valid window of
    jax.vmap(simulate) for members that stop inside a step and members that run through."""
    system = fluid_system()
    ts = np.linspace(0.0, 1.0, 401)
    v0 = jnp.array([0.1, 3.0, 2.5])
    states = jax.vmap(lambda v: system.initial_state(jnp.zeros(1), v[None]))(v0)
    devices = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (3,) + a.shape), FLUID)
    ref = jax.vmap(lambda s, d: simulate(system, s, d, t1=1.0, ts=ts, steps=40))(states, devices)
    hist = memjax.simulate_batch(system, states, devices, t1=1.0, ts=ts, steps=40)
    np.testing.assert_array_equal(hist.valid, ref.valid)
    np.testing.assert_array_equal(hist.status, ref.status)
    np.testing.assert_allclose(hist.state.x, ref.state.x, rtol=1e-11, atol=1e-14)

    def stroke(t, state, device):
        return state.x[0]

    ext = memjax.simulate_batch(system, states, devices, t1=1.0, ts=ts, steps=40,
                                save_fn=stroke, reduction=memjax.Extrema())
    np.testing.assert_array_equal(ext.valid, ref.valid)
    x = np.asarray(ref.state.x)[..., 0]
    valid = np.asarray(ref.valid)
    np.testing.assert_allclose(ext.saved[0], np.where(valid, x, -np.inf).max(axis=1),
                               rtol=1e-11)
    assert np.all(np.asarray(ext.saved[0]) < W / 2)


def test_accelerations_are_nan_where_the_mass_matrix_is_indefinite():
    """Figure 4 system with M = 1 kg at x = 0.06 m: B(x) = (b0/2)(w − 2x) ≈ −4.1 kg, so
    M + B < 0. There are no accelerations there: NaN, not a number that means nothing."""
    def lbar(t, zeta, zeta_dot, args):
        return FLUID.co_energy(zeta_dot[0]) + 0.5 * 1.0 * zeta_dot[0] ** 2

    system = IntegratedLagrangian(lbar, 1)
    inside = system.accelerations(0.0, system.initial_state([0.0], [0.1]))
    outside = system.accelerations(0.0, system.initial_state([0.06], [0.1]))
    assert np.all(np.isfinite(np.asarray(inside)))
    assert np.all(np.isnan(np.asarray(outside)))


def test_non_finite_initial_state_is_reported_as_such():
    """A NaN state is the first cause, even though the stroke constraint fails there too."""
    system = fluid_system()
    sol = simulate(system, system.initial_state([jnp.nan], [0.1]), FLUID, t1=0.1,
                   ts=jnp.linspace(0.0, 0.1, 5))
    assert int(sol.status) == memjax.Status.NONFINITE
    assert sol.message() == "non-finite state"
    assert not np.any(np.asarray(sol.valid))


def test_python_float_args_do_not_recompile():
    """A new Python float in args is a new input of the compiled program, not a new program
    (the Lagrangian is traced once per compilation: the count says how many there were)."""
    traces = []

    def lbar(t, zeta, zeta_dot, args):
        traces.append(1)
        return 0.5 * args["m"] * zeta_dot[0] ** 2 - 0.5 * args["k"] * zeta[0] ** 2

    system = IntegratedLagrangian(lbar, 1)
    state0 = system.initial_state([0.01], [0.0])
    first = simulate(system, state0, {"m": 1.0, "k": 100.0}, t1=0.5, steps=50)
    count = len(traces)
    second = simulate(system, state0, {"m": 1.0, "k": 150.0}, t1=0.5, steps=50)
    assert len(traces) == count
    # and the value did change: ω = √(k/m)
    np.testing.assert_allclose(first.final_state.x[0], 0.01 * np.cos(10.0 * 0.5), rtol=1e-6)
    np.testing.assert_allclose(second.final_state.x[0], 0.01 * np.cos(np.sqrt(150) * 0.5),
                               rtol=1e-6)
