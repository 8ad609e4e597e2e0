"""A batch of runs in lockstep: one fixed-step loop whose state holds every member.

``jax.vmap(simulate)`` batches a whole diffrax solve: every member keeps its own step size
and events, and the while loop of the solve selects, at every step, between the new and the
old value of every member's carry. With equal fixed steps (``steps=``) all members take the
same steps anyway, so :func:`simulate_batch` runs one loop over the whole batch instead, with

* the batch as the trailing axis of every array of the ODE state;
* the vector field evaluated by :func:`memjax._elementwise.elementwise_batch`: the user's
  derived equations of motion for one member, turned into element-wise operations on batch
  vectors (see that module), still derived from the user's L̄ and nothing else;
* diffrax's explicit Runge-Kutta tableau with its stages unrolled
  (:func:`memjax._unrolled.unrolled_stages`) and diffrax's dense output for the save times;
  each stage input and each interpolated save state is computed once into memory, not
  inside every fused kernel that reads it (:func:`memjax._unrolled._materialized`: on the
  shimmy pulse 1.2-1.7x the runs per second, and 3.6 instead of 5.5 s to compile);
* the loop itself a ``lax.scan`` over the steps, with the save times laid out on the steps
  before compiling (each step evaluates its save slots, at constant positions when the save
  grid is aligned with the step grid). On the shimmy model (256 members, 2 CPU devices, 5 s
  pulse, nine signals saved every 1 ms) this loop ran 523-542 runs/s against 322-325 for
  the same steps through ``diffrax.diffeqsolve`` with ``SaveAt(ts=...)`` (measured in one
  process), whose generic step and save loops cost more than the vector field at this
  layout;
* optionally (``reduction=``, :mod:`memjax._reduction`) the saved values folded into a
  summary per member inside the loop, instead of a ``(B, T, ...)`` history.

Per-member failures cannot end the shared loop, so they are handled the way a vectorised
computation handles them: the conditions that end a :func:`memjax.simulate` run (a named
constraint ``g <= 0``, a non-finite state, a mass matrix that is not positive definite) come
with every evaluation of the vector field, and a member for which one holds at a step start is
frozen there: it keeps the state at the end of the step in which the condition became true,
which is exactly where the boolean event of :func:`memjax.simulate` ends that run (same
``t_final``, same status, NaN after it). With a first-same-as-last tableau (Tsit5) the last
stage is at the step end, so the check costs nothing extra. The other members are not
affected: members never mix.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from . import _status
from ._custom_types import Args, Array, Float, PyTree, Scalar
from ._elementwise import elementwise_batch
from ._reduction import AbstractReduction
from ._simulate import Solution, _check_problem, _conditions, _failure_codes, _failures
from ._system import AbstractLagrangianSystem, State
from ._unrolled import Unrolled, _materialized, rolled_stages, unrolled_stages


def _member_functions(system, formulation, save_fn, with_accelerations):
    """Per-member vector field (with its failure flag and the physical state it solved for),
    failure conditions, save function of an ODE state (`save`) and of a physical state
    (`save_state`, for a slot whose state a stage has already solved for), and conversion."""

    def from_ode(t, y, args):
        return system.from_ode(t, y, args, formulation)

    def rhs_failed(t, y, args):
        # The right-hand side, whether any condition of `failures` holds, and the physical
        # state, from one factorisation of the mass matrix (the solve of the right-hand side).
        f, ok, state = system._rhs_and_state(t, y, args, formulation)
        return f, (jnp.any(_conditions(system, t, y, state, ok, args)), state)

    def failures(t, y, args):
        # The conditions of `memjax._simulate._failures`, in its order.
        return _failures(system, formulation, from_ode, t, y, args)

    def save_state(t, state, args):
        if save_fn is not None:
            return save_fn(t, state, args)
        if with_accelerations:
            return state, system.accelerations(t, state, args)
        return state, None

    def save(t, y, args):
        return save_state(t, from_ode(t, y, args)[0], args)

    return rhs_failed, failures, save, save_state, from_ode


def _in_reverse_mode(tree) -> bool:
    """Whether a leaf of `tree` carries the tracer of JAX's reverse mode (``jax.grad`` and
    ``jax.vjp`` linearize their function; forward mode, ``jax.jvp``/``jax.jacfwd``, has its
    own tracer), looking through other transformations' tracers (``vmap``)."""
    for leaf in jax.tree_util.tree_leaves(tree):
        seen = 0
        while isinstance(leaf, jax.core.Tracer) and seen < 32:
            if type(leaf).__name__ == "LinearizeTracer":
                return True
            # A batching tracer holds the value it maps over; a jit tracer holds nothing.
            leaf = getattr(leaf, "val", None)
            seen += 1
    return False


