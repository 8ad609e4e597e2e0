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
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.custom_derivatives import SymbolicZero
from jax.extend import core as jex_core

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
# Leaves larger than this stay whole arrays (batch trailing) until an element is needed.
_MAX_SPLIT = 256


class _Batch:
    """Shape and dtype context of one evaluation: the batch size."""

    def __init__(self, size: int):
        self.size = size


def _is_const(e) -> bool:
    """A trace-time constant scalar or numeric array (not an object array of elements)."""
    if isinstance(e, np.ndarray):
        return e.dtype != object
    return isinstance(e, np.generic | int | float | bool)


def _const_value(x, aval):
    """The value of an operand as a NumPy array if it is known at trace time, else ``None``."""
    if isinstance(x, _Whole):
        if isinstance(x.array, jax.core.Tracer) or x.batched:
            return None
        return np.asarray(x.array)
    if isinstance(x, np.ndarray) and x.dtype == object:
        if not all(_is_const(v) for v in x.flat):
            return None
        return np.array([np.asarray(v) for v in x.flat], dtype=aval.dtype).reshape(x.shape)
    return np.asarray(x, dtype=aval.dtype)


def _elems(x, aval, ctx) -> np.ndarray:
    """Object array of shape ``aval.shape`` whose entries are scalars (constants or (B,)/()
    tracers)."""
    if isinstance(x, np.ndarray) and x.dtype == object:
        return x
    if isinstance(x, _Whole):
        return x.split()
    if isinstance(x, jax.Array | jax.core.Tracer):
        if tuple(aval.shape) == ():
            out = np.empty((), dtype=object)
            out[()] = x
            return out
        return _Whole(x, x.ndim == len(aval.shape) + 1).split()
    a = np.asarray(x, dtype=aval.dtype)
    out = np.empty(a.shape, dtype=object)
    for idx in np.ndindex(a.shape):
        out[idx] = a[idx]
    return out


class _Whole:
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


def _whole(x, aval, ctx):
    """The array form of an operand: ``(array, batched)``."""
    if isinstance(x, _Whole):
        return x.array, x.batched
    e = _elems(x, aval, ctx)
    batched = any(_is_batched(v) for v in e.flat)
    if not batched:
        flat = [jnp.asarray(v, aval.dtype) for v in e.flat]
        arr = (jnp.stack(flat) if flat else jnp.zeros((0,), aval.dtype)).reshape(aval.shape)
        return arr, False
    flat = [jnp.broadcast_to(jnp.asarray(v, aval.dtype), (ctx.size,)) for v in e.flat]
    arr = (jnp.stack(flat) if flat else jnp.zeros((0, ctx.size), aval.dtype))
    return arr.reshape(tuple(aval.shape) + (ctx.size,)), True


def _is_batched(v) -> bool:
    return not _is_const(v) and jnp.ndim(v) == 1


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
    if all(_is_const(v) for v in values):
        folded = _numpy_const(prim.name, params, [np.asarray(v) for v in values], out_aval)
        if folded is not None:
            return folded
        with jax.ensure_compile_time_eval():
            return np.asarray(prim.bind(*[np.asarray(v) for v in values], **params))
    values = [np.asarray(v) if _is_const(v) else v for v in values]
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


def _positions(shape) -> np.ndarray:
    return np.arange(math.prod(shape), dtype=np.int32).reshape(shape)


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
    consts = {i: _const_value(invals[i], in_avals[i]) for i in index_slots}
    if any(c is None for c in consts.values()):
        return None
    pool = []
    pos_args = [consts.get(i) for i in range(len(invals))]
    offset = 0
    for i in data_slots:
        e = _elems(invals[i], in_avals[i], ctx)
        pool.extend(e.flat)
        pos_args[i] = _positions(e.shape) + offset
        offset += e.size
    pos_args = [np.asarray(a) for a in pos_args]
    if name == "scatter":
        # Positions are integers: the update computation of the jaxpr is on floats; rebuild it.
        params = dict(params)
        params.pop("update_jaxpr", None)
        params.pop("update_consts", None)
        with jax.ensure_compile_time_eval():
            out_pos = np.asarray(lax.scatter(pos_args[0], pos_args[1], pos_args[2],
                                             params["dimension_numbers"],
                                             indices_are_sorted=params["indices_are_sorted"],
                                             unique_indices=params["unique_indices"],
                                             mode=params["mode"]))
    else:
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
    indices = _const_value(invals[1], in_avals[1])
    if indices is None:
        return None
    base = _elems(operand, in_avals[0], ctx).copy()
    upd = _elems(updates, in_avals[2], ctx)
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
                base[target] = _add(base[target], upd[k])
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
            flat[o] = _add(flat[o], u)
    return flat.reshape(base.shape)


