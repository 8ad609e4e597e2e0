"""The lockstep batch path (``memjax.simulate_batch``) and what it is built from.

Each piece is compared with the path it replaces, evaluated independently: ``jax.vmap`` of the
same function (for :func:`memjax.elementwise_batch`), diffrax's own ``Tsit5`` (for
:class:`memjax.Unrolled`), and ``jax.vmap`` of :func:`memjax.simulate` with the same steps (for
:func:`memjax.simulate_batch`), including a member that fails and gradients.
"""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import fluid_system

import memjax
import memjax.engine._slots
from memjax import elementwise_batch, simulate, simulate_batch
from memjax.elements import FluidMemInerter

B = 5


def _member(x, m, table, t):
    """A function that uses what a derived vector field uses: indexing with an index array
    (gather) and its transpose (scatter-add, through jax.grad), .at[].set, a small matrix
    product, a diagonal (platform-dependent lowering), reductions, padding, a data-dependent
    branch, a sort (no element-wise rule: the fallback) and a large table looked up at a traced
    time (kept whole)."""
    def energy(y):
        pair = y[jnp.array([0, 2])]
        return jnp.sum(pair**2 * m[0, 0]) + jnp.sin(y[1]) * y[3] + (m @ y[:3]) @ y[:3]

    g = jax.grad(energy)(x)
    q = jnp.zeros(4).at[1].set(g[0] * 2.0).at[3].set(jnp.max(x))
    branch = jax.lax.cond(x[0] > 0, lambda: jnp.exp(x[1]), lambda: jnp.cos(x[1]))
    padded = jnp.pad(x[:2], (1, 2), constant_values=0.5)
    lookup = jnp.interp(t, jnp.linspace(0.0, 1.0, table.shape[0]), table)
    return {"g": g + q, "diag": jnp.diagonal(m) * jnp.prod(x[:2]), "branch": branch,
            "padded": padded, "sorted": jnp.sort(x), "lookup": lookup * x[2],
            "flag": jnp.all(x < 10.0)}


@pytest.fixture(scope="module")
def member_inputs():
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.normal(size=(B, 4)))
    m = jnp.asarray(rng.normal(size=(B, 3, 3)))
    table = jnp.asarray(rng.normal(size=(B, 300)))  # > 256 elements: stays a whole array
    return x, m, table


def test_elementwise_batch_equals_vmap(member_inputs):
    x, m, table = member_inputs
    t = jnp.asarray(0.37)
    expected = jax.vmap(_member, in_axes=(0, 0, 0, None))(x, m, table, t)
    batched = elementwise_batch(_member, x[0], m[0], table[0], t)
    got = jax.jit(lambda *a: batched(B, *a))(x.T, jnp.moveaxis(m, 0, -1), table.T, t)
    for key, value in expected.items():
        np.testing.assert_allclose(np.moveaxis(np.asarray(got[key]), -1, 0), value,
                                   rtol=1e-14, atol=1e-14, err_msg=key)
    # Signs of x[0] differ across members, so both branches of the cond are exercised.
    assert 0 < int(np.sum(np.asarray(x[:, 0]) > 0)) < B


def test_elementwise_batch_rejects_wrong_shapes(member_inputs):
    x, m, table = member_inputs
    batched = elementwise_batch(_member, x[0], m[0], table[0], 0.0)
    with pytest.raises(ValueError, match="trailing batch axis"):
        batched(B, x, jnp.moveaxis(m, 0, -1), table.T, 0.0)  # x with a leading batch axis


def test_unrolled_tsit5_equals_diffrax_tsit5():
    """The same method: the same steps to rounding, also through the dense output."""
    def vf(t, y, args):
        return jnp.stack([y[1], -jnp.sin(y[0]) - 0.1 * y[1] + jnp.cos(t)])

    ts = jnp.linspace(0.0, 3.0, 31)
    kwargs = dict(t0=0.0, t1=3.0, dt0=None, y0=jnp.array([1.0, 0.0]),
                  saveat=diffrax.SaveAt(ts=ts),
                  stepsize_controller=diffrax.StepTo(ts=jnp.linspace(0.0, 3.0, 61)))
    ref = diffrax.diffeqsolve(diffrax.ODETerm(vf), diffrax.Tsit5(), **kwargs).ys
    got = diffrax.diffeqsolve(diffrax.ODETerm(vf), memjax.Unrolled(diffrax.Tsit5()), **kwargs).ys
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-15)
    with pytest.raises(ValueError, match="explicit"):
        memjax.Unrolled(diffrax.Kvaerno5())


