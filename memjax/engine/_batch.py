"""A batch of runs in lockstep: :func:`simulate_batch`, the fast path for fixed-step studies.

``jax.vmap(simulate)`` batches a whole diffrax solve: every member keeps its own step size and
events, and the solve's while loop selects between the new and the old value of every
member's carry at every step. With equal fixed steps all members take the same steps anyway,
so :func:`simulate_batch` runs one loop over the whole batch instead (:mod:`._lockstep`), with
the batch as the trailing axis of every array and the user's derived equations of motion for
one member evaluated as element-wise operations on batch vectors
(:func:`memjax.elementwise_batch`), still derived from L̄ and nothing else.
"""

from __future__ import annotations

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _lockstep
from ._custom_types import Args, Array, Float, PyTree, Scalar
from ._elementwise import elementwise_batch
from ._failures import failure_conditions, failures_at, first_failure_code
from ._jax_compat import in_reverse_mode
from ._problem import check_problem
from ._reduction import AbstractReduction
from ._slots import save_slots
from ._solution import Solution
from ._status import Status
from ._system import AbstractLagrangianSystem, State
from ._unrolled import Unrolled


def _member_functions(system, formulation, save_fn, with_accelerations):
    """The per-member functions of the loop: the vector field with its domain check and the
    physical state it solved for (`rhs_failed`), the failure conditions (`failures`), the save
    value of an ODE state with whether it is inside the domain (`save`), the save value of a
    physical state (`save_state`, for a slot whose state a stage solved for already), and the
    conversion of an ODE state (`from_ode`)."""

    def from_ode(t, y, args):
        return system.from_ode(t, y, args, formulation)

    def rhs_failed(t, y, args):
        # The right-hand side, whether any condition that ends a run holds, and the physical
        # state, from one factorisation of the mass matrix (the solve of the right-hand side).
        f, ok, state = system.rhs_and_state(t, y, args, formulation)
        return f, (jnp.any(failure_conditions(system, t, y, state, ok, args)), state)

    def failures(t, y, args):
        return failures_at(system, formulation, from_ode, t, y, args)

    def save_state(t, state, args):
        if save_fn is not None:
            return save_fn(t, state, args)
        if with_accelerations:
            return state, system.accelerations(t, state, args)
        return state, None

    def save(t, y, args):
        state, ok = from_ode(t, y, args)
        inside = ~jnp.any(failures_at(system, formulation, from_ode, t, y, args, (state, ok)))
        return save_state(t, state, args), inside

    return rhs_failed, failures, save, save_state, from_ode


def _first_member(tree):
    return jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(a.shape[1:], a.dtype), tree)


def _to_trailing(tree):
    return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), tree)


def _to_leading(tree):
    return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), tree)


def _history(first, saved, slots, size, steps):
    """All save values in the order of ``ts``, leaves ``(B, T, ...)``: the initial state's
    (`first`, leaves ``(B, ...)``), then the slots of every step (`saved`, leaves
    ``(steps, B, K, ...)``; see ``save_slots`` in memjax/engine/_slots.py)."""
    k, index = slots.k, slots.index

    def leaf(a, s):
        s = jnp.moveaxis(s, 0, 1)  # (B, steps, K, ...)
        return jnp.concatenate([a[:, None], s.reshape((size, steps * k) + s.shape[3:])],
                               axis=1)

    history = (jax.tree_util.tree_map(lambda a: a[:, None], first) if saved is None
               else jax.tree_util.tree_map(leaf, first, saved))
    if index is not None:
        history = jax.tree_util.tree_map(lambda a: jnp.take(a, index, axis=1), history)
    return history