def _first_member(tree):
    return jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(a.shape[1:], a.dtype), tree)


def _to_trailing(tree):
    return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), tree)


def _to_leading(tree):
    return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), tree)


class _Slots(NamedTuple):
    thetas: tuple | None  # the K slot positions of every step, if they are the same
    table: np.ndarray | None  # else (steps, K): the slot positions of each step
    k: int  # slots per step
    index: np.ndarray | None  # position of each save time in the loop's order (None: same)
    counts: np.ndarray | None  # (steps,) save times per step (None: K in every step)
    initial: int  # how many save times are t0 (taken from the initial state)


def _save_slots(t0: float, t1: float, ts: np.ndarray, steps: int) -> _Slots:
    """Where each save time falls in the grid of `steps` equal steps from `t0` to `t1`.

    A save time ``s`` in ``(t_i, t_{i+1}]`` is taken in step ``i`` at ``θ = (s − t_i)/h`` by
    the step's dense output; ``s = t0`` is the initial state. Every step evaluates the same
    number of save slots ``K`` (the most any step has); if every step has its save times at
    the same positions (a save grid aligned with the step grid, the usual case) the positions
    are constants of the compiled step (``thetas``), else they are read per step from a
    ``(steps, K)`` table, and a step with fewer save times than ``K`` evaluates unused slots
    (at ``θ = 0``; ``counts`` says how many are used). ``index[j]`` is the position of save
    time ``j`` in ``[initial state, step 0 slot 0, ..., step 0 slot K-1, step 1 slot 0, ...]``,
    or ``None`` where that is the order of `ts`.
    """
    grid = np.linspace(t0, t1, steps + 1)
    at_start = ts == t0
    step = np.clip(np.searchsorted(grid, ts, side="left") - 1, 0, steps - 1)
    theta = np.clip((ts - grid[step]) / (grid[step + 1] - grid[step]), 0.0, 1.0)
    inner = np.flatnonzero(~at_start)
    slot = np.zeros(ts.shape, int)
    counts = np.zeros(steps, int)
    for j in inner[np.argsort(ts[inner], kind="stable")]:
        slot[j] = counts[step[j]]
        counts[step[j]] += 1
    k = int(counts.max()) if inner.size else 0
    index = np.where(at_start, 0, 1 + step * k + slot)
    table = np.zeros((steps, k))
    table[step[inner], slot[inner]] = theta[inner]
    regular = k > 0 and np.all(counts == k) and np.allclose(table, table[0], rtol=0, atol=1e-9)
    if np.array_equal(index, np.arange(1 + steps * k)):
        index = None  # the save times are in the order the loop produces them
    initial = int(np.count_nonzero(at_start))
    if regular or k == 0:
        return _Slots(tuple(float(v) for v in table[0]) if k else (), None, k, index, None,
                      initial)
    return _Slots(None, table, k, index, counts, initial)