@pytest.mark.parametrize("solver", [diffrax.Tsit5(), diffrax.Dopri5(), diffrax.Heun()],
                         ids=lambda s: type(s).__name__)
def test_rolled_stages_equal_unrolled_stages(solver):
    """The stage loop and the straight-line stages are the same step: end state, stage
    increments (the dense output) and the last stage's value."""
    from memjax.engine._unrolled import rolled_stages, unrolled_stages

    def fn(t, y):
        f = {"a": y["b"] * jnp.cos(t), "b": -jnp.sin(y["a"]) - 0.3 * y["b"]}
        return f, jnp.sum(f["a"])

    y0 = {"a": jnp.array([0.3, -1.2]), "b": jnp.array([0.5, 0.1])}
    f0, aux0 = fn(0.2, y0)
    got = rolled_stages(solver.tableau, fn, 0.2, 0.35, y0, f0, aux0)
    ref = unrolled_stages(solver.tableau, fn, 0.2, 0.35, y0, f0, aux0)
    for a, b in zip(jax.tree_util.tree_leaves((got[0], got[2], got[3])),
                    jax.tree_util.tree_leaves((ref[0], ref[2], ref[3]))):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-15)


# -- simulate_batch against jax.vmap(simulate) ------------------------------------------------
SYSTEM = fluid_system()
STEPS = 200
TS = jnp.linspace(0.0, 1.0, STEPS + 1)  # a save time on every step: same failure times
V0 = jnp.array([0.1, 3.0, 0.12, 0.05])  # member 1 runs into the stroke limit


def _devices(d_scale):
    base = FluidMemInerter()
    return jax.vmap(lambda s: FluidMemInerter(D=base.D * s, P_h=base.P_h, r_h=base.r_h))(
        d_scale)


def _states(v0):
    return jax.vmap(lambda v: SYSTEM.initial_state(jnp.zeros(1), v[None]))(v0)


@pytest.fixture(scope="module")
def both_paths():
    devices = _devices(jnp.array([1.0, 1.0, 1.1, 0.9]))
    states = _states(V0)
    batch = jax.jit(lambda s, d: simulate_batch(SYSTEM, s, d, t1=1.0, ts=TS, steps=STEPS))(
        states, devices)
    single = jax.jit(jax.vmap(lambda s, d: simulate(SYSTEM, s, d, t1=1.0, ts=TS,
                                                    steps=STEPS)))(states, devices)
    return batch, single


def test_simulate_batch_equals_vmap_of_simulate(both_paths):
    batch, single = both_paths
    assert batch.status.tolist() == single.status.tolist()
    assert batch.status.tolist() == [0, memjax.Status.FIRST_CONSTRAINT, 0, 0]
    np.testing.assert_array_equal(batch.t_final, single.t_final)
    np.testing.assert_array_equal(batch.valid, single.valid)
    for field in ("x", "v", "zeta"):
        a, b = getattr(batch.state, field), getattr(single.state, field)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15, err_msg=field)
    np.testing.assert_allclose(batch.accelerations, single.accelerations, rtol=1e-11,
                               atol=1e-12)


def test_step_end_saves_of_a_solver_without_a_last_stage_at_the_step_end():
    """Heun's last stage is not at the step end (not first-same-as-last): the saves at the
    step ends take the state solved there by the extra evaluation, and equal vmap(simulate)."""
    devices = _devices(jnp.array([1.0, 1.1, 0.9]))
    states = _states(V0[jnp.array([0, 2, 3])])
    solver = diffrax.Heun()
    batch = simulate_batch(SYSTEM, states, devices, t1=1.0, ts=TS, steps=STEPS, solver=solver)
    single = jax.jit(jax.vmap(lambda s, d: simulate(SYSTEM, s, d, t1=1.0, ts=TS, steps=STEPS,
                                                    solver=solver)))(states, devices)
    assert batch.status.tolist() == single.status.tolist() == [0, 0, 0]
    for field in ("x", "v", "zeta"):
        np.testing.assert_allclose(getattr(batch.state, field), getattr(single.state, field),
                                   rtol=1e-12, atol=1e-15, err_msg=field)
    np.testing.assert_allclose(batch.accelerations, single.accelerations, rtol=1e-11,
                               atol=1e-12)