@eqx.filter_jit
def _simulate_batch(system, state0, args, t0, t1, ts, slots, *, steps, solver, formulation,
                    save_fn, with_accelerations, reduction, checkpoint, unroll):
    size = jax.tree_util.tree_leaves(state0)[0].shape[0]
    y0 = jax.vmap(lambda s, a: system.to_ode(t0, s, a, formulation))(state0, args)
    member_rhs_failed, member_failures, member_save, member_save_state, from_ode = (
        _member_functions(system, formulation, save_fn, with_accelerations))
    t_ex = jax.ShapeDtypeStruct((), t0.dtype)
    y_ex, args_ex = _first_member(y0), _first_member(args)
    state_ex = jax.eval_shape(lambda t, y, a: from_ode(t, y, a)[0], t_ex, y_ex, args_ex)

    # Jitted so that each is traced once, not once per Runge-Kutta stage and save slot.
    def batched(fn, *examples):
        batched_fn = elementwise_batch(fn, *examples)
        return jax.jit(lambda t, y, a: batched_fn(size, t, y, a))

    rhs_failed = batched(member_rhs_failed, t_ex, y_ex, args_ex)
    failures = batched(member_failures, t_ex, y_ex, args_ex)
    save = batched(member_save, t_ex, y_ex, args_ex)
    save_state = batched(member_save_state, t_ex, state_ex, args_ex)
    y0_t, args_t = _to_trailing(y0), _to_trailing(args)
    first_value, first_inside = save(t0, y0_t, args_t)
    if reduction is None:
        update, acc0 = None, None
    else:
        # The reduction is written for one member: mapped over the trailing batch axis.
        update = jax.vmap(reduction.update, in_axes=-1, out_axes=-1)
        acc0 = jax.vmap(reduction.init, in_axes=-1, out_axes=-1)(first_value)
        for _ in range(slots.initial):  # save times at t0: the initial state
            acc0 = jax.tree_util.tree_map(lambda new, old: jnp.where(first_inside, new, old),
                                          update(acc0, first_value), acc0)
    # Save times at t0 are the initial state's: in the window if it is inside the domain.
    left0 = (~first_inside) if slots.initial else jnp.zeros(size, bool)
    taken0 = jnp.where(first_inside, slots.initial, 0)
    loop = _lockstep.Loop(rhs_failed=rhs_failed, save=save, save_state=save_state,
                          update=update, tableau=solver.tableau,
                          interpolation_cls=solver.interpolation_cls, t0=t0, t1=t1,
                          steps=steps, slots=slots, unroll=unroll)
    y_end_t, t_stop, taken, saved = _lockstep.run(loop, y0_t, args_t, acc0, left0, taken0,
                                                  checkpoint)
    # A member that failed in the last step has no later step start to record it.
    end_failures = failures(t1, y_end_t, args_t)  # (C, B)
    t_stop = jnp.where((t_stop == jnp.inf) & jnp.any(end_failures, axis=0), t1, t_stop)
    failed_run = t_stop < jnp.inf
    t_final = jnp.where(failed_run, t_stop, t1)
    # The cause: the first condition that holds at the state where the member stopped.
    status = jnp.where(failed_run, first_failure_code(system, end_failures), Status.SUCCESS)
    reached = ts[None, :] <= t_final[:, None]
    if reduction is not None:
        saved = _to_leading(jax.vmap(reduction.finish, in_axes=-1, out_axes=-1)(saved))
        # The window the loop folded in: the member's first `taken` save times in time order.
        rank = jnp.argsort(jnp.argsort(ts, stable=True), stable=True)
        valid = reached & (rank[None, :] < taken[:, None])
    else:
        values, inside = _history((_to_leading(first_value), first_inside), saved, slots,
                                  size, steps)
        valid = reached & (jnp.cumsum(reached & ~inside, axis=1) == 0)
        saved = jax.tree_util.tree_map(
            lambda a: jnp.where(valid.reshape(valid.shape + (1,) * (a.ndim - 2)), a, jnp.nan),
            values)
    y_end = _to_leading(y_end_t)
    final_state = jax.vmap(lambda t, y, a: from_ode(t, y, a)[0])(t_final, y_end, args)
    # Steps taken while running (the step at whose start a member was found failed is not).
    num_steps = jnp.round((t_final - t0) / (t1 - t0) * steps).astype(int)
    common = dict(ts=ts, status=status, t_final=t_final, valid=valid, final_state=final_state,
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
    floating-point rounding, failures and valid windows included), computed as one
    fixed-step loop over the whole batch (docs/performance.md says how). Use it for sweeps
    and studies with fixed steps.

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
      compiles faster, and runs somewhat slower). The default ``None`` unrolls except in
      reverse mode (when `state0` or `args` hold the tracers of ``jax.grad``/``jax.vjp``);
      inside a ``jax.jit`` that is differentiated from outside that cannot be seen, so pass
      ``unroll=False`` there. The results are the same to rounding either way.

    **Returns:**

    A :class:`~memjax.Solution` whose fields have a leading batch axis (``ts`` is shared).
    With a `reduction`, its ``saved`` is the reduction's result.

    **Failures.** As in :func:`memjax.simulate`: a member stops at the end of the step in which
    it left the domain of the model (a non-finite state, a named constraint, a mass matrix
    that is not positive definite): its ``status`` names the cause, ``t_final`` is that step
    end, ``final_state`` the state there, its valid window (``Solution.valid``) ends at the
    last save time whose state is inside the domain, and its saved values outside the window
    are NaN (a reduction folds in only the window). The other members run on unaffected.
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
    leaves = jax.tree_util.tree_leaves((state0, args))
    sizes = {jnp.shape(leaf)[0] if jnp.ndim(leaf) else None for leaf in leaves}
    if len(sizes) != 1 or None in sizes:
        raise ValueError("every array leaf of state0 and args must have a leading batch axis "
                         f"of the same length (got leading sizes {sorted(map(str, sizes))})")
    t0, t1, _ = check_problem(system, state0, formulation, t0, t1, ts_np, steps, args,
                              batched=True)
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
        unroll = not in_reverse_mode((state0, args))
    slots = save_slots(t0_f, t1_f, ts_np, steps)
    return _simulate_batch(system, state0, args, t0, t1, ts_np, slots, steps=steps, solver=solver,
                           formulation=formulation, save_fn=save_fn,
                           with_accelerations=accelerations, reduction=reduction,
                           checkpoint=bool(checkpoint), unroll=bool(unroll))
