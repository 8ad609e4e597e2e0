"""The check of a model before its first run: its functions evaluated once at the initial state.

A model's functions fail in ways that JAX does not report where they happen. An array read
past its end is not an error: JAX clamps the index (``zeta_dot[2]`` of a 2-vector reads
``zeta_dot[1]``), so a Lagrangian that reads a coordinate the system does not have runs and
returns numbers. A Lagrangian that returns a vector fails only inside the derivatives taken
from it, with a message about gradients; forces of the wrong shape fail inside the solver.

So before a system's first run, :func:`check_model` evaluates L̄ (or L), D̄, Q, every
constraint and the auxiliary rates at the initial state:

- their output shapes, from one trace each at abstract values (``jax.make_jaxpr``: no
  computation, so it works on the abstract values inside ``jax.jit``, ``jax.vmap`` and
  ``jax.grad`` too);
- every array read with indices known only at run time (gather, dynamic slice, scatter;
  JAX traces an in-range static ``x[i]`` as a slice, which cannot read out of range, and an
  out-of-range one as a clamped dynamic slice), under
  ``jax.experimental.checkify``'s index checks, on concrete values: the traced programs of
  the functions that have such reads, compiled as one program and run once. Under
  ``jax.vmap`` and ``jax.grad`` the values are tracers; the concrete values behind them are
  used where JAX keeps them (the first member of a batch, the primal of a derivative); inside a
  user's ``jax.jit`` there are none, and only the shapes are checked until a later call with
  concrete values.

Each fault raises one `ValueError` naming the function and the fault. The result is kept per
system and per structure of the state and the arguments (shapes, dtypes, static fields), so
later calls pay only the look-up; another initial state of the same structure is not checked
again.
"""

from __future__ import annotations

import re

import equinox as eqx
import jax
import jax.extend.core as jax_core
import jax.numpy as jnp
import numpy as np
from jax.experimental import checkify

from ._system import IntegratedLagrangian

#: Whether :func:`check_model` runs (an internal switch; the model-check benchmark turns it off
#: to measure what the check costs).
ENABLED = True

#: What has been checked: key -> "indices" (shapes and indices), or the traced programs of a
#: system whose shapes were checked on abstract values only (inside a user's ``jax.jit``).
_CHECKED: dict = {}
_MAX_ENTRIES = 1024


def _describe(fn) -> str:
    return getattr(fn, "__qualname__", None) or type(fn).__name__


def _roles(system):
    """``(role, function, calling convention)`` of every user function of `system`: ``"el"``
    for ``f(t, q, q̇, args)``, ``"state"`` for ``f(t, state, args)``."""
    roles = [("lagrangian", system.lagrangian, "el")]
    if system.dissipation is not None:
        roles.append(("dissipation", system.dissipation, "el"))
    if system.forces is not None:
        roles.append(("forces", system.forces, "state"))
    if system.aux_rate is not None:
        roles.append(("aux_rate", system.aux_rate, "state"))
    roles += [(f"constraints[{name!r}]", g, "state") for name, g in system.constraints]
    return roles


def _coordinates(system, state):
    # The integrated method's L̄(t, ζ, ζ̇), the classical L(t, x, ẋ) (memjax/engine/_system.py).
    if isinstance(system, IntegratedLagrangian):
        return state.zeta, state.x
    return state.x, state.v


def _call(system, convention, fn, t, state, args):
    if convention == "el":
        q, qdot = _coordinates(system, state)
        return fn(t, q, qdot, args)
    return fn(t, state, args)


def _expected_shape(system, role):
    if role == "forces":
        return (system.n_dof,), f"(n_dof,) = ({system.n_dof},)"
    if role == "aux_rate":
        return (system.n_aux,), f"(n_aux,) = ({system.n_aux},), the shape of the aux state"
    return (), "() (a scalar)"


def _one_line(text: str) -> str:
    return re.sub(r"\s+", " ", str(text)).strip()


def _is_dynamic(x) -> bool:
    return eqx.is_array(x) or isinstance(x, jax.ShapeDtypeStruct)


