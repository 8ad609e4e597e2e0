"""Reductions over the save times, accumulated while a batch runs.

Many studies want a few numbers per run (peak-to-peak indicators, an RMS), not the history of
the saved signals. :func:`memjax.simulate_batch` with ``reduction=`` folds every saved value
into an accumulator inside its loop instead of storing the ``(B, T, ...)`` history, whose
writing, transposing, masking and reducing costs memory and time (docs/performance.md).

A reduction says what to do for one member, like a `save_fn`; the batch is handled for it.
Only the save times in the run's valid window (``Solution.valid``) are folded in, in time
order, so the result is the same reduction of the masked history.
"""

from __future__ import annotations

import abc

import equinox as eqx
import jax
import jax.numpy as jnp

from ._custom_types import PyTree


class AbstractReduction(eqx.Module):
    """A summary over the save times of what a run saves (one member's view).

    Subclasses define :meth:`init`, :meth:`update` and :meth:`finish`; all three see one
    member's values (the leaves that `save_fn` returns at one time) and must be
    written with JAX operations.
    """

    @abc.abstractmethod
    def init(self, value: PyTree) -> PyTree:
        """The accumulator before the first save time. `value` is a saved value, given for its
        structure, shapes and dtypes only: the result must not depend on its numbers."""

    @abc.abstractmethod
    def update(self, acc: PyTree, value: PyTree) -> PyTree:
        """The accumulator after one more save time with saved value `value`."""

    @abc.abstractmethod
    def finish(self, acc: PyTree) -> PyTree:
        """The result from the accumulator after the last save time the run reached (return
        `acc` itself where the accumulator is the result)."""


class Extrema(AbstractReduction):
    """The largest and the smallest saved value over the save times: ``(maximum, minimum)``,
    each with the structure of the saved value (peak-to-peak is their difference).

    Like ``jnp.max`` over the history, a NaN saved value makes the result NaN.
    """

    def init(self, value):
        return (jax.tree_util.tree_map(lambda v: jnp.full_like(v, -jnp.inf), value),
                jax.tree_util.tree_map(lambda v: jnp.full_like(v, jnp.inf), value))

    def update(self, acc, value):
        high, low = acc
        return (jax.tree_util.tree_map(jnp.maximum, high, value),
                jax.tree_util.tree_map(jnp.minimum, low, value))

    def finish(self, acc):
        return acc


class Mean(AbstractReduction):
    """The mean of the saved value over the save times the run reached (NaN if none); for an
    RMS, save the square and take the square root of the mean."""

    def init(self, value):
        return jax.tree_util.tree_map(jnp.zeros_like, value), jnp.zeros((), jnp.result_type(
            float))

    def update(self, acc, value):
        total, count = acc
        return jax.tree_util.tree_map(jnp.add, total, value), count + 1.0

    def finish(self, acc):
        total, count = acc
        return jax.tree_util.tree_map(lambda s: s / count, total)


class Each(AbstractReduction):
    """Several reductions side by side: the `i`-th reduction of `reductions` folds the `i`-th
    element of a saved value that is a tuple of the same length, e.g.
    ``Each((Extrema(), Mean()))`` for a `save_fn` returning ``(x, a**2)`` gives
    ``((max x, min x), mean a²)``: the peak-to-peak of one signal and the RMS of another from
    one run.

    **Fields:**

    - `reductions`: a tuple of :class:`AbstractReduction`.
    """

    reductions: tuple[AbstractReduction, ...]

    def __check_init__(self):
        if not (isinstance(self.reductions, tuple) and self.reductions
                and all(isinstance(r, AbstractReduction) for r in self.reductions)):
            raise ValueError("Each needs a non-empty tuple of memjax.AbstractReduction "
                             f"(got {self.reductions!r})")

    def _parts(self, value):
        n = len(self.reductions)
        if not (isinstance(value, tuple) and len(value) == n):
            got = f"a tuple of {len(value)}" if isinstance(value, tuple) else type(value).__name__
            raise ValueError(f"Each of {n} reductions needs a saved value that is a tuple of {n} "
                             f"(got {got})")
        return value

    def init(self, value):
        return tuple(r.init(v) for r, v in zip(self.reductions, self._parts(value)))

    def update(self, acc, value):
        return tuple(r.update(a, v) for r, a, v in zip(self.reductions, acc, self._parts(value)))

    def finish(self, acc):
        return tuple(r.finish(a) for r, a in zip(self.reductions, acc))


def masked_ptp(x, valid, axis=-1):
    """Peak-to-peak ``max − min`` of `x` over the entries where `valid` holds (the save times
    in a run's valid window, ``Solution.valid``), along `axis`."""
    return (jnp.max(jnp.where(valid, x, -jnp.inf), axis=axis)
            - jnp.min(jnp.where(valid, x, jnp.inf), axis=axis))


def masked_rms(x, valid, axis=-1):
    """Root mean square ``√(mean x²)`` of `x` over the entries where `valid` holds, along
    `axis`. NaN-safe under ``jax.grad``: entries outside `valid` (NaN in a Solution) are
    replaced before squaring, so no NaN reaches the backward pass."""
    x = jnp.where(valid, x, 0.0)
    return jnp.sqrt(jnp.sum(x**2, axis=axis) / jnp.sum(valid, axis=axis))
