"""Where the save times of a fixed-step batch fall on its steps, and the dense output there.

:func:`memjax.simulate_batch` takes each save time from the dense output of the step it
falls in, as ``diffrax.SaveAt(ts=...)`` does. The save times are concrete, so their layout on
the step grid is computed once, before compiling: every step evaluates the same number of
save slots, at constant positions when the save grid is aligned with the step grid.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class Slots(NamedTuple):
    thetas: tuple | None  # the K slot positions of every step, if they are the same
    table: np.ndarray | None  # else (steps, K): the slot positions of each step
    k: int  # slots per step
    index: np.ndarray | None  # position of each save time in the loop's order (None: same)
    counts: np.ndarray | None  # (steps,) save times per step (None: K in every step)
    initial: int  # how many save times are t0 (taken from the initial state)


def save_slots(t0: float, t1: float, ts: np.ndarray, steps: int) -> Slots:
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
        return Slots(tuple(float(v) for v in table[0]) if k else (), None, k, index, None,
                      initial)
    return Slots(None, table, k, index, counts, initial)


def dense_weights(interpolation_cls, stages: int, theta: float):
    """Weights ``(w_y0, w_y1, w_k)`` with which `interpolation_cls` (a diffrax dense output
    built from ``y0``, ``y1`` and the stage increments ``k``) gives the state at ``θ`` of a
    step: ``y(θ) = w_y0 y0 + w_y1 y1 + Σ_i w_k[i] k_i``, or ``None`` if it is not that linear
    map (checked at a random point, with a step length other than the unit one the weights
    are found with).

    Found at trace time from the interpolation itself, so that a save slot at a constant
    position is a handful of multiply-adds that XLA fuses into the save, instead of the
    interpolation's polynomial in θ and product with the stacked stages.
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


def weighted(y0, y1, ks, weights):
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