def _trace(system, t, state, args):
    """Trace every function of `system` once at abstract values (``jax.make_jaxpr``: no
    computation), check its output shape against what the engine needs, and return the
    traced programs (one per function, inputs: the array leaves of ``(t, state, args)``)."""
    dynamic, static = eqx.partition((t, state, args), _is_dynamic)
    flat, treedef = jax.tree_util.tree_flatten(dynamic)
    abstract = [jax.ShapeDtypeStruct(jnp.shape(a), jnp.result_type(a)) for a in flat]
    programs = []
    for role, fn, convention in _roles(system):
        label = f"{role} ({_describe(fn)})"

        def member(*leaves, fn=fn, convention=convention):
            t_, s_, a_ = eqx.combine(jax.tree_util.tree_unflatten(treedef, leaves), static)
            return _call(system, convention, fn, t_, s_, a_)

        try:
            program, out = jax.make_jaxpr(member, return_shape=True)(*abstract)
        except ValueError as exc:
            raise ValueError(f"{label} fails at the initial state: {_one_line(exc)}") from None
        except Exception as exc:  # a user's function may raise anything while it is traced
            raise ValueError(f"{label} fails at the initial state: {type(exc).__name__}: "
                             f"{_one_line(exc)}") from None
        leaves = jax.tree_util.tree_leaves(out)
        shape, allowed = _expected_shape(system, role)
        if len(leaves) != 1:
            raise ValueError(f"{label} must return one array of shape {allowed} "
                             f"(got {type(out).__name__} with {len(leaves)} arrays)")
        got = tuple(leaves[0].shape)
        if got != shape:
            raise ValueError(f"{label} must return shape {allowed} (got shape {got})")
        if role in ("lagrangian", "dissipation") and not jnp.issubdtype(leaves[0].dtype,
                                                                         jnp.inexact):
            raise ValueError(f"{label} must return a floating-point scalar "
                             f"(got dtype {leaves[0].dtype})")
        programs.append((label, program))
    return programs


#: Primitives whose indices are values (an in-range static ``x[i]`` is traced as a ``slice``,
#: an out-of-range one as a clamped ``dynamic_slice``): the only ones that can read or write
#: out of range.
_DYNAMIC_INDEXING = frozenset({"gather", "dynamic_slice", "dynamic_update_slice", "scatter",
                               "scatter-add", "scatter_add", "scatter-mul", "scatter_mul",
                               "scatter-min", "scatter_min", "scatter-max", "scatter_max"})


def _indexes_dynamically(jaxpr) -> bool:
    """Whether a traced program (or one nested in it) has a primitive of
    :data:`_DYNAMIC_INDEXING`; a program without one cannot index out of range."""
    for eqn in jaxpr.eqns:
        if eqn.primitive.name in _DYNAMIC_INDEXING:
            return True
        if any(_indexes_dynamically(sub) for sub in jax_core.jaxprs_in_params(eqn.params)):
            return True
    return False


def _check_indices(programs, t, state, args):
    """Run the traced programs at the concrete initial state under checkify's index checks
    (compiled once, run once); raise one `ValueError` for the first function that reads an
    array out of range."""
    programs = [(label, program) for label, program in programs
                if _indexes_dynamically(program.jaxpr)]
    if not programs:
        return
    flat = jax.tree_util.tree_leaves(eqx.filter((t, state, args), _is_dynamic))

    def errors(*leaves):
        return tuple(checkify.checkify(jax_core.jaxpr_as_fun(program),
                                       errors=checkify.index_checks)(*leaves)[0]
                     for _, program in programs)

    # Compiled ahead of time: the executable runs on the concrete values even when this is
    # reached inside a user's vmap/grad trace (a plain jit call would be staged into it).
    # (Not under ``jax.ensure_compile_time_eval``: that would run checkify's own constant
    # computations while tracing as separately compiled operations.)
    found = jax.jit(errors).lower(*flat).compile()(*flat)
    for (label, _), err in zip(programs, found):
        message = err.get()
        if message:
            raise ValueError(
                f"{label} reads an array out of range at the initial state (JAX would clamp "
                f"the index and run on): {_one_line(message.splitlines()[0])}")


