"""The one jit-compiled entry point: integrate a Lagrangian system with diffrax."""

from __future__ import annotations

from collections.abc import Callable

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from . import _status
from ._custom_types import Args, Array, Float, Int, PyTree, Scalar, ScalarLike
from ._system import AbstractLagrangianSystem, IntegratedLagrangian, State


class Solution(eqx.Module):
    """What :func:`simulate` returns (one run, or a batch of runs under ``jax.vmap``).

    **Fields:**

    - `ts`: save times, shape ``(T,)``.
    - `state`: :class:`State` with arrays of shape ``(T, n)``; entries after the run stopped
      (``ts > t_final``, only on a failed run) are NaN, never stale values. ``None`` when
      :func:`simulate` was given a `save_fn`.
    - `accelerations`: ``ẍ`` at the save times, shape ``(T, n)`` (``None`` if not requested,
      or with a `save_fn`).
    - `status`: integer code, ``0`` on success; see :attr:`messages`.
    - `t_final`: the time at which the run stopped (``t1`` on success).
    - `final_state`: the :class:`State` at `t_final` (on a failed run: where it stopped).
    - `num_steps`: accepted + rejected solver steps.
    - `messages`: status messages indexed by code.
    - `saved`: what `save_fn` returned at the save times, each leaf of shape ``(T, ...)``, NaN
      after the run stopped (``None`` without a `save_fn`).
    """

    ts: Float[Array, "... T"]
    state: State | None
    accelerations: Float[Array, "... T n"] | None
    status: Int[Array, "*batch"]
    t_final: Float[Array, "*batch"]
    final_state: State
    num_steps: Int[Array, "*batch"]
    messages: tuple[str, ...] = eqx.field(static=True)
    saved: PyTree | None = None

    @property
    def ok(self):
        """``True`` where the run reached ``t1`` without failure."""
        return self.status == _status.SUCCESS

    @property
    def valid(self):
        """Mask of the save times that the run reached."""
        return self.ts <= self.t_final[..., None]

    def message(self) -> str | list:
        """Human-readable status (a nested list for a batch)."""
        codes = jax.device_get(self.status)
        if jnp.ndim(codes) == 0:
            return self.messages[int(codes)]
        return jax.tree_util.tree_map(lambda c: self.messages[int(c)], codes.tolist())


def _failures(system: AbstractLagrangianSystem, formulation: str, from_ode, t, y, args):
    """Which of the conditions that end a run hold at ``(t, y)``, in order of priority: the
    named constraints (``g <= 0``), a non-finite state, a singular mass matrix.

    A named constraint is the most specific cause (a mem-inerter's mass matrix turns singular
    exactly where its stroke constraint fails), so constraints come first.
    """
    state, ok = from_ode(t, y, args)
    # At the momentum level the velocity solve already factors M; otherwise factor it here.
    if not (isinstance(system, IntegratedLagrangian) and formulation == "momentum"):
        _, ok = system._solve(system.mass_matrix(t, state, args),
                              jnp.zeros(system.n_dof, state.x.dtype))
    return _conditions(system, t, y, state, ok, args)


def _conditions(system: AbstractLagrangianSystem, t, y, state, mass_ok, args):
    """The conditions of :func:`_failures` at ODE state `y`, physical `state`, and whether
    the mass matrix there factored (`mass_ok`)."""
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf))
                                for leaf in jax.tree_util.tree_leaves(y)]))
    constraints = [~(g(t, state, args) > 0) for _, g in system.constraints]
    return jnp.stack(constraints + [~finite, ~mass_ok])


def _failure_codes(system: AbstractLagrangianSystem):
    return jnp.array([_status.FIRST_CONSTRAINT + i for i in range(len(system.constraints))]
                     + [_status.NONFINITE, _status.MASS_MATRIX])


def _events(system: AbstractLagrangianSystem, formulation: str, from_ode) -> diffrax.Event:
    """One boolean event that stops a run when it leaves the domain where the model is valid.

    One condition rather than one per cause, so that the state is converted (``from_ode``: the
    mass matrix and its factorisation) once per step; the cause is read afterwards from the
    state at the end of the run (:func:`_status_code`): a boolean event ends the run at the
    end of the step where it became true, which is the state saved as the end of the run.
    """

    def failed(t, y, args, **kwargs):
        return jnp.any(_failures(system, formulation, from_ode, t, y, args))

    return diffrax.Event(failed)


