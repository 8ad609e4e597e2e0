"""The one jit-compiled entry point: integrate a Lagrangian system with diffrax."""

from __future__ import annotations

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._custom_types import Args, Array, Float, Int, PyTree, Scalar, ScalarLike
from ._failures import failures_at, first_failure_code
from ._problem import check_problem, traced_args
from ._solution import Solution
from ._status import Status
from ._system import AbstractLagrangianSystem, State


def _events(system: AbstractLagrangianSystem, formulation: str, from_ode) -> diffrax.Event:
    """One boolean event that stops a run when it leaves the domain where the model is valid.

    One condition rather than one per cause, so that the state is converted (``from_ode``: the
    mass matrix and its factorisation) once per step; the cause is read afterwards from the
    state at the end of the run (:func:`_status_code`): a boolean event ends the run at the
    end of the step where it became true, which is the state saved as the end of the run.
    """

    def failed(t, y, args, **kwargs):
        return jnp.any(failures_at(system, formulation, from_ode, t, y, args))

    return diffrax.Event(failed)


def _status_code(sol: diffrax.Solution, system, failures) -> Int[Array, ""]:
    """Status of a run; `failures` are the conditions of :func:`failures_at` at its end (the
    first that holds gives the code of a run stopped by the event)."""
    return jnp.where(
        sol.result == diffrax.RESULTS.successful, Status.SUCCESS,
        jnp.where(sol.result == diffrax.RESULTS.event_occurred,
                  first_failure_code(system, failures),
                  jnp.where(sol.result == diffrax.RESULTS.max_steps_reached, Status.MAX_STEPS,
                            Status.SOLVER_FAILED)))


def _window(reached, inside):
    """The valid window of a run: the save times it reached, up to (not including) the first
    one whose state is outside the model's domain."""
    return reached & (jnp.cumsum(reached & ~inside) == 0)


def _masked(tree, valid, fill=jnp.nan):
    """`tree` (leaves with the save times on axis 0) with `fill` outside `valid`."""
    return jax.tree_util.tree_map(
        lambda a: jnp.where(valid.reshape((-1,) + (1,) * (a.ndim - 1)), a, fill), tree)


@eqx.filter_jit
def _simulate(system, state0, args, t0, t1, ts, dt0, rtol, atol, *, solver, max_steps, adjoint,
              stepsize_controller, formulation, with_accelerations, save_fn):
    y0 = system.to_ode(t0, state0, args, formulation)

    # diffrax traces the vector field, the event and the save function several times each (for
    # output shapes, the first step, the loop body). Jitted, each is traced once and reused.
    @jax.jit
    def vector_field(t, y, args):
        return system.ode_rhs(t, y, args, formulation)[0]

    @jax.jit
    def from_ode(t, y, args):
        return system.from_ode(t, y, args, formulation)

    def inside(t, y, state, ok):
        return ~jnp.any(failures_at(system, formulation, from_ode, t, y, args, (state, ok)))

    controller = stepsize_controller
    if controller is None:
        controller = diffrax.PIDController(rtol=rtol, atol=atol)
    event = _events(system, formulation, from_ode)
    if save_fn is None:
        saveat = diffrax.SaveAt(ts=ts, t1=True)
    else:
        # Only what the caller asks for is kept at the save times, evaluated inside the solve,
        # with whether that state is inside the model's domain; the end of the run is saved
        # separately for `final_state`.
        @jax.jit
        def save(t, y, args):
            state, ok = from_ode(t, y, args)
            return save_fn(t, state, args), inside(t, y, state, ok)

        saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts, fn=save),
                                      diffrax.SubSaveAt(t1=True)])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), solver, t0=t0, t1=t1, dt0=dt0, y0=y0, args=args,
        saveat=saveat, stepsize_controller=controller,
        adjoint=adjoint, max_steps=max_steps, event=event, throw=False)

    def finish(t_final, y_end, valid, **saved):
        failures = failures_at(system, formulation, from_ode, t_final, y_end, args)
        final_state, _ = from_ode(t_final, y_end, args)
        return Solution(ts=ts, status=_status_code(sol, system, failures), t_final=t_final,
                        valid=valid, final_state=final_state,
                        num_steps=sol.stats["num_steps"], messages=system.status_messages,
                        **saved)

    if save_fn is not None:
        t_final = sol.ts[1][0]
        # Slots past the end of a failed run hold inf; they go straight into `where`, with no
        # arithmetic on them, so the backward pass stays finite.
        values, inside_at = sol.ys[0]
        valid = _window(ts <= t_final, inside_at)
        y_end = jax.tree_util.tree_map(lambda a: a[0], sol.ys[1])
        return finish(t_final, y_end, valid, state=None, accelerations=None,
                      saved=_masked(values, valid))
    # SaveAt(t1=True) writes the end of the run right after the last reached save time (the
    # slots after it hold inf), so the end time is the largest finite save time.
    t_final = jnp.max(jnp.where(jnp.isfinite(sol.ts), sol.ts, -jnp.inf))
    reached = ts <= t_final
    # Slots past the end of a failed run hold inf. They are replaced by the initial state before
    # any further arithmetic, so that no inf/NaN enters the backward pass (a NaN primal in the
    # unselected branch of a `where` would poison the gradient), and set to NaN at the very end:
    # missing, not zero, with `valid` to mask them.
    ys = jax.tree_util.tree_map(lambda a, a0: jnp.where(
        reached.reshape((-1,) + (1,) * (a0.ndim)), a[:-1], a0), sol.ys, y0)
    states, oks = jax.vmap(lambda t, y: from_ode(t, y, args))(ts, ys)
    valid = _window(reached, jax.vmap(inside)(ts, ys, states, oks))
    acc = None
    if with_accelerations:
        acc = _masked(jax.vmap(lambda t, s: system.accelerations(t, s, args))(ts, states), valid)
    n_reached = jnp.sum(jnp.isfinite(sol.ts)) - 1  # index of the end-of-run save
    y_end = jax.tree_util.tree_map(lambda a: a[n_reached], sol.ys)
    return finish(t_final, y_end, valid, state=_masked(states, valid), accelerations=acc)


