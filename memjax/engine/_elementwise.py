"""Evaluate a per-member function over a batch as element-wise operations on batch vectors.

``jax.vmap`` batches every array operation of a function: an indexing, a padding, a small
matrix product or a scatter stays an array operation with a batch axis added, and XLA has to
move data between layouts around it. A vector field derived by autodiff is full of such small
operations (the transposes of indexing in ``jax.grad``, the columns of a mass matrix, the
unrolled Cholesky factor), and on a CPU the data movement costs more than the arithmetic.

:func:`elementwise_batch` takes the function apart instead: it traces the function for one
member to a jaxpr and evaluates that jaxpr with every array replaced by a NumPy object array
of its *scalar elements*, each of which is a vector over the batch (shape ``(B,)``) or a
constant. Indexing, slicing, padding, transposes, gathers and scatters with constant indices
become bookkeeping at trace time; matrix products, reductions and element-wise primitives
become element-wise operations on batch vectors, which XLA fuses into a few long vectorised
loops. This is the "batch as the trailing axis of every array" layout taken to its end: each
scalar operation of the member's function is one vector operation over all members.

Operations that need a whole array with data-dependent indices (e.g. a road profile looked up
at a traced time), loops and anything not listed below fall back to ``jax.vmap`` of that one
primitive, with the batch as the trailing axis, so that every function can be evaluated: the
result is the same function, only laid out differently.

This module is the interpreter; the values it passes around are in :mod:`._elements`, the
rules of the ``jax.lax`` primitives in :mod:`._elementwise_rules`, those of calls, ``cond``
and ``jax.custom_jvp`` in :mod:`._elementwise_calls`, and the JAX internals they read in
:mod:`._jax_compat`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ._elements import Whole, as_whole
from ._elementwise_calls import CALL_RULES
from ._elementwise_rules import LAX_RULES
from ._jax_compat import is_literal, literal_value

_RULES = {**LAX_RULES, **CALL_RULES}


class _Batch:
    """The context of one evaluation: the batch size, and the evaluation of a sub-jaxpr (for
    the rules of calls, :mod:`._elementwise_calls`)."""

    def __init__(self, size: int):
        self.size = size

    def eval_jaxpr(self, jaxpr, consts, args):
        return _eval_jaxpr(jaxpr, consts, args, self)


def _eval_jaxpr(jaxpr, consts, args, ctx):
    """The outputs of `jaxpr` on `args` (element arrays or :class:`._elements.Whole` arrays)."""
    env = {}

    def read(v):
        if is_literal(v):
            return literal_value(v)
        return env[v]

    for v, c in zip(jaxpr.constvars, consts):
        env[v] = c if isinstance(c, Whole | np.ndarray) else Whole(c, False)
    for v, a in zip(jaxpr.invars, args):
        env[v] = a
    for eqn in jaxpr.eqns:
        invals = [read(v) for v in eqn.invars]
        in_avals = [v.aval for v in eqn.invars]
        outs = _eval_eqn(eqn, invals, in_avals, ctx)
        for v, o in zip(eqn.outvars, outs):
            env[v] = o
    return [read(v) for v in jaxpr.outvars]


def _eval_eqn(eqn, invals, in_avals, ctx):
    rule = _RULES.get(eqn.primitive.name)
    out = None if rule is None else rule(eqn, invals, in_avals, ctx)
    return _fallback(eqn, invals, in_avals, ctx) if out is None else out


def _fallback(eqn, invals, in_avals, ctx):
    """Any other primitive: ``jax.vmap`` of it alone, the batch as the trailing axis."""
    arrays, axes = [], []
    for x, a in zip(invals, in_avals):
        arr, batched = as_whole(x, a, ctx)
        arrays.append(arr)
        axes.append(arr.ndim - 1 if batched else None)
    prim, params = eqn.primitive, eqn.params

    def bind(*xs):
        out = prim.bind(*xs, **params)
        return out if prim.multiple_results else [out]

    if any(ax is not None for ax in axes):
        outs = jax.vmap(bind, in_axes=axes, out_axes=-1)(*arrays)
        return [Whole(o, True) for o in outs]
    outs = bind(*arrays)
    return [Whole(o, False) for o in outs]


def elementwise_batch(fn, *example_args):
    """``fn`` evaluated over a batch, the batch as the trailing axis of every leaf.

    **Arguments:**

    - `fn`: a function of PyTrees of arrays for one member.
    - `example_args`: arguments for one member (their shapes and dtypes define the trace).

    **Returns:**

    ``batched(batch_size, *args)`` where every leaf of `args` has the shape of its example
    leaf plus a trailing batch axis of length `batch_size`, or exactly the example shape
    (the same value for all members); it returns `fn`'s outputs, each leaf with a trailing
    batch axis. ``batched`` is meant to be called inside ``jax.jit``.
    """
    closed = jax.make_jaxpr(fn)(*example_args)
    out_tree = jax.tree_util.tree_structure(jax.eval_shape(fn, *example_args))
    in_leaves = jax.tree_util.tree_leaves(example_args)
    in_shapes = [np.shape(x) for x in in_leaves]

    def batched(batch_size, *args):
        leaves = jax.tree_util.tree_leaves(args)
        if len(leaves) != len(in_leaves):
            raise ValueError("arguments do not have the structure of the example arguments")
        ctx = _Batch(batch_size)
        inputs = []
        for leaf, shape in zip(leaves, in_shapes):
            leaf = jnp.asarray(leaf)
            if leaf.shape == tuple(shape) + (batch_size,):
                inputs.append(Whole(leaf, True))
            elif leaf.shape == tuple(shape):
                inputs.append(Whole(leaf, False))
            else:
                raise ValueError(f"a leaf of shape {leaf.shape} must have the shape of its "
                                 f"example {tuple(shape)}, plus a trailing batch axis of "
                                 f"length {batch_size}")
        outs = _eval_jaxpr(closed.jaxpr, closed.consts, inputs, ctx)
        arrays = [as_whole(o, v.aval, ctx) for o, v in zip(outs, closed.jaxpr.outvars)]
        arrays = [a if b else jnp.broadcast_to(a[..., None], a.shape + (batch_size,))
                  for a, b in arrays]
        return jax.tree_util.tree_unflatten(out_tree, arrays)

    return batched