def _status_code(sol: diffrax.Solution, codes, failures) -> Int[Array, ""]:
    """Status of a run; `failures` are the conditions of :func:`_failures` at its end (the
    first that holds gives the code of a run stopped by the event)."""
    event_code = codes[jnp.argmax(failures)]
    return jnp.where(
        sol.result == diffrax.RESULTS.successful, _status.SUCCESS,
        jnp.where(sol.result == diffrax.RESULTS.event_occurred, event_code,
                  jnp.where(sol.result == diffrax.RESULTS.max_steps_reached, _status.MAX_STEPS,
                            _status.SOLVER_FAILED)))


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

    controller = stepsize_controller
    if controller is None:
        controller = diffrax.PIDController(rtol=rtol, atol=atol)
    event = _events(system, formulation, from_ode)
    if save_fn is None:
        saveat = diffrax.SaveAt(ts=ts, t1=True)
    else:
        # Only what the caller asks for is kept at the save times, evaluated inside the solve;
        # the end of the run is saved separately for `final_state`.
        @jax.jit
        def save(t, y, args):
            return save_fn(t, from_ode(t, y, args)[0], args)

        saveat = diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=ts, fn=save),
                                      diffrax.SubSaveAt(t1=True)])
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field), solver, t0=t0, t1=t1, dt0=dt0, y0=y0, args=args,
        saveat=saveat, stepsize_controller=controller,
        adjoint=adjoint, max_steps=max_steps, event=event, throw=False)

    def status_at(t_end, y_end):
        failures = _failures(system, formulation, from_ode, t_end, y_end, args)
        return _status_code(sol, _failure_codes(system), failures)

    if save_fn is not None:
        t_final = sol.ts[1][0]
        valid = ts <= t_final
        # Slots past the end of a failed run hold inf; they go straight into `where`, with no
        # arithmetic on them, so the backward pass stays finite.
        saved = jax.tree_util.tree_map(
            lambda a: jnp.where(valid.reshape((-1,) + (1,) * (a.ndim - 1)), a, jnp.nan),
            sol.ys[0])
        y_end = jax.tree_util.tree_map(lambda a: a[0], sol.ys[1])
        final_state, _ = from_ode(t_final, y_end, args)
        return Solution(ts=ts, state=None, accelerations=None,
                        status=status_at(t_final, y_end), t_final=t_final,
                        final_state=final_state, num_steps=sol.stats["num_steps"],
                        messages=system.status_messages, saved=saved)
    # SaveAt(t1=True) writes the end of the run right after the last reached save time (the
    # slots after it hold inf), so the end time is the largest finite save time.
    t_final = jnp.max(jnp.where(jnp.isfinite(sol.ts), sol.ts, -jnp.inf))
    valid = ts <= t_final
    def mask(a, fill):
        return jnp.where(valid.reshape((-1,) + (1,) * (a.ndim - 1)), a, fill)

    # Slots past the end of a failed run hold inf. They are replaced by the initial state before
    # any further arithmetic, so that no inf/NaN enters the backward pass (a NaN primal in the
    # unselected branch of a `where` would poison the gradient), and set to NaN at the very end:
    # missing, not zero, with `valid` to mask them.
    ys = jax.tree_util.tree_map(lambda a, a0: mask(a[:-1], a0), sol.ys, y0)
    states, _ = jax.vmap(lambda t, y: from_ode(t, y, args))(ts, ys)
    acc = None
    if with_accelerations:
        acc = mask(jax.vmap(lambda t, s: system.accelerations(t, s, args))(ts, states), jnp.nan)
    states = jax.tree_util.tree_map(lambda a: mask(a, jnp.nan), states)
    n_reached = jnp.sum(jnp.isfinite(sol.ts)) - 1  # index of the end-of-run save
    y_end = jax.tree_util.tree_map(lambda a: a[n_reached], sol.ys)
    final_state, _ = from_ode(t_final, y_end, args)
    return Solution(ts=ts, state=states, accelerations=acc, status=status_at(t_final, y_end),
                    t_final=t_final,
                    final_state=final_state, num_steps=sol.stats["num_steps"],
                    messages=system.status_messages)


def _check_problem(system, state0, formulation, t0, t1, ts, steps):
    """Checks shared by :func:`simulate` and :func:`memjax.simulate_batch`; returns the times
    as float arrays (`ts` defaults to ``[t0, t1]``)."""
    if not isinstance(system, AbstractLagrangianSystem):
        raise ValueError(f"system must be an IntegratedLagrangian or ClassicalLagrangian "
                         f"(got {type(system).__name__})")
    if formulation not in ("momentum", "force"):
        raise ValueError(f"formulation must be 'momentum' or 'force' (got {formulation!r})")
    if steps is not None and not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1 (got {steps!r})")
    system._check_state(state0)
    # Checks on concrete values only (numpy, so that they also run inside a user's jit trace).
    concrete = not any(isinstance(a, jax.core.Tracer) for a in (t0, t1))
    if concrete and not np.all(np.asarray(t1) > np.asarray(t0)):
        raise ValueError(f"t1 must be greater than t0 (got t0={t0}, t1={t1})")
    t0 = jnp.asarray(t0, dtype=float)
    t1 = jnp.asarray(t1, dtype=float)
    ts = jnp.stack([t0, t1]) if ts is None else jnp.asarray(ts, dtype=float)
    if ts.ndim != 1:
        raise ValueError(f"ts must be one-dimensional (got shape {ts.shape})")
    return t0, t1, ts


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
    - `ts`: save times (default ``[t0, t1]``). Times, tolerances and `args` are traced, so
      changing their values does not recompile.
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
      Prefer it to ``ConstantStepSize``: with diffrax 0.7.2 we measured reverse-mode gradients
      through ``ConstantStepSize(dt0=1e-3)`` over ``[0, 1]`` saved at ``linspace(0, 1, 101)``
      that were 0.9 % off the finite difference, while ``StepTo`` on the same grid agreed to
      2e-10 (``tests/test_engine.py::test_fixed_steps_gradient``).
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
    (per member under ``jax.vmap``), and its save times after the stop hold NaN.
    """
    if not (isinstance(max_steps, int) and max_steps >= 1):
        raise ValueError(f"max_steps must be an integer >= 1 (got {max_steps!r})")
    for name, tol in (("rtol", rtol), ("atol", atol)):
        if not isinstance(tol, jax.core.Tracer) and not np.all(np.asarray(tol) > 0):
            raise ValueError(f"{name} must be > 0 (got {tol})")
    t0, t1, ts = _check_problem(system, state0, formulation, t0, t1, ts, steps)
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