def _dense_weights(interpolation_cls, stages: int, theta: float):
    """Weights ``(w_y0, w_y1, w_k)`` with which `interpolation_cls` (a diffrax dense output
    built from ``y0``, ``y1`` and the stage increments ``k``) gives the state at ``θ`` of a
    step: ``y(θ) = w_y0 y0 + w_y1 y1 + Σ_i w_k[i] k_i``, or ``None`` if it is not that linear
    map (checked at a random point, with a step length other than the unit one the weights
    are found with).

    Found at trace time from the interpolation itself, so that a save slot at a constant
    position is a handful of multiply-adds that XLA fuses into the save, instead of the
    interpolation's polynomial in θ and product with the stacked stages (measured on the
    shimmy pulse at batch 256, best of 4 runs in alternating processes on a noisy 2-core
    machine: 510-536 against 449-488 runs/s).
    """

    def at(y0, y1, k, dt=1.0):
        interp = interpolation_cls(t0=jnp.asarray(0.0), t1=jnp.asarray(dt), y0=jnp.asarray(y0),
                                   y1=jnp.asarray(y1), k=jnp.asarray(k))
        return float(interp.evaluate(jnp.asarray(theta * dt)))

    try:
        with jax.ensure_compile_time_eval():
            eye = np.eye(stages)
            w_y0, w_y1 = at(1.0, 0.0, np.zeros(stages)), at(0.0, 1.0, np.zeros(stages))
            w_k = [at(0.0, 0.0, eye[i]) for i in range(stages)]
            rng = np.random.default_rng(0)
            y0, y1, k = rng.normal(), rng.normal(), rng.normal(size=stages)
            direct = at(y0, y1, k, dt=0.37)
    except Exception:  # an interpolation of another form: evaluated as it is, in the loop
        return None
    combined = w_y0 * y0 + w_y1 * y1 + float(np.dot(w_k, k))
    if not np.isclose(direct, combined, rtol=1e-12, atol=1e-12):
        return None
    return w_y0, w_y1, tuple(w_k)


def _weighted(y0, y1, ks, weights):
    """``w_y0 y0 + w_y1 y1 + Σ w_k[i] k_i`` over PyTrees, skipping zero weights."""
    w_y0, w_y1, w_k = weights
    terms = [(w, k) for w, k in zip(w_k, ks) if w != 0.0]

    def leaf(a, b, *kl):
        out = w_y0 * a if w_y0 != 1.0 else a
        if w_y1 != 0.0:
            out = out + w_y1 * b
        for (w, _), k in zip(terms, kl):
            out = out + w * k
        return out

    return jax.tree_util.tree_map(leaf, y0, y1, *[k for _, k in terms])