def _add(a, b):
    if _is_const(a) and not np.any(a):
        return b
    if _is_const(b) and not np.any(b):
        return a
    return a + b


def _dot_general(params, invals, in_avals, ctx):
    (lc, rc), (lb, rb) = params["dimension_numbers"]
    a = _elems(invals[0], in_avals[0], ctx)
    b = _elems(invals[1], in_avals[1], ctx)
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
                    if (_is_const(x) and not np.any(x)) or (_is_const(y) and not np.any(y)):
                        continue
                    acc = _add(acc, x * y)
                out[bi + ai + bj] = acc
    return out


def _reduce(name, params, invals, in_avals, ctx):
    a = _elems(invals[0], in_avals[0], ctx)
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
            acc = _add(acc, v) if name == "reduce_sum" else op(acc, v)
        out[i] = acc
    return out


def _cast(v, aval):
    """A scalar in the output dtype of its jaxpr variable."""
    if _is_const(v):
        return np.asarray(v, dtype=aval.dtype)
    return v if v.dtype == aval.dtype else v.astype(aval.dtype)


def _cast_all(e, aval):
    out = np.empty(e.shape, dtype=object)
    for idx in np.ndindex(e.shape):
        out[idx] = _cast(e[idx], aval)
    return out


def _eval_jaxpr(jaxpr, consts, args, ctx):
    env = {}

    def read(v):
        if isinstance(v, jex_core.Literal):
            return np.asarray(v.val, dtype=v.aval.dtype)
        return env[v]

    for v, c in zip(jaxpr.constvars, consts):
        env[v] = c if isinstance(c, _Whole | np.ndarray) else _Whole(c, False)
    for v, a in zip(jaxpr.invars, args):
        env[v] = a
    for eqn in jaxpr.eqns:
        invals = [read(v) for v in eqn.invars]
        in_avals = [v.aval for v in eqn.invars]
        outs = _eval_eqn(eqn, invals, in_avals, ctx)
        for v, o in zip(eqn.outvars, outs):
            env[v] = o
    return [read(v) for v in jaxpr.outvars]


def _sub_jaxpr(eqn):
    p = eqn.params
    for key in ("jaxpr", "call_jaxpr", "fun_jaxpr"):
        if key in p:
            j = p[key]
            if hasattr(j, "consts"):
                return j.jaxpr, j.consts
            return j, ()
    return None


# -- the rules, one per primitive ------------------------------------------------------------
# Each rule is ``rule(eqn, invals, in_avals, ctx) -> list of outputs``, or ``None`` where it
# does not apply (then the primitive falls back to ``jax.vmap``, see `_fallback`). Rules that
# work element by element apply only while the operands are small (`_is_large`).

_CALLS = ("pjit", "jit", "closed_call", "core_call", "custom_vjp_call",
          "custom_vjp_call_jaxpr", "remat", "checkpoint", "custom_lin")


def _rule_call(eqn, invals, in_avals, ctx):
    sub = _sub_jaxpr(eqn)
    if sub is None:
        return None
    # A custom_jvp/custom_vjp call's own consts are its leading operands: all of the operands
    # go to the primal jaxpr unchanged.
    jaxpr, consts = sub
    return _eval_jaxpr(jaxpr, consts, invals, ctx)


