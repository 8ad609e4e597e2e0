"""The JAX internals the engine relies on, behind one door.

Supported: the jax versions of the ``jax`` dependency in pyproject.toml (``>=0.10.2,<0.11``;
``tests/engine/test_jax_compat.py`` checks the installed version against that range and each
function below on an example with a known answer, so that a jax upgrade that changes one of
them fails there first, by name).

The element-wise batch (:func:`memjax.elementwise_batch`) evaluates a jaxpr itself, and the
lockstep batch chooses its Runge-Kutta stages by the mode of differentiation. JAX has no
public API for either, so they read:

- ``jax.extend.core.Literal``: a constant written into a jaxpr equation instead of a variable
  (:func:`is_literal`, :func:`literal_value`).
- the parameters of the call-like primitives that hold a sub-jaxpr (``jit``, ``closed_call``,
  ``remat``, ``custom_vjp_call``, ...; :data:`CALL_PRIMITIVES`, :func:`sub_jaxpr`), of
  ``cond`` (its ``branches``; :func:`cond_branch`), of ``platform_index`` (its
  ``platforms``; :func:`platform_groups`), and of ``custom_jvp_call`` (its primal jaxpr, its
  operand count of consts and its JVP jaxpr, built by ``jvp_jaxpr_fun`` for the operands
  that have tangents; :func:`custom_jvp_call`), so that a ``jax.custom_jvp`` rule survives
  the element-wise evaluation;
- ``scatter``'s ``update_jaxpr``, a computation on the operand's dtype that must be rebuilt
  when the scatter is replayed on integer element positions (:func:`scatter_positions`);
- the class of JAX's reverse-mode tracer (``LinearizeTracer``) and the ``val`` a batching
  tracer wraps (:func:`in_reverse_mode`).

The parameters of the ``jax.lax`` primitives that mirror the keyword arguments of their
public ``jax.lax`` functions (``dimension_numbers``, ``axes``, ``padding_config``, ...) are
read where each primitive's rule is (:mod:`._elementwise_rules`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import numpy as np
from jax import lax
from jax.custom_derivatives import SymbolicZero
from jax.extend import core as jex_core

#: Primitives that call a sub-jaxpr on their operands unchanged (their primal, for the
#: custom-derivative ones); :func:`sub_jaxpr` finds it.
CALL_PRIMITIVES = ("pjit", "jit", "closed_call", "core_call", "custom_vjp_call",
                   "custom_vjp_call_jaxpr", "remat", "checkpoint", "custom_lin")
_SUB_JAXPR_KEYS = ("jaxpr", "call_jaxpr", "fun_jaxpr")


def is_tracer(x) -> bool:
    """Whether `x` is a JAX tracer (a value inside a transformation), not a concrete array."""
    return isinstance(x, jax.core.Tracer)


def is_literal(var) -> bool:
    """Whether an operand of a jaxpr equation is a literal constant, not a variable."""
    return isinstance(var, jex_core.Literal)


def literal_value(var) -> np.ndarray:
    """The value of a literal operand (:func:`is_literal`), in its jaxpr dtype."""
    return np.asarray(var.val, dtype=var.aval.dtype)


def sub_jaxpr(eqn) -> tuple[Any, tuple] | None:
    """``(jaxpr, consts)`` that a call-like equation evaluates, or ``None`` if it holds none."""
    for key in _SUB_JAXPR_KEYS:
        if key in eqn.params:
            j = eqn.params[key]
            if hasattr(j, "consts"):
                return j.jaxpr, j.consts
            return j, ()
    return None


def cond_branch(eqn, index: int) -> tuple[Any, tuple]:
    """``(jaxpr, consts)`` of branch `index` of a ``cond`` equation."""
    branch = eqn.params["branches"][index]
    return branch.jaxpr, branch.consts


def platform_groups(eqn) -> tuple:
    """The platform groups of a ``platform_index`` equation (``lax.platform_dependent``): a
    tuple of platform-name tuples, ``None`` for the default branch."""
    return eqn.params["platforms"]


class CustomJvpCall(NamedTuple):
    """The parts of a ``custom_jvp_call`` equation.

    - `num_consts`: how many leading operands are the primal's closed-over constants (they
      have no tangent in the JVP jaxpr).
    - `jaxpr`, `consts`: the primal function.
    - `symbolic_zeros`: whether the rule was defined with ``symbolic_zeros=True``.
    - `jvp`: ``jvp(in_zeros) -> (jaxpr, consts, out_zeros)``; `in_zeros` says for each
      non-constant operand whether its tangent is left out (a symbolic zero); the jaxpr takes
      the primal operands, then the tangents that are not left out, and returns the primal
      outputs, then the tangents that are not zero (`out_zeros`).
    """

    num_consts: int
    jaxpr: Any
    consts: tuple
    symbolic_zeros: bool
    jvp: Any


def custom_jvp_call(eqn) -> CustomJvpCall:
    """The primal and the JVP rule of a ``custom_jvp_call`` equation (:class:`CustomJvpCall`)."""
    p = eqn.params
    closed = p["call_jaxpr"]
    thunk = p["jvp_jaxpr_fun"]

    def jvp(in_zeros):
        jaxpr, consts, out_zeros = thunk.call_wrapped(*in_zeros)
        return jaxpr, consts, list(out_zeros)

    return CustomJvpCall(p["num_consts"], closed.jaxpr, closed.consts, bool(p["symbolic_zeros"]),
                         jvp)


def is_symbolic_zero(tangent) -> bool:
    """Whether a tangent passed to a ``custom_jvp`` rule with ``symbolic_zeros=True`` is a
    symbolic zero (the operand is not differentiated)."""
    return isinstance(tangent, SymbolicZero)


def scatter_positions(params, operand, indices, updates) -> np.ndarray:
    """A ``scatter`` equation (its `params`) replayed on integer arrays, at trace time: where
    each element of `operand` and `updates` ends up. The equation's ``update_jaxpr`` computes
    in the original dtype, so the scatter is rebuilt from its other parameters."""
    with jax.ensure_compile_time_eval():
        return np.asarray(lax.scatter(operand, indices, updates, params["dimension_numbers"],
                                      indices_are_sorted=params["indices_are_sorted"],
                                      unique_indices=params["unique_indices"],
                                      mode=params["mode"]))


def in_reverse_mode(tree) -> bool:
    """Whether a leaf of `tree` carries the tracer of JAX's reverse mode (``jax.grad`` and
    ``jax.vjp`` linearize their function; forward mode has its own tracer), looking through
    batching tracers (``vmap``) to the value they map over. JAX has no public query for this,
    so the tracer's class name is read; an unknown tracer counts as not reverse mode, which in
    :func:`memjax.simulate_batch` only chooses the slower-compiling but correct unrolled
    stages."""
    for leaf in jax.tree_util.tree_leaves(tree):
        seen = 0
        while is_tracer(leaf) and seen < 32:
            if type(leaf).__name__ == "LinearizeTracer":
                return True
            # A batching tracer holds the value it maps over; a jit tracer holds nothing.
            leaf = getattr(leaf, "val", None)
            seen += 1
    return False