def _lockstep(rhs_failed, save, save_state, update, tableau, interpolation_cls, t0, t1, steps,
              y0, args, slots, acc0, checkpoint, unroll):
    """The fixed-step loop of :func:`simulate_batch` (a ``lax.scan`` over the steps).

    `save(t, y, args)` takes an ODE state, `save_state(t, state, args)` the physical state that
    `rhs_failed` returns with the vector field. Returns the end state, ``t_stop`` per member
    (``inf`` while it runs), and either the save
    values at the slots of every step, leaves ``(steps, B, K, ...)`` (`update` None), or the
    accumulator `acc0` with the save values of the steps folded in by `update`.
    """
    thetas, table, k = slots.thetas, slots.table, slots.k
    h = (t1 - t0) / steps
    table = None if table is None else jnp.asarray(table)
    counts = None if slots.counts is None else jnp.asarray(slots.counts)
    stages = len(tableau.c) + 1
    weights = ({} if thetas is None else
               {theta: _dense_weights(interpolation_cls, stages, theta) for theta in thetas})

    # The physical state that each vector field evaluation finds on the way (the velocities
    # solved from the mass matrix): the state at the step end comes with the last stage of
    # a first-same-as-last tableau, for the save slot there.
    state_ex = jax.eval_shape(rhs_failed, t0, y0, args)[1][1]
    no_state = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), state_ex)

    def step(carry):
        i, y_a, f_a, failed_a, t_stop, acc = carry
        # The grid of diffrax.StepTo(jnp.linspace(t0, t1, steps + 1)), from the step counter
        # (a time read from an array by index in the loop measured 2.5x slower on the CPU).
        t_a = t0 + i * h
        t_b = jnp.where(i + 1 == steps, t1, t0 + (i + 1) * h)
        alive = ~failed_a
        t_stop = jnp.where(alive | (t_stop < jnp.inf), t_stop, t_a)
        # Unrolled, each stage input is computed once into memory (on a CPU) instead of inside
        # every kernel of the vector field that reads it (see _unrolled._materialized); rolled,
        # the stage loop's buffer does that already.
        stages_fn = (functools.partial(unrolled_stages, materialize=True) if unroll
                     else rolled_stages)
        y_b, _, dense, (f_b, (failed_b, state_b)) = stages_fn(
            tableau, lambda t, y: rhs_failed(t, y, args), t_a, t_b, y_a, f_a,
            (failed_a, no_state))
        if not tableau.fsal:
            f_b, (failed_b, state_b) = rhs_failed(t_b, y_b, args)
        interpolation = interpolation_cls(t0=t_a, t1=t_b, **dense)
        ks = [jax.tree_util.tree_map(lambda k: k[j], dense["k"]) for j in range(stages)]

        def saved_at(theta):
            """The save values at the slot at θ of this step."""
            t = t_a + theta * h
            if table is not None:  # θ read from the table: a traced value
                return save(t, interpolation.evaluate(t), args)
            if theta == 1.0:
                # The step end: the step's end state itself, which the dense output
                # reproduces to rounding there, with the physical state that the last stage
                # solved for (the mass matrix is not factored again there; on the shimmy
                # pulse at batch 256, both builds in one process, alternating runs: 555
                # against 547, and in a second comparison 569-592 against 536-553 runs/s).
                return save_state(t_b, state_b, args)
            w = weights[theta]
            if w is None:
                return save(t, interpolation.evaluate(t), args)
            # The interpolated state, computed once for the kernels of the save function (the
            # predicate from the step's own times: XLA folds one made of constants, and the
            # conditional with it).
            y_theta = _materialized(_weighted(dense["y0"], dense["y1"], ks, w), t_b > t_a)
            return save(t, y_theta, args)

        positions = thetas if table is None else [table[i, j] for j in range(k)]
        # A frozen member's dense output is left as it is: its save times after t_stop are
        # masked with NaN anyway.
        saved = [saved_at(theta) for theta in positions]
        if update is not None:
            # Fold the slots in, in time order; only a running member's save times in this
            # step are reached (a member found failed at t_a stopped there), and only the
            # used slots of a step are save times.
            for j, value in enumerate(saved):
                take = alive if counts is None else alive & (j < counts[i])
                acc = jax.tree_util.tree_map(lambda new, old: jnp.where(take, new, old),
                                             update(acc, value), acc)
            saved = None
        elif saved:
            # Batch first already here, (B, K, ...): the transpose of the whole saved history
            # to the (B, T, ...) of a Solution afterwards then moves blocks of K values, not
            # single values (measured on the shimmy pulse: 54 instead of 167 ms per 256 runs).
            saved = jax.tree_util.tree_map(lambda *s: jnp.moveaxis(jnp.stack(s), -1, 0), *saved)
        else:
            saved = None

        def keep(new, old):
            return jnp.where(alive, new, old)

        # A frozen member keeps its state (and its stored derivative and failure).
        y_b = jax.tree_util.tree_map(keep, y_b, y_a)
        f_b = jax.tree_util.tree_map(keep, f_b, f_a)
        return (i + 1, y_b, f_b, failed_b | ~alive, t_stop, acc), saved

    if checkpoint:
        # Reverse mode stores each step's start (a few numbers per member) and recomputes the
        # step; prevent_cse=False is safe (and faster) inside a scan.
        step = jax.checkpoint(step, prevent_cse=False)
    f0, (failed0, _) = rhs_failed(t0, y0, args)
    t_stop0 = jnp.full(failed0.shape, jnp.inf, dtype=h.dtype)
    carry0 = (jnp.asarray(0), y0, f0, failed0, t_stop0, acc0)
    (_, y_end, _, _, t_stop, acc), saved = lax.scan(lambda c, _: step(c), carry0, None,
                                                    length=steps)
    return y_end, t_stop, (saved if update is None else acc)


