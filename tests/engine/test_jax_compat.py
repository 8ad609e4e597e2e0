"""The JAX internals behind engine._jax_compat, pinned to the supported jax versions.

The installed jax must lie in the range of pyproject.toml's ``jax`` dependency, and each
function of the compatibility module must still answer a small example whose answer is known
without it (the primitive a function was written with, a branch's value, a tangent chosen by
the test), so that a jax upgrade that changes an internal fails here, by the function's name,
before it fails somewhere deep in a simulation.
"""

import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax
from packaging.requirements import Requirement
from packaging.version import Version

from memjax.engine import _jax_compat as compat

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

PYPROJECT = pathlib.Path(__file__).resolve().parents[2] / "pyproject.toml"


def _jax_requirement() -> Requirement:
    deps = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    reqs = [Requirement(d) for d in deps if Requirement(d).name == "jax"]
    assert len(reqs) == 1, "pyproject.toml must name jax exactly once"
    return reqs[0]


def test_installed_jax_is_a_supported_version():
    req = _jax_requirement()
    # A range with an upper bound: a jax release outside it has not been checked.
    assert any(s.operator in ("<", "<=", "==", "~=") for s in req.specifier), req
    assert Version(jax.__version__) in req.specifier, (
        f"jax {jax.__version__} is outside the supported range {req.specifier} "
        f"(memjax/engine/_jax_compat.py reads JAX internals checked for that range only)")


def _eqn(jaxpr, name):
    eqns = [e for e in jaxpr.eqns if e.primitive.name == name]
    assert len(eqns) == 1, f"expected one {name!r} equation in {jaxpr}"
    return eqns[0]


def _run(jaxpr, consts, *args):
    """Evaluate a jaxpr with JAX's own evaluator (independent of memjax's interpreter)."""
    return jax.core.eval_jaxpr(jaxpr, consts, *args)


def test_is_tracer():
    seen = []
    jax.jit(lambda x: seen.append(compat.is_tracer(x)) or x)(1.0)
    assert seen == [True]
    assert not compat.is_tracer(jnp.ones(2))
    assert not compat.is_tracer(np.ones(2))


def test_literal():
    closed = jax.make_jaxpr(lambda x: x + 2.5)(1.0)
    var, lit = _eqn(closed.jaxpr, "add").invars
    assert not compat.is_literal(var)
    assert compat.is_literal(lit)
    value = compat.literal_value(lit)
    assert value == 2.5 and value.dtype == np.dtype(lit.aval.dtype)


def test_sub_jaxpr_of_a_call():
    closed = jax.make_jaxpr(jax.jit(lambda x: jnp.sin(x) * 3.0))(0.7)
    eqn = closed.jaxpr.eqns[0]
    assert eqn.primitive.name in compat.CALL_PRIMITIVES
    jaxpr, consts = compat.sub_jaxpr(eqn)
    np.testing.assert_allclose(_run(jaxpr, consts, 0.7)[0], 3.0 * np.sin(0.7), rtol=1e-12)
    # An equation without a sub-jaxpr has none.
    assert compat.sub_jaxpr(_eqn(jax.make_jaxpr(jnp.sin)(0.7).jaxpr, "sin")) is None


def test_cond_branch():
    branches = (lambda x: x + 1.0, lambda x: x * 2.0, jnp.sin)
    closed = jax.make_jaxpr(lambda i, x: lax.switch(i, branches, x))(0, 0.3)
    eqn = _eqn(closed.jaxpr, "cond")
    for index, fn in enumerate(branches):
        jaxpr, consts = compat.cond_branch(eqn, index)
        np.testing.assert_allclose(_run(jaxpr, consts, 0.3)[0], fn(0.3), rtol=1e-12)


def test_platform_groups():
    closed = jax.make_jaxpr(
        lambda x: lax.platform_dependent(x, cpu=jnp.sin, default=jnp.cos))(0.3)
    groups = compat.platform_groups(_eqn(closed.jaxpr, "platform_index"))
    assert [None if g is None else tuple(g) for g in groups] == [("cpu",), None]


@pytest.mark.parametrize("symbolic_zeros", [False, True])
def test_custom_jvp_call(symbolic_zeros):
    @jax.custom_jvp
    def f(x, y):
        return jnp.sin(x) * y

    def f_jvp(primals, tangents):
        x, y = primals
        # A rule that is not the derivative of the primal: its value proves it is the one read.
        tx, ty = (jnp.zeros_like(t) if compat.is_symbolic_zero(t) else t for t in tangents)
        return f(x, y), 7.0 * tx + 5.0 * ty

    f.defjvp(f_jvp, symbolic_zeros=symbolic_zeros)
    parts = compat.custom_jvp_call(_eqn(jax.make_jaxpr(f)(0.3, 2.0).jaxpr, "custom_jvp_call"))
    assert parts.num_consts == 0
    assert parts.symbolic_zeros is symbolic_zeros
    np.testing.assert_allclose(_run(parts.jaxpr, parts.consts, 0.3, 2.0)[0], np.sin(0.3) * 2.0,
                               rtol=1e-12)
    jaxpr, consts, out_zeros = parts.jvp([False, False])
    assert out_zeros == [False]
    primal, tangent = _run(jaxpr, consts, 0.3, 2.0, 1.0, 10.0)
    np.testing.assert_allclose(primal, np.sin(0.3) * 2.0, rtol=1e-12)
    np.testing.assert_allclose(tangent, 7.0 + 50.0, rtol=1e-12)
    if symbolic_zeros:
        # y's tangent left out: the jaxpr takes only x's.
        jaxpr, consts, out_zeros = parts.jvp([False, True])
        np.testing.assert_allclose(_run(jaxpr, consts, 0.3, 2.0, 1.0)[1], 7.0, rtol=1e-12)


