"""The values of the element-wise batch (:mod:`._elementwise`): arrays of scalar elements.

An operand of a jaxpr equation is held either as a NumPy object array of its scalar elements,
each a trace-time constant or a batch vector of shape ``(B,)`` (or a traced scalar shared by
all members), or as a :class:`Whole` array with the batch as its trailing axis, split into
elements only when a rule needs them. These helpers convert between the two forms.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ._jax_compat import is_tracer

# Leaves larger than this stay whole arrays (batch trailing) until an element is needed.
MAX_SPLIT = 256


def is_const(e) -> bool:
    """A trace-time constant scalar or numeric array (not an object array of elements)."""
    if isinstance(e, np.ndarray):
        return e.dtype != object
    return isinstance(e, np.generic | int | float | bool)


def is_batched(v) -> bool:
    """A batch vector (shape ``(B,)``), not a constant or a scalar shared by all members."""
    return not is_const(v) and jnp.ndim(v) == 1


def const_value(x, aval):
    """The value of an operand as a NumPy array if it is known at trace time, else ``None``."""
    if isinstance(x, Whole):
        if is_tracer(x.array) or x.batched:
            return None
        return np.asarray(x.array)
    if isinstance(x, np.ndarray) and x.dtype == object:
        if not all(is_const(v) for v in x.flat):
            return None
        return np.array([np.asarray(v) for v in x.flat], dtype=aval.dtype).reshape(x.shape)
    return np.asarray(x, dtype=aval.dtype)


def elements_of(x, aval, ctx) -> np.ndarray:
    """Object array of shape ``aval.shape`` whose entries are scalars (constants or (B,)/()
    tracers)."""
    if isinstance(x, np.ndarray) and x.dtype == object:
        return x
    if isinstance(x, Whole):
        return x.split()
    if isinstance(x, jax.Array) or is_tracer(x):
        if tuple(aval.shape) == ():
            out = np.empty((), dtype=object)
            out[()] = x
            return out
        return Whole(x, x.ndim == len(aval.shape) + 1).split()
    a = np.asarray(x, dtype=aval.dtype)
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape):
        out[idx] = a[idx]
    return out


class Whole:
    """An array kept whole: shape ``S + (B,)`` (batched) or ``S`` (the same for all members)."""

    def __init__(self, array, batched: bool):
        self.array = array
        self.batched = batched

    @functools.cached_property
    def _split(self):
        shape = self.array.shape[:-1] if self.batched else self.array.shape
        out = np.empty(shape, dtype=object)
        for idx in np.ndindex(shape):
            out[idx] = self.array[idx]
        return out

    def split(self):
        return self._split


def as_whole(x, aval, ctx):
    """The array form of an operand: ``(array, batched)``."""
    if isinstance(x, Whole):
        return x.array, x.batched
    e = elements_of(x, aval, ctx)
    batched = any(is_batched(v) for v in e.flat)
    if not batched:
        flat = [jnp.asarray(v, aval.dtype) for v in e.flat]
        arr = (jnp.stack(flat) if flat else jnp.zeros((0,), aval.dtype)).reshape(aval.shape)
        return arr, False
    flat = [jnp.broadcast_to(jnp.asarray(v, aval.dtype), (ctx.size,)) for v in e.flat]
    arr = (jnp.stack(flat) if flat else jnp.zeros((0, ctx.size), aval.dtype))
    return arr.reshape(tuple(aval.shape) + (ctx.size,)), True


def add_scalars(a, b):
    """``a + b``, skipping a constant exact zero (sums of sparse products stay short)."""
    if is_const(a) and not np.any(a):
        return b
    if is_const(b) and not np.any(b):
        return a
    return a + b


def cast(v, aval):
    """A scalar in the output dtype of its jaxpr variable."""
    if is_const(v):
        return np.asarray(v, dtype=aval.dtype)
    return v if v.dtype == aval.dtype else v.astype(aval.dtype)


def cast_all(e, aval):
    """:func:`cast` of every element of an object array."""
    out = np.empty(e.shape, dtype=object)
    for idx in np.ndindex(e.shape):
        out[idx] = cast(e[idx], aval)
    return out


def is_large(invals, in_avals) -> bool:
    """Whether an operand is a whole array too large to split into elements."""
    return any(isinstance(x, Whole) and math.prod(a.shape) > MAX_SPLIT
               for x, a in zip(invals, in_avals))


def broadcastable(shape, target) -> bool:
    """Whether `shape` broadcasts to `target`."""
    try:
        return np.broadcast_shapes(tuple(shape), tuple(target)) == tuple(target)
    except ValueError:
        return False


def positions(shape) -> np.ndarray:
    """The flat positions of an array's elements, in its shape."""
    return np.arange(math.prod(shape), dtype=np.int32).reshape(shape)