@eqx.filter_jit
def _simulate_batch(system, state0, args, t0, t1, ts, slots, *, steps, solver, formulation,
                    save_fn, with_accelerations, reduction, checkpoint, unroll):
    size = jax.tree_util.tree_leaves(state0)[0].shape[0]
    y0 = jax.vmap(lambda s, a: system.to_ode(t0, s, a, formulation))(state0, args)
    member_rhs_failed, member_failures, member_save, member_save_state, from_ode = (
        _member_functions(system, formulation, save_fn, with_accelerations))
    t_ex = jax.ShapeDtypeStruct((), t0.dtype)
    y_ex, args_ex = _first_member(y0), _first_member(args)
    batched_rhs_failed = elementwise_batch(member_rhs_failed, t_ex, y_ex, args_ex)
    batched_failures = elementwise_batch(member_failures, t_ex, y_ex, args_ex)
    batched_save = elementwise_batch(member_save, t_ex, y_ex, args_ex)
    state_ex = jax.eval_shape(lambda t, y, a: from_ode(t, y, a)[0], t_ex, y_ex, args_ex)
    batched_save_state = elementwise_batch(member_save_state, t_ex, state_ex, args_ex)

    # Jitted so that each is traced once, not once per Runge-Kutta stage and save slot.
    def once(batched):
        return jax.jit(lambda t, y, a: batched(size, t, y, a))

    rhs_failed, save, save_state = map(once, (batched_rhs_failed, batched_save,
                                              batched_save_state))
    y0_t, args_t = _to_trailing(y0), _to_trailing(args)
    first_t = save(t0, y0_t, args_t)
    if reduction is None:
        update, acc0 = None, None
    else:
        # The reduction is written for one member: mapped over the trailing batch axis.
        update = jax.vmap(reduction.update, in_axes=-1, out_axes=-1)
        acc0 = jax.vmap(reduction.init, in_axes=-1, out_axes=-1)(first_t)
        for _ in range(slots.initial):  # save times at t0: the initial state, always reached
            acc0 = update(acc0, first_t)
    y_end_trailing, t_stop, saved = _lockstep(
        rhs_failed, save, save_state, update, solver.tableau, solver.interpolation_cls, t0, t1,
        steps, y0_t, args_t, slots, acc0, checkpoint, unroll)
    if reduction is not None:
        saved = _to_leading(jax.vmap(reduction.finish, in_axes=-1, out_axes=-1)(saved))
    else:
        # All save values, leaves (B, 1 + steps K, ...): the initial state's, then the slots
        # of every step (see _save_slots); then picked in the order of ts, unless that is
        # this order.
        k, index = slots.k, slots.index
        first = _to_leading(first_t)

        def history(a, s):
            s = jnp.moveaxis(s, 0, 1)  # (B, steps, K, ...)
            return jnp.concatenate([a[:, None], s.reshape((size, steps * k) + s.shape[3:])],
                                   axis=1)

        saved = (jax.tree_util.tree_map(lambda a: a[:, None], first) if saved is None
                 else jax.tree_util.tree_map(history, first, saved))
        if index is not None:
            saved = jax.tree_util.tree_map(lambda a: jnp.take(a, index, axis=1), saved)
    # A member that failed in the last step has no later step start to record it.
    end_failures = batched_failures(size, t1, y_end_trailing, args_t)  # (C, B)
    t_stop = jnp.where((t_stop == jnp.inf) & jnp.any(end_failures, axis=0), t1, t_stop)
    failed_run = t_stop < jnp.inf
    t_final = jnp.where(failed_run, t_stop, t1)
    # The cause: the first condition that holds at the state where the member stopped.
    codes = _failure_codes(system)
    status = jnp.where(failed_run, codes[jnp.argmax(end_failures, axis=0)], _status.SUCCESS)
    valid = ts[None, :] <= t_final[:, None]

    def mask(a):
        return jnp.where(valid.reshape(valid.shape + (1,) * (a.ndim - 2)), a, jnp.nan)

    if reduction is None:
        saved = jax.tree_util.tree_map(mask, saved)
    y_end = _to_leading(y_end_trailing)
    final_state = jax.vmap(lambda t, y, a: from_ode(t, y, a)[0])(t_final, y_end, args)
    # Steps taken while running (the step at whose start a member was found failed is not).
    num_steps = jnp.round((t_final - t0) / (t1 - t0) * steps).astype(int)
    common = dict(ts=ts, status=status, t_final=t_final, final_state=final_state,
                  num_steps=num_steps, messages=system.status_messages)
    if save_fn is not None or reduction is not None:
        return Solution(state=None, accelerations=None, saved=saved, **common)
    states, acc = saved
    return Solution(state=states, accelerations=acc, **common)