def _concrete_leaf(leaf):
    """The concrete value behind `leaf` (its first member along every batch axis), or ``None``
    inside a trace that holds no values (``jax.jit``). JAX has no public query for this: a
    batching tracer's ``val``/``batch_dim`` and a derivative tracer's ``primal`` are read."""
    takes = []
    for _ in range(64):
        if not isinstance(leaf, jax.core.Tracer):
            break
        if hasattr(leaf, "val") and hasattr(leaf, "batch_dim"):
            takes.append(leaf.batch_dim if isinstance(leaf.batch_dim, int) else None)
            leaf = leaf.val
        elif hasattr(leaf, "primal"):
            leaf = leaf.primal
        else:
            return None
    if isinstance(leaf, jax.core.Tracer):
        return None
    if not any(axis is not None for axis in takes):
        return leaf
    try:
        value = np.asarray(leaf)
    except TypeError:  # e.g. typed PRNG keys: no NumPy form
        return None
    for axis in reversed(takes):
        if axis is not None:
            value = np.take(value, 0, axis=axis)
    return value


def _concrete(tree, batched):
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    out = []
    for leaf in leaves:
        if eqx.is_array(leaf):
            value = _concrete_leaf(leaf)
            if value is None:
                return None
            if batched:
                # The first member on the host where it has a NumPy form: an eager ``a[0]``
                # compiles a program for every leaf shape.
                keys = isinstance(value, jax.Array) and jnp.issubdtype(value.dtype,
                                                                        jax.dtypes.prng_key)
                value = value[0] if keys else np.asarray(value)[0]
            out.append(value if isinstance(value, jax.Array) else jax.device_put(value))
        else:
            out.append(leaf)
    return jax.tree_util.tree_unflatten(treedef, out)


def _key(system, state, args, batched):
    leaves, treedef = jax.tree_util.tree_flatten((state, args))
    # A Python float is traced by simulate (a new value is data, not structure): its type only.
    avals = tuple((a.shape, a.dtype) if hasattr(a, "shape") and hasattr(a, "dtype")
                  else type(a) if isinstance(a, (float, complex)) else a for a in leaves)
    key = (system, treedef, avals, batched)
    try:
        hash(key)
    except TypeError:
        return None
    return key


def check_model(system, t0, state0, args, *, batched: bool = False) -> None:
    """Check `system`'s functions at the initial state ``(t0, state0, args)`` once per system
    and structure of ``(state0, args)`` (see the module docstring); raise `ValueError` for an
    output of the wrong shape or an out-of-range array read.

    **Arguments:**

    - `system`: the :class:`~memjax.AbstractLagrangianSystem`; `state0` its initial
      :class:`~memjax.State`, whose shapes have been checked.
    - `t0`, `args`: the start time and the user's arguments.
    - `batched`: whether every array leaf of `state0` and `args` has a leading batch axis
      (:func:`memjax.simulate_batch`); its first member is checked.
    """
    if not ENABLED:
        return
    key = _key(system, state0, args, batched)
    entry = _CHECKED.get(key) if key is not None else None
    if entry == "indices":
        return
    if entry is None:
        member = (state0, args)
        if batched:
            member = jax.tree_util.tree_map(
                lambda a: jax.ShapeDtypeStruct(jnp.shape(a)[1:], jnp.result_type(a))
                if eqx.is_array(a) else a, member)
        entry = _trace(system, jax.ShapeDtypeStruct((), jnp.result_type(float)), *member)
    t_concrete = _concrete(jnp.asarray(t0, float), False)
    member_concrete = _concrete((state0, args), batched)
    if t_concrete is not None and member_concrete is not None:
        _check_indices(entry, t_concrete, *member_concrete)
        entry = "indices"
    if key is not None:
        if len(_CHECKED) >= _MAX_ENTRIES:
            _CHECKED.clear()
        _CHECKED[key] = entry
