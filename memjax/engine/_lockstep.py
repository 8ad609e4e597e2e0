"""The fixed-step loop of :func:`memjax.simulate_batch`: one ``lax.scan`` over the steps
whose state holds every member of the batch (the batch is the trailing axis of each array).

Each step is four named pieces: the Runge-Kutta stages (:func:`_advance`), the save values
at the step's save slots (:func:`_slot_values`), folding them into a reduction or passing them
on as history (:func:`_fold`), and freezing the members that have left the model's domain
(:func:`_freeze`). The loop's carry is :class:`Carry`; what stays the same through the loop is
:class:`Loop`.

A member whose vector field reports a failure at a step start is frozen there: it keeps the
state at the end of the step in which the condition became true, which is where the boolean
event of :func:`memjax.simulate` ends that run. Members never mix.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from ._slots import Slots, dense_weights, weighted
from ._unrolled import materialized, rolled_stages, unrolled_stages


class Loop(NamedTuple):
    """What every step of the loop shares (the batched functions work on trailing-batch
    arrays)."""

    rhs_failed: Callable  # (t, y, args) -> (ẏ, (failed, state)): vector field, domain check
    save: Callable  # (t, y, args) -> (value, inside): save value of an ODE state
    save_state: Callable  # (t, state, args) -> value: of a physical state (the step end)
    update: Callable | None  # reduction update (None: keep the history)
    tableau: Any
    interpolation_cls: Any
    t0: Any
    t1: Any
    steps: int
    slots: Slots
    unroll: bool


class Carry(NamedTuple):
    """The loop's state between steps."""

    i: Any  # step counter
    y: Any  # ODE state at the step start
    f: Any  # its vector field (first same as last)
    failed: Any  # (B,): whether the state at the step start is outside the domain
    t_stop: Any  # (B,): where a member stopped (inf while it runs)
    left: Any  # (B,): whether a save time of the member was outside the domain already
    taken: Any  # (B,): how many save times the reduction has folded in (its valid window)
    acc: Any  # the reduction's accumulator (None without a reduction)


def _advance(loop: Loop, args, carry: Carry, t_a, t_b, no_state):
    """One Runge-Kutta step from ``t_a`` to ``t_b``: ``(y_b, f_b, failed_b, state_b, dense)``."""
    # Unrolled, each stage input is computed once into memory (on a CPU) instead of inside
    # every kernel of the vector field that reads it (see _unrolled.materialized); rolled,
    # the stage loop's buffer does that already.
    stages = (functools.partial(unrolled_stages, materialize=True) if loop.unroll
              else rolled_stages)
    y_b, _, dense, (f_b, (failed_b, state_b)) = stages(
        loop.tableau, lambda t, y: loop.rhs_failed(t, y, args), t_a, t_b, carry.y, carry.f,
        (carry.failed, no_state))
    if not loop.tableau.fsal:
        f_b, (failed_b, state_b) = loop.rhs_failed(t_b, y_b, args)
    return y_b, f_b, failed_b, state_b, dense


def _slot_values(loop: Loop, args, i, t_a, t_b, h, dense, failed_b, state_b, weights):
    """``[(value, inside)]`` at the save slots of step `i`, in time order."""
    slots = loop.slots
    interpolation = loop.interpolation_cls(t0=t_a, t1=t_b, **dense)
    stages = len(loop.tableau.c) + 1
    ks = [jax.tree_util.tree_map(lambda k: k[j], dense["k"]) for j in range(stages)]

    def at(theta):
        t = t_a + theta * h
        if slots.table is not None:  # θ read from the table: a traced value
            return loop.save(t, interpolation.evaluate(t), args)
        if theta == 1.0:
            # The step end: the step's end state itself, which the dense output reproduces
            # to rounding there, with the physical state and the domain check that the last
            # stage computed (the mass matrix is not factored again).
            return loop.save_state(t_b, state_b, args), ~failed_b
        w = weights[theta]
        if w is None:
            return loop.save(t, interpolation.evaluate(t), args)
        # The interpolated state, computed once for the kernels of the save function (the
        # predicate from the step's own times: XLA folds one made of constants, and the
        # conditional with it).
        y_theta = materialized(weighted(dense["y0"], dense["y1"], ks, w), t_b > t_a)
        return loop.save(t, y_theta, args)

    table = None if slots.table is None else jnp.asarray(slots.table)
    positions = slots.thetas if table is None else [table[i, j] for j in range(slots.k)]
    return [at(theta) for theta in positions]