def simulate_batch(
    system: AbstractLagrangianSystem,
    state0: State,
    args: Args = None,
    *,
    t1: float,
    steps: int,
    t0: float = 0.0,
    ts: Float[Array, " T"] | None = None,
    solver: diffrax.AbstractSolver | None = None,
    formulation: str = "momentum",
    accelerations: bool = True,
    save_fn: Callable[[Scalar, State, Args], PyTree] | None = None,
    reduction: AbstractReduction | None = None,
    checkpoint: bool = True,
    unroll: bool | None = None,
) -> Solution:
    """A batch of runs with equal fixed steps, in lockstep (jit-compiled); the fast path.

    The same results as ``jax.vmap`` of :func:`memjax.simulate` with ``steps=steps`` (to
    floating-point rounding), computed as one fixed-step loop over the whole batch: see
    :mod:`memjax._batch`. Use it for sweeps and studies with fixed steps.

    **Arguments:**

    - `system`: an :class:`~memjax.IntegratedLagrangian` or :class:`~memjax.ClassicalLagrangian`.
    - `state0`, `args`: the batch: every array leaf has a leading batch axis of the same
      length ``B`` (as for ``jax.vmap``).
    - `t1`, `t0`, `ts`: end and start time (the same for all members) and save times in
      ``[t0, t1]`` (default ``[t0, t1]``), all concrete values (not traced): the save times
      are laid out on the steps when the loop is compiled. Each save time is taken from the
      dense output of the step it falls in, as ``diffrax.SaveAt(ts=...)`` does.
    - `steps`: number of equal steps from `t0` to `t1` (the grid of
      ``diffrax.StepTo(jnp.linspace(t0, t1, steps + 1))``).
    - `solver`: an explicit diffrax Runge-Kutta solver (default ``Tsit5()``), run with its
      stages unrolled (as :class:`memjax.Unrolled`: the same method, without diffrax's stage
      buffer, which costs more than the vector field on a large batch).
    - `formulation`, `accelerations`, `save_fn`: as for :func:`memjax.simulate`.
    - `reduction`: a :class:`memjax.AbstractReduction` (e.g. :class:`memjax.Extrema`,
      :class:`memjax.Mean`): fold the saved values (what `save_fn` returns, else
      ``(state, accelerations)``) of the save times each run reached into one result per
      member inside the loop, instead of keeping their history. ``Solution.saved`` is then
      that result (leading batch axis), and ``state`` and ``accelerations`` are ``None``.
    - `checkpoint`: in reverse mode, store only the state at every step start and recompute
      the step (default; memory ``steps × state size`` per member) instead of every
      intermediate value of every step. Forward mode (``jax.jvp``, ``jax.jacfwd``) works
      either way.
    - `unroll`: run the Runge-Kutta stages as straight-line code (``True``: the fastest forward
      run, and forward mode, ``jax.jvp``/``jax.jacfwd``) or as a loop over the stages
      (``False``: one copy of the vector field's adjoint in the program, so reverse mode
      compiles faster; see :func:`memjax._unrolled.rolled_stages`). The default ``None``
      unrolls except in reverse mode (when `state0` or `args` hold the tracers of
      ``jax.grad``/``jax.vjp``); inside a ``jax.jit`` that is differentiated from outside that
      cannot be seen, so pass ``unroll=False`` there. On the shimmy pulse's gradient (64
      members) unrolled stages compiled in 19.5 against 12.1 s and ran in 1.76 against
      2.06 s (benchmark runs minutes apart): a compile time at the limit that the benchmark
      sets (20 s) for 15 % less run time. The results are the same to rounding either way.

    **Returns:**

    A :class:`~memjax.Solution` whose fields have a leading batch axis (``ts`` is shared).
    With a `reduction`, its ``saved`` is the reduction's result.

    **Failures.** As in :func:`memjax.simulate`: a member stops at the end of the step in which
    it left the domain of the model (a named constraint, a non-finite state, a mass matrix
    that is not positive definite): its ``status`` names the cause, ``t_final`` is that step
    end, ``final_state`` the state there, and its saved values after it are NaN. The other
    members run on unaffected.
    """
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1 (got {steps!r})")
    times = {"t0": t0, "t1": t1, "ts": ts}
    traced = [name for name, v in times.items() if isinstance(v, jax.core.Tracer)]
    if traced:
        raise ValueError(f"{', '.join(traced)} must be concrete (NumPy arrays or numbers, not "
                         "traced inside jax.jit): simulate_batch lays the save times out on "
                         "the steps when it compiles the loop")
    t0_f, t1_f = float(np.asarray(t0)), float(np.asarray(t1))
    ts_np = np.array([t0_f, t1_f]) if ts is None else np.asarray(ts, dtype=float)
    t0, t1, _ = _check_problem(system, state0, formulation, t0, t1, ts_np, steps)
    if ts_np.size and not (ts_np.min() >= t0_f and ts_np.max() <= t1_f):
        raise ValueError(f"ts must lie in [t0, t1] = [{t0_f}, {t1_f}] (got values from "
                         f"{ts_np.min()} to {ts_np.max()})")
    leaves = jax.tree_util.tree_leaves((state0, args))
    sizes = {jnp.shape(leaf)[0] if jnp.ndim(leaf) else None for leaf in leaves}
    if len(sizes) != 1 or None in sizes:
        raise ValueError("every array leaf of state0 and args must have a leading batch axis "
                         f"of the same length (got leading sizes {sorted(map(str, sizes))})")
    solver = diffrax.Tsit5() if solver is None else solver
    if isinstance(solver, Unrolled):
        solver = solver.solver
    if not isinstance(solver, diffrax.AbstractERK):
        raise ValueError(f"solver must be an explicit diffrax Runge-Kutta solver "
                         f"(diffrax.AbstractERK, e.g. Tsit5()), got {type(solver).__name__}")
    if reduction is not None and not isinstance(reduction, AbstractReduction):
        raise ValueError(f"reduction must be a memjax.AbstractReduction (e.g. memjax.Extrema()) "
                         f"or None, got {type(reduction).__name__}")
    if unroll is None:
        unroll = not _in_reverse_mode((state0, args))
    slots = _save_slots(t0_f, t1_f, ts_np, steps)
    return _simulate_batch(system, state0, args, t0, t1, ts_np, slots, steps=steps, solver=solver,
                           formulation=formulation, save_fn=save_fn,
                           with_accelerations=accelerations, reduction=reduction,
                           checkpoint=bool(checkpoint), unroll=bool(unroll))
