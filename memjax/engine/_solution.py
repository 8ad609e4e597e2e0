"""What a run returns: the saved states, the status, where the run stopped."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._custom_types import Array, Bool, Float, Int, PyTree
from ._status import Status
from ._system import State


class Solution(eqx.Module):
    """What :func:`simulate` returns (one run, or a batch of runs under ``jax.vmap``).

    **Fields:**

    - `ts`: save times, shape ``(T,)``.
    - `state`: :class:`State` with arrays of shape ``(T, n)``; entries outside the valid
      window (only on a failed run) are NaN, never stale values or states outside the model's
      domain. ``None`` when :func:`simulate` was given a `save_fn`.
    - `accelerations`: ``ẍ`` at the save times, shape ``(T, n)`` (``None`` if not requested,
      or with a `save_fn`).
    - `status`: integer code, ``0`` on success; see :attr:`messages`.
    - `t_final`: the time at which the run stopped (``t1`` on success; on a failed run the end
      of the step in which it left the model's domain).
    - `valid`: mask of the save times in the run's valid window: those it reached, up to the
      last whose state is inside the model's domain (no named constraint violated, a finite
      state, a positive definite mass matrix). Every save time of a successful run whose
      states all stay inside; on a failed run the state at `t_final` is outside and never in
      the window.
    - `final_state`: the :class:`State` at `t_final` (on a failed run: where it stopped, the
      first state found outside the domain, kept so that the cause can be inspected).
    - `num_steps`: accepted + rejected solver steps.
    - `messages`: status messages indexed by code.
    - `saved`: what `save_fn` returned at the save times, each leaf of shape ``(T, ...)``, NaN
      outside the valid window (``None`` without a `save_fn`).
    """

    ts: Float[Array, "... T"]
    state: State | None
    accelerations: Float[Array, "... T n"] | None
    status: Int[Array, "*batch"]
    t_final: Float[Array, "*batch"]
    valid: Bool[Array, "*batch T"]
    final_state: State
    num_steps: Int[Array, "*batch"]
    messages: tuple[str, ...] = eqx.field(static=True)
    saved: PyTree | None = None

    @property
    def ok(self):
        """``True`` where the run reached ``t1`` without failure."""
        return self.status == Status.SUCCESS

    def message(self) -> str | list:
        """Human-readable status (a nested list for a batch)."""
        codes = jax.device_get(self.status)
        if jnp.ndim(codes) == 0:
            return self.messages[int(codes)]
        return jax.tree_util.tree_map(lambda c: self.messages[int(c)], codes.tolist())