def test_simulate_batch_failed_member_is_flagged_and_frozen(both_paths):
    batch, single = both_paths
    failed = 1
    assert 0.0 < float(batch.t_final[failed]) < 1.0
    assert "stroke" in batch.message()[failed]
    reached = np.asarray(batch.valid[failed])
    assert np.all(np.isfinite(np.asarray(batch.state.x)[failed][reached]))
    assert np.all(np.isnan(np.asarray(batch.state.x)[failed][~reached]))
    # Frozen at the end of the step that left the usable stroke, where simulate's event
    # ends the same run.
    w = float(FluidMemInerter().w)
    assert float(batch.final_state.x[failed, 0]) > w / 2
    for field in ("x", "v", "zeta"):
        np.testing.assert_allclose(getattr(batch.final_state, field),
                                   getattr(single.final_state, field), rtol=1e-12)


def test_simulate_batch_gradient_equals_vmap_gradient():
    """Reverse mode through the lockstep solve: each member's gradient equals the gradient of
    its own run (members are independent, so the gradient of the batch sum is each one's)."""
    states = _states(jnp.array([0.1, 0.12, 0.08]))

    def rms_batch(d_scale):
        sol = simulate_batch(SYSTEM, states, _devices(d_scale), t1=1.0, ts=TS, steps=STEPS)
        return jnp.sqrt(jnp.mean(sol.accelerations[:, :, 0] ** 2, axis=1))

    def rms_one(state, scale):
        base = FluidMemInerter()
        device = FluidMemInerter(D=base.D * scale, P_h=base.P_h, r_h=base.r_h)
        sol = simulate(SYSTEM, state, device, t1=1.0, ts=TS, steps=STEPS)
        return jnp.sqrt(jnp.mean(sol.accelerations[:, 0] ** 2))

    scales = jnp.array([1.0, 1.05, 0.95])
    g_batch = jax.jit(jax.grad(lambda s: jnp.sum(rms_batch(s))))(scales)
    g_single = jax.jit(jax.vmap(jax.grad(rms_one, argnums=1)))(states, scales)
    np.testing.assert_allclose(g_batch, g_single, rtol=1e-10)
    assert np.all(np.abs(np.asarray(g_batch)) > 0)


# Save times between the steps: two per step (the midpoint from the dense output, the step
# end), and an irregular set (none in some steps, three in others, some on the step grid).
TS_HALF = jnp.linspace(0.0, 1.0, 2 * STEPS + 1)
TS_IRREGULAR = np.sort(np.concatenate([
    [0.0, 0.005, 0.5, 1.0], np.random.default_rng(3).uniform(0.0, 1.0, 37),
    [0.1201, 0.1202, 0.1203]]))


def test_save_slots_layout():
    slots = memjax.engine._slots.save_slots(0.0, 1.0, np.asarray(TS_HALF), STEPS)
    assert slots.table is None and slots.k == 2 and slots.counts is None
    assert slots.initial == 1
    np.testing.assert_allclose(slots.thetas, [0.5, 1.0], rtol=0, atol=1e-12)
    # save j: 0 is the initial state, then step (j - 1) // 2, slot (j - 1) % 2: the order of
    # the loop, so no reordering (index None)
    assert slots.index is None
    thetas, table, k, index, counts, initial = memjax.engine._slots.save_slots(
        0.0, 1.0, TS_IRREGULAR, STEPS)
    assert thetas is None and k == 3 and table.shape == (STEPS, 3) and initial == 1
    grid = np.linspace(0.0, 1.0, STEPS + 1)
    used = np.zeros((STEPS, k), bool)
    for j, t in enumerate(TS_IRREGULAR):
        if index[j] == 0:
            assert t == 0.0
            continue
        step, slot = divmod(index[j] - 1, k)
        assert grid[step] < t <= grid[step + 1]
        assert abs(grid[step] + table[step, slot] * (grid[1] - grid[0]) - t) < 1e-15
        used[step, slot] = True
    # The used slots of each step are its first counts[step].
    np.testing.assert_array_equal(used, np.arange(k)[None, :] < counts[:, None])


@pytest.mark.parametrize("solver", [diffrax.Tsit5(), diffrax.Dopri5(), diffrax.Heun()],
                         ids=lambda s: type(s).__name__)
