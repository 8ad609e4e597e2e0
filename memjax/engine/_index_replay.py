"""``gather``, ``scatter``, ``dynamic_slice`` and ``iota`` replayed in NumPy, at trace time.

The element-wise batch (:mod:`._elementwise_rules`) moves elements with constant indices by
applying the data-movement primitive to the *positions* of the elements. Bound eagerly, each
such primitive compiles a small XLA program per shape, and a model's first trace then waits
for a handful of compilations (seconds each when the cores are busy compiling the model's
programs). These functions compute the same positions in NumPy, following the operational
semantics of XLA's Gather and Scatter with JAX's conventions (the index vector is the last
axis of the indices). They return ``None`` for what they do not replay exactly (an index out
of range under ``FILL_OR_DROP``, repeated indices of a scatter, a mode they do not know); the
caller then binds the primitive as before. ``tests/engine/test_index_replay.py`` compares
them with ``jax.lax`` on every kind of dimension numbers.
"""

from __future__ import annotations

import itertools

import numpy as np
from jax import lax

_CLAMPED = (lax.GatherScatterMode.CLIP, lax.GatherScatterMode.PROMISE_IN_BOUNDS)


def _mode(mode):
    return lax.GatherScatterMode.from_any(mode) if mode is not None else None


def _fitted(start, shape, sizes, mode):
    """Window starts made to fit (``sizes`` inside ``shape``): clamped under a clamping mode,
    as XLA does, or ``None`` under ``FILL_OR_DROP`` when one does not fit."""
    fitted = []
    for s, n, size in zip(start, shape, sizes):
        if mode in _CLAMPED:
            s = min(max(s, 0), n - size)
        elif not 0 <= s <= n - size:
            return None
        fitted.append(s)
    return fitted


def iota_positions(params) -> np.ndarray:
    """``lax.iota`` (``broadcasted_iota``) in NumPy: ``params`` of an ``iota`` equation."""
    shape, dim = tuple(params["shape"]), int(params["dimension"])
    ramp = np.arange(shape[dim], dtype=np.dtype(params["dtype"]))
    return np.broadcast_to(ramp.reshape([-1 if i == dim else 1 for i in range(len(shape))]),
                           shape).copy()


def dynamic_slice_positions(params, operand, *starts) -> np.ndarray:
    """``lax.dynamic_slice`` in NumPy (starts clamped so that the slice fits, as XLA does)."""
    operand = np.asarray(operand)
    sizes = tuple(int(n) for n in params["slice_sizes"])
    begin = _fitted([int(s) for s in starts], operand.shape, sizes, lax.GatherScatterMode.CLIP)
    return operand[tuple(slice(b, b + n) for b, n in zip(begin, sizes))].copy()


def gather_positions(params, operand, indices) -> np.ndarray | None:
    """``lax.gather(operand, indices, **params)`` in NumPy (``params`` of a ``gather``
    equation), or ``None`` where it would fill."""
    dn = params["dimension_numbers"]
    sizes = tuple(int(s) for s in params["slice_sizes"])
    mode = _mode(params["mode"])
    if mode not in (*_CLAMPED, lax.GatherScatterMode.FILL_OR_DROP):
        return None
    operand, indices = np.asarray(operand), np.asarray(indices)
    rank = operand.ndim
    batch_shape = indices.shape[:-1]
    dropped = set(dn.collapsed_slice_dims) | set(dn.operand_batching_dims)
    kept = [d for d in range(rank) if d not in dropped]
    out_rank = len(batch_shape) + len(kept)
    offset_dims = tuple(dn.offset_dims)
    batch_positions = [i for i in range(out_rank) if i not in offset_dims]
    out_shape = [0] * out_rank
    for pos, d in zip(offset_dims, kept):
        out_shape[pos] = sizes[d]
    for pos, n in zip(batch_positions, batch_shape):
        out_shape[pos] = n
    out = np.empty(out_shape, dtype=operand.dtype)
    for b in itertools.product(*[range(n) for n in batch_shape]):
        start = [0] * rank
        for k, d in enumerate(dn.start_index_map):
            start[d] = int(indices[b][k])
        for d, j in zip(dn.operand_batching_dims, dn.start_indices_batching_dims):
            start[d] = b[j]
        start = _fitted(start, operand.shape, sizes, mode)
        if start is None:
            return None
        window = operand[tuple(slice(s, s + n) for s, n in zip(start, sizes))]
        window = window.reshape([sizes[d] for d in kept])
        target = [slice(None)] * out_rank
        for pos, i in zip(batch_positions, b):
            target[pos] = i
        out[tuple(target)] = window
    return out


def scatter_positions(params, operand, indices, updates) -> np.ndarray | None:
    """``lax.scatter`` (replace) in NumPy (``params`` of a ``scatter`` equation), or ``None``
    where an update would be dropped or two updates would write one element."""
    dn = params["dimension_numbers"]
    mode = _mode(params["mode"])
    if mode not in (*_CLAMPED, lax.GatherScatterMode.FILL_OR_DROP):
        return None
    operand, indices, updates = np.asarray(operand), np.asarray(indices), np.asarray(updates)
    rank = operand.ndim
    window_dims = tuple(dn.update_window_dims)
    scatter_dims = [i for i in range(updates.ndim) if i not in window_dims]
    inserted = set(dn.inserted_window_dims) | set(dn.operand_batching_dims)
    full_window = [d for d in range(rank) if d not in inserted]
    window_size = [1] * rank
    for d, i in zip(full_window, window_dims):
        window_size[d] = updates.shape[i]
    out = operand.copy()
    written = np.zeros(operand.shape, dtype=bool)
    for u in itertools.product(*[range(updates.shape[i]) for i in scatter_dims]):
        vector = np.atleast_1d(indices[u])
        start = [0] * rank
        for k, d in enumerate(dn.scatter_dims_to_operand_dims):
            start[d] = int(vector[k])
        for d, j in zip(dn.operand_batching_dims, dn.scatter_indices_batching_dims):
            start[d] = u[j]
        start = _fitted(start, operand.shape, window_size, mode)
        if start is None:
            return None
        source = [slice(None)] * updates.ndim
        for i, v in zip(scatter_dims, u):
            source[i] = v
        block = updates[tuple(source)].reshape(window_size)
        target = tuple(slice(s, s + n) for s, n in zip(start, window_size))
        if written[target].any():
            return None
        written[target] = True
        out[target] = block
    return out
