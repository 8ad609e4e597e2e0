"""A model is checked before its first run: its functions evaluated once at the initial state.

Each bad model below is one a user can write by mistake, and each would otherwise run (JAX
clamps an out-of-range index) or fail far from its cause (a non-scalar L̄ fails inside
``jax.grad``). Every case goes through the public entry points (``initial_state``,
``simulate``, ``simulate_batch``, ``jax.vmap``/``jax.grad`` of ``simulate``) and expects one
``ValueError`` that names the function and the fault.
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax import ClassicalLagrangian, IntegratedLagrangian, State, simulate, simulate_batch


def _lbar(t, z, zd, args):  # two unit masses on unit springs (integrated: ½ζ̇² − ½ζ²)
    return 0.5 * jnp.sum(zd**2) - 0.5 * jnp.sum(z**2)


def _damping(t, z, zd, args):
    return 0.05 * jnp.sum(zd**2)


def _state(system, n=2, n_aux=0):
    return system.initial_state(jnp.zeros(n), jnp.full(n, 0.1), jnp.zeros(n_aux))


def _bad_systems():
    """name -> (system, n_aux, expected message): one fault each."""
    oob_lbar = lambda t, z, zd, a: _lbar(t, z, zd, a) + 0.1 * zd[2] ** 2  # noqa: E731
    return {
        "lagrangian_index_out_of_range": (IntegratedLagrangian(oob_lbar, 2), 0,
                                          r"lagrangian .* reads an array out of range"),
        "classical_lagrangian_index_out_of_range": (
            ClassicalLagrangian(lambda t, x, v, a: 0.5 * jnp.sum(v**2) - 0.5 * x[5] ** 2, 2),
            0, r"lagrangian .* reads an array out of range"),
        "lagrangian_not_scalar": (IntegratedLagrangian(lambda t, z, zd, a: 0.5 * zd**2, 2), 0,
                                  r"lagrangian .* must return shape \(\) \(a scalar\) "
                                  r"\(got shape \(2,\)\)"),
        "lagrangian_integer_valued": (IntegratedLagrangian(lambda t, z, zd, a: 1, 2), 0,
                                      r"lagrangian .* floating-point"),
        "lagrangian_raises_while_traced": (
            IntegratedLagrangian(lambda t, z, zd, a: jnp.dot(zd, jnp.ones(3)), 2), 0,
            r"lagrangian .* fails at the initial state: TypeError"),
        "dissipation_not_scalar": (IntegratedLagrangian(_lbar, 2,
                                                        dissipation=lambda t, z, zd, a: zd), 0,
                                   r"dissipation .* must return shape \(\)"),
        "dissipation_index_out_of_range": (
            IntegratedLagrangian(_lbar, 2, dissipation=lambda t, z, zd, a: zd[3] ** 2), 0,
            r"dissipation .* out of range"),
        "forces_wrong_shape": (IntegratedLagrangian(_lbar, 2,
                                                    forces=lambda t, s, a: jnp.zeros(3)), 0,
                               r"forces .* must return shape \(n_dof,\) = \(2,\) "
                               r"\(got shape \(3,\)\)"),
        "forces_scalar": (IntegratedLagrangian(_lbar, 2, forces=lambda t, s, a: s.x[0]), 0,
                          r"forces .* must return shape \(n_dof,\)"),
        "forces_index_out_of_range": (
            IntegratedLagrangian(_lbar, 2, forces=lambda t, s, a: -s.v[jnp.array([0, 2])]), 0,
            r"forces .* out of range"),
        "aux_rate_shape_differs_from_aux_state": (
            IntegratedLagrangian(_lbar, 2, aux_rate=lambda t, s, a: jnp.zeros(3), n_aux=2), 2,
            r"aux_rate .* must return shape \(n_aux,\) = \(2,\), the shape of the aux state"),
        "aux_rate_index_out_of_range": (
            IntegratedLagrangian(_lbar, 2, aux_rate=lambda t, s, a: -s.aux[jnp.array([1, 2])],
                                 n_aux=2), 2, r"aux_rate .* out of range"),
        "constraint_not_scalar": (
            IntegratedLagrangian(_lbar, 2, constraints={"stroke": lambda t, s, a: 1.0 - s.x}),
            0, r"constraints\['stroke'\] .* must return shape \(\)"),
        "constraint_index_out_of_range": (
            IntegratedLagrangian(_lbar, 2, constraints={"stroke": lambda t, s, a: 1 - s.x[4]}),
            0, r"constraints\['stroke'\] .* out of range"),
    }


BAD = _bad_systems()


@pytest.mark.bad_input
@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_model_is_refused_before_its_first_run(case):
    system, n_aux, match = BAD[case]
    with pytest.raises(ValueError, match=match):
        simulate(system, _state(system, n_aux=n_aux), t1=0.1, steps=5)


@pytest.mark.bad_input
def test_index_out_of_range_is_found_under_vmap():
    system, _, match = BAD["lagrangian_index_out_of_range"]
    with pytest.raises(ValueError, match=match):
        jax.vmap(lambda v: simulate(system, system.initial_state(jnp.zeros(2), v), t1=0.1,
                                    steps=5).status)(jnp.full((3, 2), 0.1))


@pytest.mark.bad_input
def test_index_out_of_range_is_found_under_grad():
    system, _, match = BAD["forces_index_out_of_range"]
    with pytest.raises(ValueError, match=match):
        jax.grad(lambda v: simulate(system, system.initial_state(jnp.zeros(2), v), t1=0.1,
                                    steps=5).final_state.x[0])(jnp.full(2, 0.1))


@pytest.mark.bad_input
def test_index_out_of_range_is_found_by_simulate_batch():
    system, _, match = BAD["lagrangian_index_out_of_range"]
    state0 = jax.vmap(lambda v: system.initial_state(jnp.zeros(2), v))(jnp.full((3, 2), 0.1))
    with pytest.raises(ValueError, match=match):
        simulate_batch(system, state0, t1=0.1, steps=5)


@pytest.mark.bad_input
def test_non_scalar_lagrangian_is_found_inside_jit():
    # Inside a user's jit there are no values, only shapes: the shape check still runs.
    system, _, match = BAD["lagrangian_not_scalar"]
    with pytest.raises(ValueError, match=match):
        jax.jit(lambda v: simulate(system, system.initial_state(jnp.zeros(2), v), t1=0.1,
                                   steps=5).status)(jnp.full(2, 0.1))


@pytest.mark.bad_input
@pytest.mark.parametrize("kwargs, match", [
    (dict(x0=[[0.0, 0.0, 0.0]], v0=[0.1, 0.0, 0.0]),
     r"initial_state: x0 must have shape \(3,\) \(n_dof=3; got shape \(1, 3\)\)"),
    (dict(x0=[0.0, 0.0, 0.0], v0=[0.1, 0.0]), r"initial_state: v0 must have shape \(3,\)"),
    (dict(x0=[0.0, 0.0, 0.0], v0=[0.1, 0.0, 0.0], aux0=[0.0]),
     r"initial_state: aux0 must have shape \(0,\) \(n_aux=0"),
    (dict(x0=[0.0, 0.0, 0.0], v0=[0.1, 0.0, 0.0], zeta0=[0.0]),
     r"initial_state: zeta0 must have shape \(3,\)"),
    (dict(x0=["a", "b", "c"], v0=[0.1, 0.0, 0.0]), r"initial_state: x0 must be an array"),
], ids=["x0_batched", "v0_short", "aux0_not_n_aux", "zeta0_short", "x0_not_numbers"])
def test_initial_state_refuses_states_of_the_wrong_shape(kwargs, match):
    system = IntegratedLagrangian(lambda t, z, zd, a: 0.5 * jnp.sum(zd**2), 3)
    with pytest.raises(ValueError, match=match):
        system.initial_state(**kwargs)


GOOD = IntegratedLagrangian(_lbar, 2, dissipation=_damping)


@pytest.mark.bad_input
@pytest.mark.parametrize("kwargs, match", [
    (dict(t1=1.0, ts=jnp.linspace(0.0, 2.0, 5)), r"ts must lie in \[t0, t1\] = \[0.0, 1.0\]"),
    (dict(t1=1.0, t0=0.5, ts=jnp.linspace(0.0, 1.0, 5)), r"ts must lie in \[t0, t1\]"),
    (dict(t1=1.0, ts=jnp.array([0.0, jnp.nan])), r"ts must lie in \[t0, t1\]"),
    (dict(t1=jnp.inf), r"t0 and t1 must be finite"),
    (dict(t1=1.0, state0=(0.0, 0.1)), r"state0 must be a memjax.State"),
    (dict(t1=1.0, state0=State(x=jnp.zeros(2), v=jnp.zeros(2), aux=jnp.zeros(0))),
     r"state0.zeta must be given"),
    (dict(t1=1.0, state0=State(x=jnp.zeros((1, 2)), v=jnp.zeros(2), aux=jnp.zeros(0),
                               zeta=jnp.zeros(2))), r"state0.x must have shape \(2,\)"),
], ids=["ts_beyond_t1", "ts_before_t0", "ts_nan", "t1_infinite", "state0_not_a_state",
        "zeta_missing", "state0_batched"])
def test_simulate_refuses_bad_times_and_states(kwargs, match):
    state0 = kwargs.pop("state0", GOOD.initial_state(jnp.zeros(2), jnp.full(2, 0.1)))
    with pytest.raises(ValueError, match=match):
        simulate(GOOD, state0, **kwargs)


@pytest.mark.bad_input
@pytest.mark.parametrize("kwargs, match", [
    (dict(ts=np.linspace(0.0, 2.0, 5)), r"ts must lie in \[t0, t1\] = \[0.0, 1.0\]"),
    (dict(ts=np.array([-0.1, 0.5])), r"ts must lie in \[t0, t1\]"),
], ids=["ts_beyond_t1", "ts_before_t0"])
def test_simulate_batch_refuses_save_times_outside_the_run(kwargs, match):
    state0 = jax.vmap(lambda v: GOOD.initial_state(jnp.zeros(2), v))(jnp.full((3, 2), 0.1))
    with pytest.raises(ValueError, match=match):
        simulate_batch(GOOD, state0, t1=1.0, steps=10, **kwargs)


@pytest.mark.bad_input
def test_simulate_batch_refuses_members_of_the_wrong_width():
    state0 = State(x=jnp.zeros((3, 3)), v=jnp.zeros((3, 2)), aux=jnp.zeros((3, 0)),
                   zeta=jnp.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"state0.x must have shape \(B, 2\) \(n_dof=2; "
                       r"got shape \(3, 3\)\)"):
        simulate_batch(GOOD, state0, t1=1.0, steps=10)


def test_negative_and_in_range_indices_pass_the_check():
    """The check flags reads past the end, not the reads a correct model makes (x[-1], a
    gather with in-range indices): the run is the same as that of the model without them."""
    indexed = IntegratedLagrangian(
        lambda t, z, zd, a: 0.5 * (zd[0] ** 2 + zd[-1] ** 2) - 0.5 * jnp.sum(z[jnp.array([0, 1])]
                                                                               ** 2), 2,
        dissipation=_damping)
    ts = jnp.linspace(0.0, 1.0, 11)
    state0 = GOOD.initial_state(jnp.zeros(2), jnp.array([0.1, -0.2]))
    a = simulate(indexed, state0, t1=1.0, ts=ts, steps=50)
    b = simulate(GOOD, state0, t1=1.0, ts=ts, steps=50)
    assert int(a.status) == 0
    np.testing.assert_allclose(a.state.x, b.state.x, rtol=1e-12, atol=1e-15)


def test_later_calls_do_not_evaluate_the_model_again():
    """After the first run, a call with the same shapes neither checks nor traces the model's
    functions again (counted by a Python side effect, which runs only while tracing)."""
    traces = []

    def lbar(t, z, zd, args):
        traces.append(1)
        return 0.5 * jnp.sum(zd**2) - 0.5 * jnp.sum(args["k"] * z**2)

    system = IntegratedLagrangian(lbar, 2)
    state0 = system.initial_state(jnp.zeros(2), jnp.full(2, 0.1))
    simulate(system, state0, {"k": jnp.ones(2)}, t1=0.1, steps=5)
    first = len(traces)
    assert first > 0
    other = system.initial_state(jnp.full(2, 0.01), jnp.full(2, -0.1))
    simulate(system, other, {"k": jnp.array([2.0, 3.0])}, t1=0.2, steps=5)
    assert len(traces) == first


def test_shimmy_model_passes_the_check():
    """The paper's shimmy model (both methods, on the pulse and on a random road) reads no
    array out of range at its initial state and has the shapes the engine needs."""
    from memjax.engine._modelcheck import check_model
    from memjax.models import shimmy

    params = shimmy.ShimmyParams()
    roads = [shimmy.pulse_road(params), shimmy.random_road(jax.random.key(0), "B", params=params,
                                                           duration=1.0)]
    for method in ("integrated", "classical"):
        system = shimmy.system_for(method)
        for road in roads:
            check_model(system, 0.0, shimmy.initial_state(params, method), (params, road))