def simulate(
    system: AbstractLagrangianSystem,
    state0: State,
    args: Args = None,
    *,
    t1: ScalarLike,
    t0: ScalarLike = 0.0,
    ts: Float[Array, " T"] | None = None,
    solver: diffrax.AbstractSolver | None = None,
    rtol: ScalarLike = 1e-8,
    atol: ScalarLike = 1e-10,
    dt0: ScalarLike | None = None,
    max_steps: int = 100_000,
    adjoint: diffrax.AbstractAdjoint | None = None,
    stepsize_controller: diffrax.AbstractStepSizeController | None = None,
    formulation: str = "momentum",
    accelerations: bool = True,
    steps: int | None = None,
    save_fn: Callable[[Scalar, State, Args], PyTree] | None = None,
) -> Solution:
    """Integrate the equations of motion of ``system`` from ``state0`` (jit-compiled).

    **Arguments:**

    - `system`: an :class:`IntegratedLagrangian` or :class:`ClassicalLagrangian`.
    - `state0`: initial :class:`State` (see ``system.initial_state``).
    - `args`: any PyTree passed to the user's functions (parameters, road, ...).
    - `t1`, `t0`: end and start time.
    - `ts`: save times (default ``[t0, t1]``). Times, tolerances and the numeric leaves of
      `args` are traced, so changing their values does not recompile: Python floats in `args`
      (also inside equinox modules) are turned into arrays first. Python ints and bools in
      `args` stay static (they usually choose structure: an index, a count, a switch), so a
      new value recompiles; pass ``jnp.asarray(n)`` to trace one.
    - `solver`: any diffrax ODE solver (default ``Tsit5()``).
    - `rtol`, `atol`: tolerances of the default ``PIDController``.
    - `dt0`: initial step (``None``: chosen by diffrax; required for a constant step size).
    - `max_steps`: step limit; reaching it gives status ``MAX_STEPS``, not an exception.
    - `adjoint`: diffrax adjoint (default ``RecursiveCheckpointAdjoint``; use
      ``diffrax.ForwardMode()`` for ``jax.jacfwd``).
    - `stepsize_controller`: overrides the ``PIDController`` built from `rtol`/`atol`.
    - `formulation`: integrated method only: ``"momentum"`` (default; ``Π̇ = Q``, second
      derivatives of L̄ only) or ``"force"`` (eq 58 as printed).
    - `accelerations`: also return ``ẍ`` at the save times.
    - `steps`: if given, take exactly this many equal steps from `t0` to `t1`
      (``diffrax.StepTo`` on ``linspace(t0, t1, steps + 1)``) instead of adaptive steps.
      Prefer it to ``ConstantStepSize``: its reverse-mode gradients agree with finite
      differences (see docs/performance.md, "Known upstream behaviour").
    - `save_fn`: if given, ``save_fn(t, state, args) -> PyTree`` is evaluated at the save times
      inside the solve and returned as ``Solution.saved``, and the states are not kept
      (``Solution.state`` and ``Solution.accelerations`` are ``None``). For sweeps that need
      a few signals (e.g. ``system.accelerations(t, state, args)[k]``) at many save times:
      the memory is what `save_fn` returns instead of the whole state, and no second pass
      over the saved states is needed. Like the system's functions it is part of the
      compiled program (pass the same function object to reuse it; data belong in `args`).

    **Returns:**

    A :class:`Solution`. A run never raises on a numerical failure: a singular mass matrix, a
    violated constraint, a non-finite state or the step limit stop it with a status code
    (per member under ``jax.vmap``). Its valid window (``Solution.valid``) ends at the last
    save time whose state is inside the model's domain; the saved values outside it are NaN.
    """
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps must be an integer >= 1 (got {max_steps!r})")
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not isinstance(tol, jax.core.Tracer) and not np.all(np.asarray(tol) > 0):
            raise ValueError(f"{name} must be > 0 (got {tol})")
    args = traced_args(args)
    t0, t1, ts = check_problem(system, state0, formulation, t0, t1, ts, steps, args)
    if steps is not None:
        if stepsize_controller is not None:
            raise ValueError("give either steps or stepsize_controller, not both")
        stepsize_controller = diffrax.StepTo(ts=jnp.linspace(t0, t1, steps + 1))
        dt0 = None
        max_steps = max(max_steps, steps + 1)
    solver = diffrax.Tsit5() if solver is None else solver
    adjoint = diffrax.RecursiveCheckpointAdjoint() if adjoint is None else adjoint
    if dt0 is not None:
        dt0 = jnp.asarray(dt0, dtype=float)
    elif isinstance(stepsize_controller, diffrax.ConstantStepSize):
        raise ValueError("dt0 must be given with a constant step size")
    return _simulate(system, state0, args, t0, t1, ts, dt0, jnp.asarray(rtol, float),
                     jnp.asarray(atol, float), solver=solver, max_steps=max_steps,
                     adjoint=adjoint, stepsize_controller=stepsize_controller,
                     formulation=formulation, with_accelerations=accelerations,
                     save_fn=save_fn)