def test_dense_output_weights_reproduce_the_interpolation(solver):
    """The constant weights of a save slot give what diffrax's dense output gives there."""
    stages = len(solver.tableau.c) + 1
    rng = np.random.default_rng(5)
    y0, y1, k = rng.normal(size=3), rng.normal(size=3), rng.normal(size=(stages, 3))
    for theta in (0.25, 0.5, 0.8):
        w_y0, w_y1, w_k = memjax.engine._slots.dense_weights(solver.interpolation_cls, stages,
                                                             theta)
        interp = solver.interpolation_cls(t0=jnp.asarray(2.0), t1=jnp.asarray(2.5),
                                          y0=jnp.asarray(y0), y1=jnp.asarray(y1),
                                          k=jnp.asarray(k))
        np.testing.assert_allclose(w_y0 * y0 + w_y1 * y1 + np.asarray(w_k) @ k,
                                   interp.evaluate(2.0 + 0.5 * theta), rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize("ts", [TS_HALF, TS_IRREGULAR], ids=["two_per_step", "irregular"])
def test_simulate_batch_saves_between_steps_equal_vmap(ts):
    """Save times inside the steps come from the step's dense output, as diffrax's
    SaveAt(ts=...) in simulate takes them."""
    devices = _devices(jnp.array([1.0, 1.0, 1.1, 0.9]))
    states = _states(V0)
    batch = simulate_batch(SYSTEM, states, devices, t1=1.0, ts=ts, steps=STEPS)
    single = jax.jit(jax.vmap(lambda s, d: simulate(SYSTEM, s, d, t1=1.0, ts=ts,
                                                    steps=STEPS)))(states, devices)
    assert batch.status.tolist() == single.status.tolist()
    np.testing.assert_array_equal(batch.valid, single.valid)
    for field in ("x", "v", "zeta"):
        a, b = getattr(batch.state, field), getattr(single.state, field)
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-14, err_msg=field)


# -- reductions along the run ------------------------------------------------------------------
# Save times for the reductions: irregular, without t0, one time twice.
TS_REDUCE = np.sort(np.concatenate([TS_IRREGULAR[1:], [0.5]]))


def _saved_signals(t, state, device):
    return {"x": state.x[0], "v2": state.v[0] ** 2}