def _fold(loop: Loop, i, values, alive, left, taken, acc):
    """Fold the slot values of a step into the accumulator (a reduction) or stack them as the
    step's history ``(B, K, ...)``; returns ``(left, taken, acc, history)``."""
    if loop.update is None:
        if not values:
            return left, taken, acc, None
        # Batch first already here, (B, K, ...): the transpose of the whole saved history to
        # the (B, T, ...) of a Solution afterwards then moves blocks of K values.
        return left, taken, acc, jax.tree_util.tree_map(
            lambda *s: jnp.moveaxis(jnp.stack(s), -1, 0), *values)
    counts = None if loop.slots.counts is None else jnp.asarray(loop.slots.counts)
    # In time order; only a running member's save times count (a member found failed at the
    # step start stopped there), only the used slots of a step are save times, and only
    # states inside the domain before the first one outside (Solution.valid).
    for j, (value, inside) in enumerate(values):
        used = alive if counts is None else alive & (j < counts[i])
        left = left | (used & ~inside)
        take = used & ~left
        taken = taken + take
        acc = jax.tree_util.tree_map(lambda new, old: jnp.where(take, new, old),
                                     loop.update(acc, value), acc)
    return left, taken, acc, None


def _freeze(alive, new, old):
    """`new` for the members still running, `old` for the frozen ones."""
    return jax.tree_util.tree_map(lambda n, o: jnp.where(alive, n, o), new, old)


def run(loop: Loop, y0, args, acc0, left0, taken0, checkpoint: bool):
    """The loop. Returns the end state, ``t_stop`` per member (``inf`` while it runs), how
    many save times a reduction folded in per member, and either the slot values of every
    step, leaves ``(steps, B, K, ...)`` (no reduction), or the accumulator with the save values
    of the steps folded in."""
    t0, t1, steps = loop.t0, loop.t1, loop.steps
    h = (t1 - t0) / steps
    weights = ({} if loop.slots.thetas is None else
               {theta: dense_weights(loop.interpolation_cls, len(loop.tableau.c) + 1, theta)
                for theta in loop.slots.thetas})
    # The physical state that each vector field evaluation finds on the way (the velocities
    # solved from the mass matrix): the state at the step end comes with the last stage of a
    # first-same-as-last tableau, for the save slot there.
    state_ex = jax.eval_shape(loop.rhs_failed, t0, y0, args)[1][1]
    no_state = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), state_ex)

    def step(carry: Carry):
        # The grid of diffrax.StepTo(jnp.linspace(t0, t1, steps + 1)), from the step counter.
        t_a = t0 + carry.i * h
        t_b = jnp.where(carry.i + 1 == steps, t1, t0 + (carry.i + 1) * h)
        alive = ~carry.failed
        t_stop = jnp.where(alive | (carry.t_stop < jnp.inf), carry.t_stop, t_a)
        y_b, f_b, failed_b, state_b, dense = _advance(loop, args, carry, t_a, t_b, no_state)
        # A frozen member's dense output is left as it is: its save values after t_stop are
        # outside its valid window anyway.
        values = _slot_values(loop, args, carry.i, t_a, t_b, h, dense, failed_b, state_b,
                              weights)
        left, taken, acc, history = _fold(loop, carry.i, values, alive, carry.left,
                                          carry.taken, carry.acc)
        new = Carry(i=carry.i + 1, y=_freeze(alive, y_b, carry.y),
                    f=_freeze(alive, f_b, carry.f), failed=failed_b | ~alive, t_stop=t_stop,
                    left=left, taken=taken, acc=acc)
        return new, history

    if checkpoint:
        # Reverse mode stores each step's start (a few numbers per member) and recomputes the
        # step; prevent_cse=False is safe (and faster) inside a scan.
        step = jax.checkpoint(step, prevent_cse=False)
    f0, (failed0, _) = loop.rhs_failed(t0, y0, args)
    carry0 = Carry(i=jnp.asarray(0), y=y0, f=f0, failed=failed0,
                   t_stop=jnp.full(failed0.shape, jnp.inf, dtype=h.dtype), left=left0,
                   taken=taken0, acc=acc0)
    end, history = lax.scan(lambda c, _: step(c), carry0, None, length=steps)
    return end.y, end.t_stop, end.taken, (history if loop.update is None else end.acc)
