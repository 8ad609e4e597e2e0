"""Argument checks shared by the two entry points, :func:`memjax.simulate` and
:func:`memjax.simulate_batch`: bad input raises a `ValueError` naming the argument."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._modelcheck import check_model
from ._system import AbstractLagrangianSystem, State


def check_problem(system, state0, formulation, t0, t1, ts, steps, args=None, *,
                  batched=False):
    """Raise `ValueError` for arguments that :func:`memjax.simulate` and
    :func:`memjax.simulate_batch` both refuse, and check the model's functions at the initial
    state once (memjax/engine/_modelcheck.py); return the times as float arrays (`ts`
    defaults to ``[t0, t1]``). `batched`: `state0` and `args` have a leading batch axis."""
    if not isinstance(system, AbstractLagrangianSystem):
        raise ValueError(f"system must be an IntegratedLagrangian or ClassicalLagrangian "
                         f"(got {type(system).__name__})")
    if formulation not in ("momentum", "force"):
        raise ValueError(f"formulation must be 'momentum' or 'force' (got {formulation!r})")
    if steps is not None and not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1 (got {steps!r})")
    if not isinstance(state0, State):
        raise ValueError(f"state0 must be a memjax.State (see system.initial_state; got "
                         f"{type(state0).__name__})")
    system.check_state(state0, batched=batched, owner="state0")
    # Checks on concrete values only (numpy, so that they also run inside a user's jit trace).
    concrete = not any(isinstance(a, jax.core.Tracer) for a in (t0, t1))
    if concrete:
        t0_np, t1_np = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
        if not (np.all(np.isfinite(t0_np)) and np.all(np.isfinite(t1_np))):
            raise ValueError(f"t0 and t1 must be finite (got t0={t0}, t1={t1})")
        if not np.all(t1_np > t0_np):
            raise ValueError(f"t1 must be greater than t0 (got t0={t0}, t1={t1})")
    t0 = jnp.asarray(t0, dtype=float)
    t1 = jnp.asarray(t1, dtype=float)
    check_ts = ts is not None and not isinstance(ts, jax.core.Tracer)
    ts = jnp.stack([t0, t1]) if ts is None else jnp.asarray(ts, dtype=float)
    if ts.ndim != 1:
        raise ValueError(f"ts must be one-dimensional (got shape {ts.shape})")
    if concrete and check_ts and ts.size and not isinstance(ts, jax.core.Tracer):
        ts_np, lo, hi = np.asarray(ts), float(np.min(t0_np)), float(np.max(t1_np))
        if not (np.all(np.isfinite(ts_np)) and ts_np.min() >= lo and ts_np.max() <= hi):
            raise ValueError(f"ts must lie in [t0, t1] = [{lo}, {hi}] (got values from "
                             f"{ts_np.min()} to {ts_np.max()})")
    check_model(system, t0, state0, args, batched=batched)
    return t0, t1, ts


def traced_args(args):
    """`args` with every Python float leaf (also inside equinox modules) made a JAX array, so
    that a new value is a new input of the compiled program, not a new program (equinox keeps
    Python scalars static under ``filter_jit``). Ints and bools stay as they are: they usually
    choose structure (an index, a count, a switch)."""
    def leaf(value):
        if isinstance(value, (float, complex)) and not isinstance(value, bool):
            return jnp.asarray(value)
        return value

    return jax.tree_util.tree_map(leaf, args)