def test_is_symbolic_zero():
    seen = []

    @jax.custom_jvp
    def f(x, y):
        return x * y

    def f_jvp(primals, tangents):
        seen.append([compat.is_symbolic_zero(t) for t in tangents])
        return f(*primals), jnp.zeros(())

    f.defjvp(f_jvp, symbolic_zeros=True)
    jax.jvp(lambda x: f(x, 2.0), (1.0,), (1.0,))  # y is not differentiated
    assert seen == [[False, True]]


def test_scatter_positions():
    closed = jax.make_jaxpr(lambda a: a.at[1].set(9.0))(jnp.zeros(4))
    params = _eqn(closed.jaxpr, "scatter").params
    out = compat.scatter_positions(params, np.arange(4, dtype=np.int32),
                                   np.array([[1]], np.int32), np.array([9], np.int32))
    np.testing.assert_array_equal(out, [0, 9, 2, 3])


def test_in_reverse_mode():
    """simulate_batch's default (unroll=None) rolls the stages under jax.grad / jax.vjp only."""
    seen = []

    def f(x):
        seen.append(compat.in_reverse_mode(x))
        return jnp.sum(x**2)

    x = jnp.ones(3)
    jax.grad(f)(x)
    jax.jit(jax.grad(lambda y: jnp.sum(jax.vmap(f)(y))))(x)
    jax.vjp(f, x)
    jax.jacfwd(f)(x)
    jax.vmap(f)(x)
    jax.jit(f)(x)
    f(x)
    assert seen == [True, True, True, False, False, False, False]


def test_jaxpr_structure_the_interpreter_walks():
    """The fields memjax's element-wise interpreter reads of a jaxpr and its equations: a
    hand-written walk that binds each equation's primitive reproduces the function."""
    def fn(x, y):
        return jnp.sin(x) * y + 1.0

    closed = jax.make_jaxpr(fn)(0.3, 2.0)
    jaxpr = closed.jaxpr
    env = dict(zip(jaxpr.constvars, closed.consts))
    env.update(zip(jaxpr.invars, (0.3, 2.0)))

    def read(v):
        return compat.literal_value(v) if compat.is_literal(v) else env[v]

    for eqn in jaxpr.eqns:
        assert [v.aval.shape for v in eqn.invars] == [()] * len(eqn.invars)
        out = eqn.primitive.bind(*[read(v) for v in eqn.invars], **eqn.params)
        outs = out if eqn.primitive.multiple_results else [out]
        env.update(zip(eqn.outvars, outs))
    np.testing.assert_allclose(read(jaxpr.outvars[0]), fn(0.3, 2.0), rtol=1e-12)


def _primitive_names(jaxpr):
    names = set()
    for eqn in jaxpr.eqns:
        names.add(eqn.primitive.name)
        sub = compat.sub_jaxpr(eqn)
        if sub is not None:
            names |= _primitive_names(sub[0])
        if eqn.primitive.name == "cond":
            for i in range(len(eqn.params["branches"])):
                names |= _primitive_names(compat.cond_branch(eqn, i)[0])
    return names


def test_element_wise_rules_name_the_primitives_jax_writes():
    """The primitives JAX writes for a function of the kinds memjax's models use (indexing
    and its transpose, products, reductions, a custom_jvp rule, jit, cond, platform
    dispatch) have element-wise rules, but for the known fallbacks: a primitive renamed by a
    jax release would fall back to jax.vmap silently (correct, but slow), and fails here by
    name instead."""
    from memjax.engine._elementwise import _RULES

    @jax.custom_jvp
    def soft(x):
        return jnp.log1p(jnp.exp(x))

    soft.defjvp(lambda p, t: (soft(p[0]), t[0] * jax.nn.sigmoid(p[0])))

    def member(x, m):
        y = jnp.concatenate([x[1:], x[:1]]).reshape(2, 2).T.reshape(-1)
        z = m @ x + jnp.sum(y**2) + jnp.max(x) * jnp.where(x > 0, x, -x)
        z = z.at[jnp.array([0, 2])].add(jnp.pad(x[:2], (0, 0)))
        z = jax.jit(lambda u: soft(u) * 2)(z)
        z = lax.cond(True, lambda u: u + 1.0, lambda u: u - 1.0, z)
        return lax.platform_dependent(z, cpu=jnp.sin, default=jnp.cos)

    x, m = jnp.arange(1.0, 5.0), jnp.eye(4)
    names = _primitive_names(jax.make_jaxpr(member)(x, m).jaxpr)
    names |= _primitive_names(jax.make_jaxpr(jax.grad(lambda x: jnp.sum(member(x, m))))(x).jaxpr)
    # The names the rules are registered under are the names jax writes.
    written = {"jit", "custom_jvp_call", "cond", "platform_index", "dot_general", "gather",
               "scatter-add", "concatenate", "pad", "transpose", "reshape", "reduce_sum",
               "reduce_max", "select_n", "broadcast_in_dim", "slice"}
    assert written <= names, f"jax no longer writes {sorted(written - names)}"
    assert written <= set(_RULES)
    # Primitives jax writes here that have no rule and take the jax.vmap fallback (the
    # transpose of concatenate, and the zero cotangents of the untaken platform branch).
    fallback = {"split", "empty2"}
    unknown = names - set(_RULES) - fallback
    assert not unknown, f"primitives without an element-wise rule: {sorted(unknown)}"
