"""The element-wise batch's rules for primitives that evaluate sub-jaxprs (:mod:`._elementwise`).

Calls (``jit``, ``remat``, custom-derivative primals) are evaluated element-wise in place; a
``jax.custom_jvp`` call keeps its derivative rule; a ``cond`` with a constant index and
``lax.platform_dependent`` take their branch at trace time. Each rule has the signature of
:mod:`._elementwise_rules`; ``ctx.eval_jaxpr(jaxpr, consts, args)`` evaluates a sub-jaxpr.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from ._elements import const_value, elements_of, is_batched, is_const, is_large
from ._jax_compat import (
    CALL_PRIMITIVES,
    cond_branch,
    custom_jvp_call,
    is_symbolic_zero,
    platform_groups,
    sub_jaxpr,
)


def _rule_call(eqn, invals, in_avals, ctx):
    """A call of a sub-jaxpr (``jit``, ``remat``, a custom-derivative primal, ...)."""
    sub = sub_jaxpr(eqn)
    if sub is None:
        return None
    # A custom_jvp/custom_vjp call's own consts are its leading operands: all of the operands
    # go to the primal jaxpr unchanged.
    jaxpr, consts = sub
    return ctx.eval_jaxpr(jaxpr, consts, invals)


def _rule_custom_jvp(eqn, invals, in_avals, ctx):
    """A ``jax.custom_jvp`` call, evaluated element-wise with its derivative rule kept.

    The call's primal jaxpr and its JVP jaxpr are both evaluated element-wise, joined again by
    a ``jax.custom_jvp`` over the non-constant elements of the operands, so that JAX
    differentiates the batched function by the rule (e.g. the mass solve's
    ``dy = M⁻¹ (db − dM y)``, ``memjax/engine/_masssolve.py``) rather than through the
    operations of the primal. Each output element is a batch vector if any operand element
    is one, else a scalar.
    """
    if is_large(invals, in_avals):
        return _rule_call(eqn, invals, in_avals, ctx)
    parts = custom_jvp_call(eqn)
    num_consts = parts.num_consts
    elems = [elements_of(x, a, ctx) for x, a in zip(invals, in_avals)]
    slots = [(k, i) for k, e in enumerate(elems) for i, v in enumerate(e.flat)
             if not is_const(v)]
    if not slots:
        return _rule_call(eqn, invals, in_avals, ctx)
    values = [elems[k].flat[i] for k, i in slots]
    shape = (ctx.size,) if any(is_batched(v) for v in values) else ()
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
            for v in elements_of(o, aval, ctx).flat:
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
        return flat(ctx.eval_jaxpr(parts.jaxpr, parts.consts, rebuild(vs)), out_avals)

    def call_jvp(primals, tangents):
        # Symbolic zeros (`symbolic_zeros=True`): an operand none of whose elements has a
        # tangent is left out of the JVP jaxpr, as JAX leaves it out of a primal's JVP.
        # A rule without symbolic zeros gets every tangent, zeros included (float0 ones for
        # integer operands), as JAX would pass them.
        tangents = [None if is_symbolic_zero(t) else t for t in tangents]
        moving = {k for (k, _), t in zip(slots, tangents) if t is not None}
        in_zeros = [parts.symbolic_zeros
                    and not (differentiable(in_avals[k]) and k in moving)
                    for k in range(num_consts, len(invals))]
        ins = rebuild(primals)[num_consts:]
        tins = rebuild(tangents, zero=True)[num_consts:]
        jaxpr, consts, out_zeros = parts.jvp(in_zeros)
        outs = ctx.eval_jaxpr(jaxpr, consts, ins + [t for t, z in zip(tins, in_zeros) if not z])
        primal_outs, nonzero = outs[:len(out_avals)], iter(outs[len(out_avals):])
        tangent_outs = [np.zeros(aval.shape, aval.dtype) if z else next(nonzero)
                        for z, aval in zip(out_zeros, out_avals)]
        return (flat(primal_outs, out_avals), flat(tangent_outs, out_avals, tangent=True))

    call.defjvp(call_jvp, symbolic_zeros=True)
    return unflat(call(*values))


def _rule_platform_index(eqn, invals, in_avals, ctx):
    """``lax.platform_dependent``'s branch index: a constant, the default backend's."""
    dtype = eqn.outvars[0].aval.dtype
    return [np.asarray(_platform_index(platform_groups(eqn)), dtype=dtype)]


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


def _rule_cond(eqn, invals, in_avals, ctx):
    """A ``cond`` with a constant index: the branch it takes; else ``None`` (``jax.vmap``)."""
    index = const_value(invals[0], in_avals[0])
    if index is None:
        return None
    jaxpr, consts = cond_branch(eqn, int(index))
    return ctx.eval_jaxpr(jaxpr, consts, invals[1:])


#: The rule of each primitive that evaluates a sub-jaxpr.
CALL_RULES = {
    **{name: _rule_call for name in CALL_PRIMITIVES},
    "custom_jvp_call": _rule_custom_jvp,
    "platform_index": _rule_platform_index,
    "cond": _rule_cond,
}
