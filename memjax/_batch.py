"""A batch of runs in lockstep: one diffrax solve whose state holds every member.

``jax.vmap(simulate)`` batches a whole diffrax solve: every member keeps its own step size
and events, and the while loop of the solve selects, at every step, between the new and the
old value of every member's carry. With equal fixed steps (``steps=``) all members take the
same steps anyway, so :func:`simulate_batch` runs a single solve over the whole batch
instead, with

* the batch as the trailing axis of every array of the ODE state, and
* the vector field evaluated by :func:`memjax._elementwise.elementwise_batch`: the user's
  derived equations of motion for one member, turned into element-wise operations on batch
  vectors (see that module), still derived from the user's L̄ and nothing else.

Per-member failures cannot end the shared solve, so they are handled the way a vectorised
computation handles them: the conditions that end a :func:`memjax.simulate` run (a named
constraint ``g <= 0``, a non-finite state, a mass matrix that is not positive definite) are
checked at the start of every step, and a member for which one holds is frozen there: it
keeps the state at the end of the step in which the condition became true, which is exactly
where the boolean event of :func:`memjax.simulate` ends that run (same ``t_final``, same
status, NaN after it). The other members are not affected: members never mix.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from . import _status
from ._custom_types import Args, Array, Float, PyTree, Scalar
from ._elementwise import elementwise_batch
from ._simulate import Solution, _check_problem, _conditions, _failure_codes, _failures
from ._system import AbstractLagrangianSystem, State
from ._unrolled import Unrolled, unrolled_stages


def _member_functions(system, formulation, save_fn, with_accelerations):
    """Per-member vector field, failure conditions and save function."""

    def from_ode(t, y, args):
        return system.from_ode(t, y, args, formulation)

    def rhs_failed(t, y, args):
        # The right-hand side and whether any condition of `failures` holds, from one state and
        # one factorisation of the mass matrix (the solve of the right-hand side).
        f, ok, state = system._rhs_and_state(t, y, args, formulation)
        return f, jnp.any(_conditions(system, t, y, state, ok, args))

    def failures(t, y, args):
        # The conditions of `memjax._simulate._failures`, in its order.
        return _failures(system, formulation, from_ode, t, y, args)

    def save(t, y, args):
        state, _ = from_ode(t, y, args)
        if save_fn is not None:
            return save_fn(t, state, args)
        if with_accelerations:
            return state, system.accelerations(t, state, args)
        return state, None

    return rhs_failed, failures, save, from_ode


class _Lockstep(diffrax.AbstractSolver):
    """The explicit Runge-Kutta method of `method` on a batch in lockstep (batch as the
    trailing axis of every leaf), its stages unrolled (as :class:`memjax.Unrolled`), with a
    member frozen from the first step *start* at which it has failed.

    This is what a boolean event does to one run in :func:`memjax.simulate` (the run ends at
    the end of the step in which its condition became true, with that step's end state), done
    per member: its state stays at that step end, and the solver state records the time
    (``t_stop``; ``inf`` while it runs). The failure conditions come with every evaluation of
    the vector field (`rhs_failed`), from the same state and mass-matrix factorisation; with a
    first-same-as-last method (Tsit5) the last stage is at the step end, so the check at the
    next step start costs nothing extra.
    """

    method: diffrax.AbstractERK
    rhs_failed: Callable = eqx.field(static=True)  # (t, y, args) -> (ẏ, failed (B,))
    term_structure: ClassVar = diffrax.AbstractTerm

    @property
    def interpolation_cls(self):  # type: ignore[override]
        return self.method.interpolation_cls

    def order(self, terms):
        return self.method.order(terms)

    def init(self, terms, t0, t1, y0, args):
        f0, failed0 = self.rhs_failed(t0, y0, args)
        return f0, failed0, jnp.full(failed0.shape, jnp.inf)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        tab = self.method.tableau
        f0, failed0, t_stop = solver_state
        if tab.fsal:
            # After a jump in the vector field the stored last stage is stale.
            f0, failed0 = lax.cond(made_jump, lambda: self.rhs_failed(t0, y0, args),
                                   lambda: (f0, failed0))
        else:
            f0, failed0 = self.rhs_failed(t0, y0, args)
        alive = ~failed0
        t_stop = jnp.where(alive | (t_stop < jnp.inf), t_stop, t0)
        y1, y_error, dense, (f1, failed1) = unrolled_stages(
            tab, lambda t, y: self.rhs_failed(t, y, args), t0, t1, y0, f0, failed0)
        if not tab.fsal:
            f1, failed1 = self.rhs_failed(t1, y1, args)

        def keep(new, old):
            return jnp.where(alive, new, old)

        # A frozen member keeps its state (and its stored derivative and failure). Its dense
        # output is left as it is: its save times after t_stop are masked with NaN anyway.
        y1 = jax.tree_util.tree_map(keep, y1, y0)
        f1 = jax.tree_util.tree_map(keep, f1, f0)
        failed1 = failed1 | ~alive
        return y1, y_error, dense, (f1, failed1, t_stop), diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return self.rhs_failed(t0, y0, args)[0]


def _first_member(tree):
    return jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(a.shape[1:], a.dtype), tree)


def _to_trailing(tree):
    return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), tree)


def _to_leading(tree):
    return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, -1, 0), tree)


@eqx.filter_jit
def _simulate_batch(system, state0, args, t0, t1, ts, *, steps, solver, formulation, save_fn,
                    with_accelerations, adjoint):
    size = jax.tree_util.tree_leaves(state0)[0].shape[0]
    y0 = jax.vmap(lambda s, a: system.to_ode(t0, s, a, formulation))(state0, args)
    member_rhs_failed, member_failures, member_save, from_ode = _member_functions(
        system, formulation, save_fn, with_accelerations)
    t_ex = jax.ShapeDtypeStruct((), t0.dtype)
    y_ex, args_ex = _first_member(y0), _first_member(args)
    batched_rhs_failed = elementwise_batch(member_rhs_failed, t_ex, y_ex, args_ex)
    batched_failures = elementwise_batch(member_failures, t_ex, y_ex, args_ex)
    batched_save = elementwise_batch(member_save, t_ex, y_ex, args_ex)

    # Jitted so that each is traced once, not once per Runge-Kutta stage and save time.
    @jax.jit
    def rhs_failed(t, y, a):
        return batched_rhs_failed(size, t, y, a)

    @jax.jit
    def save(t, y, a):
        return batched_save(size, t, y, a)

    grid = jnp.linspace(t0, t1, steps + 1)
    saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts, fn=save), diffrax.SubSaveAt(t1=True)],
                            solver_state=True)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: rhs_failed(t, y, a)[0]), _Lockstep(solver, rhs_failed),
        t0=t0, t1=t1, dt0=None,
        y0=_to_trailing(y0), args=_to_trailing(args), saveat=saveat,
        stepsize_controller=diffrax.StepTo(ts=grid), adjoint=adjoint, max_steps=steps + 1,
        throw=False)
    saved = _to_leading(sol.ys[0])  # leaves (T, ..., B) -> (B, T, ...)
    y_end_trailing = jax.tree_util.tree_map(lambda a: a[0], sol.ys[1])
    _, _, t_stop = sol.solver_state
    # A member that failed in the last step has no later step start to record it.
    end_failures = batched_failures(size, t1, y_end_trailing, _to_trailing(args))  # (C, B)
    t_stop = jnp.where((t_stop == jnp.inf) & jnp.any(end_failures, axis=0), t1, t_stop)
    failed_run = t_stop < jnp.inf
    t_final = jnp.where(failed_run, t_stop, t1)
    # The cause: the first condition that holds at the state where the member stopped.
    codes = _failure_codes(system)
    solver_ok = sol.result == diffrax.RESULTS.successful
    status = jnp.where(failed_run, codes[jnp.argmax(end_failures, axis=0)],
                       jnp.where(solver_ok, _status.SUCCESS, _status.SOLVER_FAILED))
    valid = ts[None, :] <= t_final[:, None]

    def mask(a):
        return jnp.where(valid.reshape(valid.shape + (1,) * (a.ndim - 2)), a, jnp.nan)

    saved = jax.tree_util.tree_map(mask, saved)
    y_end = _to_leading(y_end_trailing)
    final_state = jax.vmap(lambda t, y, a: from_ode(t, y, a)[0])(t_final, y_end, args)
    # Steps taken while running (the step at whose start a member was found failed is not).
    num_steps = jnp.round((t_final - t0) / (t1 - t0) * steps).astype(int)
    common = dict(ts=ts, status=status, t_final=t_final, final_state=final_state,
                  num_steps=num_steps, messages=system.status_messages)
    if save_fn is not None:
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
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> Solution:
    """A batch of runs with equal fixed steps, in lockstep (jit-compiled); the fast path.

    The same results as ``jax.vmap`` of :func:`memjax.simulate` with ``steps=steps`` (to
    floating-point rounding), computed as one solve over the whole batch: see
    :mod:`memjax._batch`. Use it for sweeps and studies with fixed steps.

    **Arguments:**

    - `system`: an :class:`~memjax.IntegratedLagrangian` or :class:`~memjax.ClassicalLagrangian`.
    - `state0`, `args`: the batch: every array leaf has a leading batch axis of the same
      length ``B`` (as for ``jax.vmap``).
    - `t1`, `t0`, `ts`: end and start time (the same for all members) and save times
      (default ``[t0, t1]``).
    - `steps`: number of equal steps from `t0` to `t1` (``diffrax.StepTo``).
    - `solver`: an explicit diffrax Runge-Kutta solver (default ``Tsit5()``), run with its
      stages unrolled (as :class:`memjax.Unrolled`: the same method, without diffrax's stage
      buffer, which costs more than the vector field on a large batch).
    - `formulation`, `accelerations`, `save_fn`: as for :func:`memjax.simulate`.
    - `adjoint`: diffrax adjoint (default ``RecursiveCheckpointAdjoint``).

    **Returns:**

    A :class:`~memjax.Solution` whose fields have a leading batch axis (``ts`` is shared).

    **Failures.** As in :func:`memjax.simulate`: a member stops at the end of the step in which
    it left the domain of the model (a named constraint, a non-finite state, a mass matrix
    that is not positive definite): its ``status`` names the cause, ``t_final`` is that step
    end, ``final_state`` the state there, and its saved values after it are NaN. The other
    members run on unaffected.
    """
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1 (got {steps!r})")
    t0, t1, ts = _check_problem(system, state0, formulation, t0, t1, ts, steps)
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
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    return _simulate_batch(system, state0, args, t0, t1, ts, steps=steps, solver=solver,
                           formulation=formulation, save_fn=save_fn,
                           with_accelerations=accelerations, adjoint=adjoint)