@pytest.mark.parametrize("ts", [TS, TS_REDUCE], ids=["on_the_steps", "irregular"])
def test_reductions_equal_the_reduced_history(ts):
    """Extrema and Mean folded inside the loop equal NumPy's max/min/mean over the history
    that jax.vmap(simulate) saves, over the save times each run reached (member 1 fails)."""
    devices = _devices(jnp.array([1.0, 1.0, 1.1, 0.9]))
    states = _states(V0)
    run = jax.jit(lambda s, d, r: simulate_batch(SYSTEM, s, d, t1=1.0, ts=ts, steps=STEPS,
                                                 save_fn=_saved_signals, reduction=r),
                  static_argnums=2)
    extrema, mean = run(states, devices, memjax.Extrema()), run(states, devices, memjax.Mean())
    single = jax.jit(jax.vmap(lambda s, d: simulate(SYSTEM, s, d, t1=1.0, ts=ts, steps=STEPS,
                                                    save_fn=_saved_signals)))(states, devices)
    assert extrema.status.tolist() == single.status.tolist()
    assert extrema.status.tolist() == [0, memjax.Status.FIRST_CONSTRAINT, 0, 0]
    assert extrema.state is None and extrema.accelerations is None
    valid = np.asarray(single.valid)
    assert not valid[1].all() and valid[0].all()
    for name in ("x", "v2"):
        history = np.where(valid, np.asarray(single.saved[name]), np.nan)
        high, low = extrema.saved[0][name], extrema.saved[1][name]
        assert high.shape == low.shape == mean.saved[name].shape == (4,)
        np.testing.assert_allclose(high, np.nanmax(history, axis=1), rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(low, np.nanmin(history, axis=1), rtol=1e-11, atol=1e-14)
        np.testing.assert_allclose(mean.saved[name], np.nanmean(history, axis=1), rtol=1e-11)


def test_each_applies_each_reduction_to_its_part():
    """Each((Extrema(), Mean())) on a save value (x, v²) equals the extremes of x and the mean
    of v² over the history that jax.vmap(simulate) saves (member 1 fails: its window only)."""
    devices = _devices(jnp.array([1.0, 1.0, 1.1, 0.9]))
    states = _states(V0)
    sol = simulate_batch(SYSTEM, states, devices, t1=1.0, ts=TS_REDUCE, steps=STEPS,
                         save_fn=lambda t, s, d: (s.x[0], s.v[0] ** 2),
                         reduction=memjax.Each((memjax.Extrema(), memjax.Mean())))
    single = jax.jit(jax.vmap(lambda s, d: simulate(SYSTEM, s, d, t1=1.0, ts=TS_REDUCE,
                                                    steps=STEPS, save_fn=_saved_signals)))(
        states, devices)
    assert sol.status.tolist() == [0, memjax.Status.FIRST_CONSTRAINT, 0, 0]
    valid = np.asarray(single.valid)
    x = np.where(valid, np.asarray(single.saved["x"]), np.nan)
    v2 = np.where(valid, np.asarray(single.saved["v2"]), np.nan)
    (high, low), mean = sol.saved
    np.testing.assert_allclose(high, np.nanmax(x, axis=1), rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(low, np.nanmin(x, axis=1), rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(mean, np.nanmean(v2, axis=1), rtol=1e-11)


@pytest.mark.parametrize("bad, message", [
    (lambda: memjax.Each(()), "non-empty tuple"),
    (lambda: memjax.Each([memjax.Mean()]), "non-empty tuple"),
    (lambda: memjax.Each((memjax.Mean(), jnp.max)), "non-empty tuple"),
    (lambda: simulate_batch(SYSTEM, _states(V0), _devices(jnp.ones(4)), t1=1.0, steps=10,
                            save_fn=lambda t, s, d: s.x[0],
                            reduction=memjax.Each((memjax.Mean(), memjax.Extrema()))),
     "needs a saved value that is a tuple of 2"),
])
def test_each_rejects_bad_input(bad, message):
    with pytest.raises(ValueError, match=message):
        bad()


def test_reduction_gradient_equals_history_gradient():
    """Reverse mode through a reduction (the RMS of the acceleration as the Mean of its
    square) against reverse mode through the saved history, reduced afterwards."""
    states = _states(jnp.array([0.1, 0.12, 0.08]))

    def rms(d_scale, reduce):
        kwargs = dict(save_fn=lambda t, s, d: SYSTEM.accelerations(t, s, d)[0] ** 2)
        if reduce:
            kwargs["reduction"] = memjax.Mean()
        sol = simulate_batch(SYSTEM, states, _devices(d_scale), t1=1.0, ts=TS, steps=STEPS,
                             **kwargs)
        return jnp.sqrt(sol.saved if reduce else jnp.mean(sol.saved, axis=1))

    scales = jnp.array([1.0, 1.05, 0.95])
    value, grad = jax.jit(jax.value_and_grad(lambda s: jnp.sum(rms(s, True))))(scales)
    value_h, grad_h = jax.jit(jax.value_and_grad(lambda s: jnp.sum(rms(s, False))))(scales)
    np.testing.assert_allclose(value, value_h, rtol=1e-12)
    np.testing.assert_allclose(grad, grad_h, rtol=1e-11)
    assert np.all(np.abs(np.asarray(grad)) > 0)


def test_simulate_batch_rejects_a_reduction_that_is_not_one():
    with pytest.raises(ValueError, match="reduction must be a memjax.AbstractReduction"):
        simulate_batch(SYSTEM, _states(V0), _devices(jnp.ones(4)), t1=1.0, steps=10,
                       reduction=jnp.max)


def test_simulate_batch_stage_loop_equals_straight_line_stages(both_paths):
    """unroll=False (the stages as a loop, reverse mode's default) gives the unrolled run."""
    batch, _ = both_paths
    rolled = jax.jit(lambda s, d: simulate_batch(SYSTEM, s, d, t1=1.0, ts=TS, steps=STEPS,
                                                 unroll=False))(
        _states(V0), _devices(jnp.array([1.0, 1.0, 1.1, 0.9])))
    assert rolled.status.tolist() == batch.status.tolist()
    np.testing.assert_array_equal(rolled.t_final, batch.t_final)
    np.testing.assert_allclose(rolled.state.x, batch.state.x, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(rolled.accelerations, batch.accelerations, rtol=1e-11,
                               atol=1e-12)


def test_stage_inputs_and_save_states_stay_materialized_in_the_compiled_loop():
    """On a CPU each unrolled stage input and each interpolated save state goes through a
    conditional (memjax.engine._unrolled.materialized), so that XLA computes it once instead of
    inside every fused kernel that reads it. A predicate that XLA can fold would remove the
    conditional again (and with it the speed): the compiled loop must still hold one
    conditional per stage input (Tsit5: 6) and one per save slot inside the step (1)."""
    if jax.default_backend() != "cpu":
        pytest.skip("the conditional is used on a CPU only")
    states, devices = _states(V0), _devices(jnp.array([1.0, 1.0, 1.1, 0.9]))
    ts = np.linspace(0.0, 1.0, 2 * 20 + 1)  # the step ends and the midpoints of 20 steps
    text = jax.jit(lambda s, d: simulate_batch(SYSTEM, s, d, t1=1.0, ts=ts, steps=20)).lower(
        states, devices).compile().as_text()
    assert text.count(" conditional(") == 6 + 1


def test_simulate_batch_forward_mode_equals_reverse_mode():
    """jax.jacfwd through the lockstep loop (no diffrax adjoint involved; the stages unrolled,
    their inputs materialized by a conditional) against jax.grad with the stages as a loop
    (the default) and unrolled (the conditional transposed)."""
    states = _states(jnp.array([0.1, 0.12, 0.08]))

    def rms_sum(log_scale, unroll=None):
        d_scale = jnp.exp(log_scale) * jnp.array([1.0, 1.05, 0.95])
        sol = simulate_batch(SYSTEM, states, _devices(d_scale), t1=1.0, ts=TS, steps=STEPS,
                             unroll=unroll)
        return jnp.sum(jnp.sqrt(jnp.mean(sol.accelerations[:, :, 0] ** 2, axis=1)))

    forward = jax.jit(jax.jacfwd(rms_sum))(0.0)
    reverse = jax.jit(jax.grad(rms_sum))(0.0)
    reverse_unrolled = jax.jit(jax.grad(lambda x: rms_sum(x, unroll=True)))(0.0)
    np.testing.assert_allclose(forward, reverse, rtol=1e-11)
    np.testing.assert_allclose(reverse_unrolled, reverse, rtol=1e-11)
    assert abs(float(forward)) > 0


def test_simulate_batch_needs_concrete_save_times():
    with pytest.raises(ValueError, match="ts must be concrete"):
        jax.jit(lambda ts: simulate_batch(SYSTEM, _states(V0), _devices(jnp.ones(4)), t1=1.0,
                                          ts=ts, steps=10).t_final)(TS)
    with pytest.raises(ValueError, match=r"ts must lie in \[t0, t1\]"):
        simulate_batch(SYSTEM, _states(V0), _devices(jnp.ones(4)), t1=1.0, steps=10,
                       ts=jnp.array([0.0, 1.5]))


@pytest.mark.parametrize("bad, match", [
    (dict(steps=0), "steps"),
    (dict(formulation="energy"), "formulation"),
    (dict(t1=0.0), "t1 must be greater than t0"),
])
def test_invalid_simulate_batch_arguments(bad, match):
    kwargs = dict(t1=1.0, steps=10) | bad
    with pytest.raises(ValueError, match=match):
        simulate_batch(SYSTEM, _states(V0), _devices(jnp.ones(4)), **kwargs)


def test_simulate_batch_needs_a_common_batch_axis():
    with pytest.raises(ValueError, match="leading batch axis"):
        simulate_batch(SYSTEM, _states(V0), _devices(jnp.ones(3)), t1=1.0, steps=10)


def test_elementwise_batch_falls_back_on_loops(member_inputs):
    """Loops and primitives without an element-wise rule run as jax.vmap of that primitive."""
    x, _, _ = member_inputs

    def member(y):
        total = jax.lax.fori_loop(0, 3, lambda i, c: c * y[0] + jnp.sin(c), y[1])
        scanned = jax.lax.scan(lambda c, v: (c + v, c * v), 0.0, y)[1]
        return jnp.cumsum(y) * total, scanned

    expected = jax.vmap(member)(x)
    batched = elementwise_batch(member, x[0])
    got = jax.jit(lambda a: batched(B, a))(x.T)
    for e, g in zip(expected, got):
        np.testing.assert_allclose(np.moveaxis(np.asarray(g), -1, 0), e, rtol=1e-14)
