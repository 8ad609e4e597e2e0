"""The element-wise batch's rules for the primitives of ``jax.lax`` (:mod:`._elementwise`).

Each rule is ``rule(eqn, invals, in_avals, ctx) -> list of outputs``, or ``None`` where it does
not apply (then the primitive falls back to ``jax.vmap`` of it alone). Element-wise primitives
become element-wise operations on batch vectors (constants folded by NumPy at trace time);
primitives that only move data with constant indices are replayed on the element positions;
products and reductions become sums of element products. Rules that work element by element
apply only while the operands are small (:func:`._elements.is_large`). A rule reads the
parameters its primitive takes from the public ``jax.lax`` function of the same name.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from ._elements import (
    add_scalars,
    broadcastable,
    cast,
    cast_all,
    const_value,
    elements_of,
    is_const,
    is_large,
    positions,
)
from ._index_replay import (
    dynamic_slice_positions,
    gather_positions,
    iota_positions,
)
from ._index_replay import scatter_positions as _scatter_replay
from ._jax_compat import scatter_positions

# Element-wise primitives: the output element (i) depends only on the operand elements (i).
_ELEMENTWISE = frozenset("""
    abs acos acosh add add_any and asin asinh atan atan2 atanh cbrt ceil clamp convert_element_type
    copy copy_p cos cosh digamma div eq erf erf_inv erfc exp exp2 expm1 floor ge gt igamma imag
    integer_pow is_finite le lgamma log log1p logistic lt max min mul ne neg nextafter not or
    pow real reduce_precision rem round rsqrt select_n sign sin sinh sqrt square sub tan tanh xor
""".split())
# Primitives that only move data, whose non-data operands are indices: evaluated on the
# element positions (see `_move`).
_MOVE = frozenset("""
    broadcast_in_dim concatenate dynamic_slice dynamic_update_slice gather pad reshape rev
    scatter slice squeeze transpose expand_dims