def _rule_custom_jvp(eqn, invals, in_avals, ctx):
    """A ``jax.custom_jvp`` call, evaluated element-wise with its derivative rule kept.

    The call's primal jaxpr and its JVP jaxpr are both evaluated element-wise, joined again by
    a ``jax.custom_jvp`` over the non-constant elements of the operands, so that JAX
    differentiates the batched function by the rule (e.g. the mass solve's
    ``dy = M⁻¹ (db − dM y)``, ``memjax/engine/_masssolve.py``) rather than through the
    operations of the primal. Each output element is a batch vector if any operand element
    is one, else a scalar.
    """
    if _is_large(invals, in_avals):
        return _rule_call(eqn, invals, in_avals, ctx)
    params = eqn.params
    num_consts = params["num_consts"]
    closed = params["call_jaxpr"]
    jvp_thunk = params["jvp_jaxpr_fun"]
    elems = [_elems(x, a, ctx) for x, a in zip(invals, in_avals)]
    slots = [(k, i) for k, e in enumerate(elems) for i, v in enumerate(e.flat)
             if not _is_const(v)]
    if not slots:
        return _rule_call(eqn, invals, in_avals, ctx)
    values = [elems[k].flat[i] for k, i in slots]
    shape = (ctx.size,) if any(_is_batched(v) for v in values) else ()
    out_avals = [v.aval for v in eqn.outvars]

    def differentiable(aval):
        return jnp.issubdtype(aval.dtype, jnp.inexact)

    def rebuild(vs, zero=False):
        out = [np.empty(e.shape, dtype=object) for e in elems]
        for k, e in enumerate(elems):
            for i, v in enumerate(e.flat):
                out[k].flat[i] = (np.zeros((), in_avals[k].dtype if differentiable(in_avals[k])
                                           else jax.dtypes.float0) if zero else v)
        for (k, i), v in zip(slots, vs):
            if v is not None and not (zero and not differentiable(in_avals[k])):
                out[k].flat[i] = v
        return out

    def flat(outs, avals, tangent=False):
        leaves = []
        for o, aval in zip(outs, avals):
            if tangent and not differentiable(aval):
                leaves.extend(np.zeros(shape, jax.dtypes.float0)
                              for _ in range(math.prod(aval.shape)))
                continue
            for v in _elems(o, aval, ctx).flat:
                leaves.append(jnp.broadcast_to(jnp.asarray(v, aval.dtype), shape))
        return leaves

    def unflat(leaves):
        outs, pos = [], 0
        for aval in out_avals:
            n = math.prod(aval.shape)
            e = np.empty(n, dtype=object)
            for i in range(n):
                e[i] = leaves[pos + i]
            outs.append(e.reshape(aval.shape))
            pos += n
        return outs

    @jax.custom_jvp
    def call(*vs):
        return flat(_eval_jaxpr(closed.jaxpr, closed.consts, rebuild(vs), ctx), out_avals)

    def call_jvp(primals, tangents):
        # Symbolic zeros (`symbolic_zeros=True`): an operand none of whose elements has a
        # tangent is left out of the JVP jaxpr, as JAX leaves it out of a primal's JVP.
        # A rule without symbolic zeros gets every tangent, zeros included (float0 ones for
        # integer operands), as JAX would pass them.
        tangents = [None if isinstance(t, SymbolicZero) else t for t in tangents]
        moving = {k for (k, _), t in zip(slots, tangents) if t is not None}
        in_zeros = [params["symbolic_zeros"]
                    and not (differentiable(in_avals[k]) and k in moving)
                    for k in range(num_consts, len(invals))]
        ins = rebuild(primals)[num_consts:]
        tins = rebuild(tangents, zero=True)[num_consts:]
        jaxpr, consts, out_zeros = jvp_thunk.call_wrapped(*in_zeros)
        outs = _eval_jaxpr(jaxpr, consts,
                           ins + [t for t, z in zip(tins, in_zeros) if not z], ctx)
        primal_outs, nonzero = outs[:len(out_avals)], iter(outs[len(out_avals):])
        tangent_outs = [np.zeros(aval.shape, aval.dtype) if z else next(nonzero)
                        for z, aval in zip(out_zeros, out_avals)]
        return (flat(primal_outs, out_avals), flat(tangent_outs, out_avals, tangent=True))

    call.defjvp(call_jvp, symbolic_zeros=True)
    return unflat(call(*values))


def _rule_platform_index(eqn, invals, in_avals, ctx):
    dtype = eqn.outvars[0].aval.dtype
    return [np.asarray(_platform_index(eqn.params["platforms"]), dtype=dtype)]


def _rule_elementwise(eqn, invals, in_avals, ctx):
    out_aval = eqn.outvars[0].aval
    if _is_large(invals, in_avals) or not all(_broadcastable(a.shape, out_aval.shape)
                                              for a in in_avals):
        return None
    es = [_elems(x, a, ctx) if a.shape else _elems(x, a, ctx).reshape(())
          for x, a in zip(invals, in_avals)]
    shape = out_aval.shape
    es = [np.broadcast_to(e, shape) for e in es]
    out = np.empty(shape, dtype=object)
    add = eqn.primitive.name in ("add", "add_any")
    for idx in np.ndindex(shape):
        vals = [e[idx] for e in es]
        r = _add(*vals) if add else _bind_elementwise(eqn.primitive, eqn.params, vals, out_aval)
        out[idx] = _cast(r, out_aval)
    return [out]


def _rule_stack(eqn, invals, in_avals, ctx):
    es = [_elems(x, a, ctx) for x, a in zip(invals, in_avals)]
    return [np.stack(es, axis=eqn.params["axis"])]


def _rule_unstack(eqn, invals, in_avals, ctx):
    e = _elems(invals[0], in_avals[0], ctx)
    axis = eqn.params["axis"]
    return [np.take(e, i, axis=axis) for i in range(e.shape[axis])]


def _rule_iota(eqn, invals, in_avals, ctx):
    with jax.ensure_compile_time_eval():
        return [_elems(np.asarray(eqn.primitive.bind(**eqn.params)), eqn.outvars[0].aval, ctx)]


def _small(rule):
    """`rule`, applied only while the operands are small enough to split into elements."""

    @functools.wraps(rule)
    def wrapped(eqn, invals, in_avals, ctx):
        return None if _is_large(invals, in_avals) else rule(eqn, invals, in_avals, ctx)

    return wrapped


def _first(invals, in_avals, ctx):
    return _elems(invals[0], in_avals[0], ctx)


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
    value = _elems(invals[1], in_avals[1], ctx).reshape(())[()]
    return [_pad(_first(invals, in_avals, ctx), value, eqn.params["padding_config"])]


@_small
def _rule_transpose(eqn, invals, in_avals, ctx):
    return [np.transpose(_first(invals, in_avals, ctx), eqn.params["permutation"])]


@_small
def _rule_rev(eqn, invals, in_avals, ctx):
    return [np.flip(_first(invals, in_avals, ctx), axis=tuple(eqn.params["dimensions"]))]


@_small
def _rule_concatenate(eqn, invals, in_avals, ctx):
    return [np.concatenate([_elems(x, a, ctx) for x, a in zip(invals, in_avals)],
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
    return [_cast_all(_dot_general(eqn.params, invals, in_avals, ctx), eqn.outvars[0].aval)]


@_small
def _rule_reduce(eqn, invals, in_avals, ctx):
    return [_cast_all(_reduce(eqn.primitive.name, eqn.params, invals, in_avals, ctx),
                      eqn.outvars[0].aval)]


def _rule_cond(eqn, invals, in_avals, ctx):
    index = _const_value(invals[0], in_avals[0])
    if index is None:
        return None
    branch = eqn.params["branches"][int(index)]
    return _eval_jaxpr(branch.jaxpr, branch.consts, invals[1:], ctx)


_RULES = {
    **{name: _rule_call for name in _CALLS},
    "custom_jvp_call": _rule_custom_jvp,
    **{name: _rule_elementwise for name in _ELEMENTWISE},
    **{name: _rule_move for name in _MOVE},
    **{name: _rule_reduce for name in _REDUCE},
    "platform_index": _rule_platform_index,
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
    "cond": _rule_cond,
}


def _eval_eqn(eqn, invals, in_avals, ctx):
    rule = _RULES.get(eqn.primitive.name)
    out = None if rule is None else rule(eqn, invals, in_avals, ctx)
    return _fallback(eqn, invals, in_avals, ctx) if out is None else out


def _broadcastable(shape, target) -> bool:
    try:
        return np.broadcast_shapes(tuple(shape), tuple(target)) == tuple(target)
    except ValueError:
        return False


def _platform_index(platforms) -> int:
    """The branch ``lax.platform_dependent`` takes on the default backend (the branches are
    alternative implementations of the same function)."""
    backend = jax.default_backend()
    default = None
    for i, group in enumerate(platforms):
        if group is None:
            default = i
        elif backend in group:
            return i
    if default is None:
        raise NotImplementedError(f"no implementation for platform {backend!r}")
    return default


def _is_large(invals, in_avals) -> bool:
    return any(isinstance(x, _Whole) and math.prod(a.shape) > _MAX_SPLIT
               for x, a in zip(invals, in_avals))


def _fallback(eqn, invals, in_avals, ctx):
    """Any other primitive: ``jax.vmap`` of it alone, the batch as the trailing axis."""
    arrays, axes = [], []
    for x, a in zip(invals, in_avals):
        arr, batched = _whole(x, a, ctx)
        arrays.append(arr)
        axes.append(arr.ndim - 1 if batched else None)
    prim, params = eqn.primitive, eqn.params

    def bind(*xs):
        out = prim.bind(*xs, **params)
        return out if prim.multiple_results else [out]

    if any(ax is not None for ax in axes):
        outs = jax.vmap(bind, in_axes=axes, out_axes=-1)(*arrays)
        return [_Whole(o, True) for o in outs]
    outs = bind(*arrays)
    return [_Whole(o, False) for o in outs]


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
                inputs.append(_Whole(leaf, True))
            elif leaf.shape == tuple(shape):
                inputs.append(_Whole(leaf, False))
            else:
                raise ValueError(f"a leaf of shape {leaf.shape} must have the shape of its "
                                 f"example {tuple(shape)}, plus a trailing batch axis of "
                                 f"length {batch_size}")
        outs = _eval_jaxpr(closed.jaxpr, closed.consts, inputs, ctx)
        arrays = [_whole(o, v.aval, ctx) for o, v in zip(outs, closed.jaxpr.outvars)]
        arrays = [a if b else jnp.broadcast_to(a[..., None], a.shape + (batch_size,))
                  for a, b in arrays]
        return jax.tree_util.tree_unflatten(out_tree, arrays)

    return batched