""".split())
_REDUCE = {"reduce_sum": (lambda a, b: a + b), "reduce_max": jnp.maximum,
           "reduce_min": jnp.minimum, "reduce_prod": (lambda a, b: a * b),
           "reduce_and": jnp.logical_and, "reduce_or": jnp.logical_or}
_IDENTITY = {"reduce_sum": 0, "reduce_max": -np.inf, "reduce_min": np.inf, "reduce_prod": 1,
             "reduce_and": True, "reduce_or": False}


# NumPy versions of element-wise primitives, for constants: folded at trace time without an
# XLA compilation per primitive and shape.
_NUMPY = {
    "add": np.add, "add_any": np.add, "sub": np.subtract, "mul": np.multiply,
    "div": lambda a, b: (np.floor_divide(a, b) if np.issubdtype(np.result_type(a), np.integer)
                         else np.divide(a, b)),
    "neg": np.negative, "max": np.maximum, "min": np.minimum, "abs": np.abs, "sign": np.sign,
    "eq": np.equal, "ne": np.not_equal, "lt": np.less, "le": np.less_equal, "gt": np.greater,
    "ge": np.greater_equal, "and": np.logical_and, "or": np.logical_or, "not": np.logical_not,
    "sqrt": np.sqrt, "exp": np.exp, "log": np.log, "sin": np.sin, "cos": np.cos,
    "square": np.square, "is_finite": np.isfinite,
}


def _numpy_const(name, params, values, out_aval):
    if name == "convert_element_type":
        return np.asarray(values[0]).astype(params["new_dtype"])
    if name == "integer_pow":
        return np.asarray(np.power(values[0], params["y"]), dtype=out_aval.dtype)
    if name == "select_n":
        return np.asarray(np.choose(np.asarray(values[0]).astype(int), values[1:]),
                          dtype=out_aval.dtype)
    if name in ("and", "or", "not") and np.issubdtype(out_aval.dtype, np.integer):
        return None  # bitwise on integers: let JAX do it
    fn = _NUMPY.get(name)
    if fn is None:
        return None
    with np.errstate(all="ignore"):
        return np.asarray(fn(*values), dtype=out_aval.dtype)


def _bind_elementwise(prim, params, values, out_aval):
    if all(is_const(v) for v in values):
        folded = _numpy_const(prim.name, params, [np.asarray(v) for v in values], out_aval)
        if folded is not None:
            return folded
        with jax.ensure_compile_time_eval():
            return np.asarray(prim.bind(*[np.asarray(v) for v in values], **params))
    values = [np.asarray(v) if is_const(v) else v for v in values]
    if prim.name in ("select_n", "clamp"):
        # Operands of one shape (the batching rules of both assert it under jax.vmap).
        shape = max((jnp.shape(v) for v in values), key=len)
        return prim.bind(*[v if jnp.shape(v) == shape else jnp.broadcast_to(v, shape)
                           for v in values], **params)
    try:
        # Rank-0 operands broadcast inside the primitive (as in the jaxprs JAX writes).
        return prim.bind(*values, **params)
    except (TypeError, ValueError):
        shape = max((jnp.shape(v) for v in values), key=len)
        return prim.bind(*[v if jnp.shape(v) == shape else jnp.broadcast_to(v, shape)
                           for v in values], **params)


#: Data movement replayed in NumPy on the element positions (:mod:`._index_replay`; ``None``
#: from one of them: bind the primitive instead).
_REPLAY = {"gather": gather_positions, "scatter": _scatter_replay,
           "dynamic_slice": dynamic_slice_positions}


def _move(prim, params, invals, in_avals, ctx):
    """Data movement with constant indices: apply the primitive to the positions of the
    elements (integers), then pick the elements. ``None`` if an index is not constant."""
    name = prim.name
    if name in ("gather", "dynamic_slice", "dynamic_update_slice", "scatter"):
        data_slots = {"gather": (0,), "dynamic_slice": (0,), "dynamic_update_slice": (0, 1),
                      "scatter": (0, 2)}[name]
    elif name == "pad":
        data_slots = (0, 1)
    elif name == "concatenate":
        data_slots = tuple(range(len(invals)))
    else:
        data_slots = (0,)
    index_slots = [i for i in range(len(invals)) if i not in data_slots]
    consts = {i: const_value(invals[i], in_avals[i]) for i in index_slots}
    if any(c is None for c in consts.values()):
        return None
    pool = []
    pos_args = [consts.get(i) for i in range(len(invals))]
    offset = 0
    for i in data_slots:
        e = elements_of(invals[i], in_avals[i], ctx)
        pool.extend(e.flat)
        pos_args[i] = positions(e.shape) + offset
        offset += e.size
    pos_args = [np.asarray(a) for a in pos_args]
    out_pos = _REPLAY[name](params, *pos_args) if name in _REPLAY else None
    if out_pos is None and name == "scatter":
        out_pos = scatter_positions(params, *pos_args)
    elif out_pos is None:
        with jax.ensure_compile_time_eval():
            out_pos = np.asarray(prim.bind(*pos_args, **params))
    pool_arr = np.empty(len(pool), dtype=object)
    for i, v in enumerate(pool):
        pool_arr[i] = v
    return pool_arr[out_pos]


def _pad(e, value, config):
    """``lax.pad`` on an object array (low, high and interior padding; negative crops)."""
    out_shape, src, dst = [], [], []
    for n, (lo, hi, interior) in zip(e.shape, config):
        size = lo + hi + n + max(n - 1, 0) * interior
        out_shape.append(size)
        pos = lo + np.arange(n) * (interior + 1)
        keep = (pos >= 0) & (pos < size)
        src.append(np.arange(n)[keep])
        dst.append(pos[keep])
    out = np.empty(out_shape, dtype=object)
    for idx in np.ndindex(*out_shape):
        out[idx] = value
    if all(len(d) for d in dst):
        out[np.ix_(*dst)] = e[np.ix_(*src)]
    return out


def _scatter_add(params, invals, in_avals, ctx):
    """``operand.at[idx].add(updates)`` with constant indices, as sums of elements."""
    operand, _, updates = invals
    indices = const_value(invals[1], in_avals[1])
    if indices is None:
        return None
    base = elements_of(operand, in_avals[0], ctx).copy()
    upd = elements_of(updates, in_avals[2], ctx)
    n_out = base.size
    dn = params["dimension_numbers"]
    if (dn.update_window_dims == () and tuple(dn.inserted_window_dims) == tuple(range(base.ndim))
            and tuple(dn.scatter_dims_to_operand_dims) == tuple(range(base.ndim))
            and not getattr(dn, "operand_batching_dims", ())
            and indices.shape[-1] == base.ndim and indices.shape[:-1] == upd.shape):
        # Element-wise scatter (e.g. the transpose of ``x[jnp.array([i, j])]``): update k goes
        # to operand[indices[k]]; out-of-bounds updates are dropped, as in mode FILL_OR_DROP
        # and PROMISE_IN_BOUNDS.
        for k in np.ndindex(upd.shape):
            target = tuple(int(i) for i in indices[k])
            if all(0 <= i < n for i, n in zip(target, base.shape)):
                base[target] = add_scalars(base[target], upd[k])
        return base
    # Where each update element lands: scatter-add of its one-hot position vector.
    with jax.ensure_compile_time_eval():
        onehot = jnp.eye(upd.size, dtype=jnp.float32).reshape((upd.size,) + upd.shape)
        target = jax.vmap(lambda u: lax.scatter_add(
            jnp.zeros(base.shape, jnp.float32), jnp.asarray(indices), u,
            params["dimension_numbers"], mode=params["mode"]))(onehot)
    weights = np.asarray(target).reshape(upd.size, n_out)
    flat = base.reshape(-1)
    for k, u in enumerate(upd.flat):
        for o in np.nonzero(weights[k])[0]:
            flat[o] = add_scalars(flat[o], u)
    return flat.reshape(base.shape)


def _dot_general(params, invals, in_avals, ctx):
    (lc, rc), (lb, rb) = params["dimension_numbers"]
    a = elements_of(invals[0], in_avals[0], ctx)
    b = elements_of(invals[1], in_avals[1], ctx)
    lf = [d for d in range(a.ndim) if d not in lc and d not in lb]
    rf = [d for d in range(b.ndim) if d not in rc and d not in rb]
    a = np.transpose(a, list(lb) + lf + list(lc))
    b = np.transpose(b, list(rb) + rf + list(rc))
    nb, nc = len(lb), len(lc)
    bshape = a.shape[:nb]
    af, bf = a.shape[nb:a.ndim - nc], b.shape[nb:b.ndim - nc]
    cshape = a.shape[a.ndim - nc:]
    out = np.empty(bshape + af + bf, dtype=object)
    for bi in np.ndindex(bshape):
        for ai in np.ndindex(af):
            for bj in np.ndindex(bf):
                acc = 0.0
                for ci in np.ndindex(cshape):
                    x, y = a[bi + ai + ci], b[bi + bj + ci]
                    # A constant exact zero contributes nothing (a sparse product).
                    if (is_const(x) and not np.any(x)) or (is_const(y) and not np.any(y)):
                        continue
                    acc = add_scalars(acc, x * y)
                out[bi + ai + bj] = acc
    return out


def _reduce(name, params, invals, in_avals, ctx):
    a = elements_of(invals[0], in_avals[0], ctx)
    axes = tuple(params["axes"])
    keep = [d for d in range(a.ndim) if d not in axes]
    a = np.transpose(a, keep + list(axes))
    out_shape = a.shape[:len(keep)]
    out = np.empty(out_shape, dtype=object)
    op = _REDUCE[name]
    for i in np.ndindex(out_shape):
        vals = list(a[i].flat)
        if not vals:  # an empty reduction: the identity of the operation
            out[i] = _IDENTITY[name]
            continue
        acc = vals[0]
        for v in vals[1:]:
            acc = add_scalars(acc, v) if name == "reduce_sum" else op(acc, v)
        out[i] = acc
    return out


def _rule_elementwise(eqn, invals, in_avals, ctx):
    out_aval = eqn.outvars[0].aval
    if is_large(invals, in_avals) or not all(broadcastable(a.shape, out_aval.shape)
                                              for a in in_avals):
        return None
    es = [elements_of(x, a, ctx) if a.shape else elements_of(x, a, ctx).reshape(())
          for x, a in zip(invals, in_avals)]
    shape = out_aval.shape
    es = [np.broadcast_to(e, shape) for e in es]
    out = np.empty(shape, dtype=object)
    add = eqn.primitive.name in ("add", "add_any")
    for idx in np.ndindex(shape):
        vals = [e[idx] for e in es]
        r = (add_scalars(*vals) if add
             else _bind_elementwise(eqn.primitive, eqn.params, vals, out_aval))
        out[idx] = cast(r, out_aval)
    return [out]


def _rule_stack(eqn, invals, in_avals, ctx):
    es = [elements_of(x, a, ctx) for x, a in zip(invals, in_avals)]
    return [np.stack(es, axis=eqn.params["axis"])]


def _rule_unstack(eqn, invals, in_avals, ctx):
    e = elements_of(invals[0], in_avals[0], ctx)
    axis = eqn.params["axis"]
    return [np.take(e, i, axis=axis) for i in range(e.shape[axis])]


def _rule_iota(eqn, invals, in_avals, ctx):
    return [elements_of(iota_positions(eqn.params), eqn.outvars[0].aval, ctx)]


def _small(rule):
    """`rule`, applied only while the operands are small enough to split into elements."""

    @functools.wraps(rule)
    def wrapped(eqn, invals, in_avals, ctx):
        return None if is_large(invals, in_avals) else rule(eqn, invals, in_avals, ctx)

    return wrapped


def _first(invals, in_avals, ctx):
    return elements_of(invals[0], in_avals[0], ctx)


@_small
def _rule_squeeze(eqn, invals, in_avals, ctx):
    return [np.squeeze(_first(invals, in_avals, ctx), axis=tuple(eqn.params["dimensions"]))]


@_small
def _rule_reshape(eqn, invals, in_avals, ctx):
    if eqn.params.get("dimensions") is not None:
        return _rule_move(eqn, invals, in_avals, ctx)
    return [_first(invals, in_avals, ctx).reshape(eqn.params["new_sizes"])]


@_small
def _rule_pad(eqn, invals, in_avals, ctx):
    value = elements_of(invals[1], in_avals[1], ctx).reshape(())[()]
    return [_pad(_first(invals, in_avals, ctx), value, eqn.params["padding_config"])]


@_small
def _rule_transpose(eqn, invals, in_avals, ctx):
    return [np.transpose(_first(invals, in_avals, ctx), eqn.params["permutation"])]


@_small
def _rule_rev(eqn, invals, in_avals, ctx):
    return [np.flip(_first(invals, in_avals, ctx), axis=tuple(eqn.params["dimensions"]))]


@_small
def _rule_concatenate(eqn, invals, in_avals, ctx):
    return [np.concatenate([elements_of(x, a, ctx) for x, a in zip(invals, in_avals)],
                           axis=eqn.params["dimension"])]


@_small
def _rule_broadcast_in_dim(eqn, invals, in_avals, ctx):
    if len(invals) != 1:
        return _rule_move(eqn, invals, in_avals, ctx)
    e = _first(invals, in_avals, ctx)
    shape = tuple(eqn.params["shape"])
    expanded = [1] * len(shape)
    for src, dst in enumerate(eqn.params["broadcast_dimensions"]):
        expanded[dst] = e.shape[src]
    return [np.broadcast_to(e.reshape(expanded), shape)]


@_small
def _rule_slice(eqn, invals, in_avals, ctx):
    if eqn.params.get("strides") is not None:
        return _rule_move(eqn, invals, in_avals, ctx)
    sl = tuple(slice(s, e) for s, e in zip(eqn.params["start_indices"],
                                           eqn.params["limit_indices"]))
    return [_first(invals, in_avals, ctx)[sl]]


@_small
def _rule_move(eqn, invals, in_avals, ctx):
    out = _move(eqn.primitive, eqn.params, invals, in_avals, ctx)
    return None if out is None else [out]


@_small
def _rule_scatter_add(eqn, invals, in_avals, ctx):
    out = _scatter_add(eqn.params, invals, in_avals, ctx)
    return None if out is None else [out]


@_small
def _rule_dot_general(eqn, invals, in_avals, ctx):
    return [cast_all(_dot_general(eqn.params, invals, in_avals, ctx), eqn.outvars[0].aval)]


@_small
def _rule_reduce(eqn, invals, in_avals, ctx):
    return [cast_all(_reduce(eqn.primitive.name, eqn.params, invals, in_avals, ctx),
                      eqn.outvars[0].aval)]


#: The rule of each primitive of ``jax.lax`` handled element by element.
LAX_RULES = {
    **{name: _rule_elementwise for name in _ELEMENTWISE},
    **{name: _rule_move for name in _MOVE},
    **{name: _rule_reduce for name in _REDUCE},
    "stack": _rule_stack,
    "unstack": _rule_unstack,
    "iota": _rule_iota,
    "squeeze": _rule_squeeze,
    "reshape": _rule_reshape,
    "pad": _rule_pad,
    "transpose": _rule_transpose,
    "rev": _rule_rev,
    "concatenate": _rule_concatenate,
    "broadcast_in_dim": _rule_broadcast_in_dim,
    "slice": _rule_slice,
    "scatter-add": _rule_scatter_add,
    "dot_general": _rule_dot_general,
}
