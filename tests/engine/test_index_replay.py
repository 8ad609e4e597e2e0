"""The NumPy replays of gather, scatter, dynamic_slice and iota (engine._index_replay) against
JAX's own primitives, on the equations that ``jnp`` indexing writes (plain, advanced, batched
under ``jax.vmap``, clamped) and on the cases they must hand back (``None``)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

from memjax.engine._index_replay import (
    dynamic_slice_positions,
    gather_positions,
    iota_positions,
    scatter_positions,
)

REPLAY = {"gather": gather_positions, "scatter": scatter_positions,
          "dynamic_slice": dynamic_slice_positions}


def _recorded(fn, *args):
    """Evaluate ``jax.make_jaxpr(fn)(*args)`` equation by equation on concrete values (into
    ``jit`` calls) and return ``(name, params, operands, output)`` of every
    gather/scatter/dynamic_slice in it (JAX's own result as the output)."""
    found = []

    def run(jaxpr, consts, values):
        env = dict(zip(jaxpr.constvars, consts))
        env.update(zip(jaxpr.invars, values))

        def read(v):
            return v.val if isinstance(v, jax.extend.core.Literal) else env[v]

        for eqn in jaxpr.eqns:
            invals = [read(v) for v in eqn.invars]
            if eqn.primitive.name in ("jit", "pjit"):
                inner = eqn.params["jaxpr"]
                outs = run(inner.jaxpr, inner.consts, invals)
            else:
                outs = eqn.primitive.bind(*invals, **eqn.params)
                outs = outs if eqn.primitive.multiple_results else [outs]
            if eqn.primitive.name in REPLAY:
                found.append((eqn.primitive.name, eqn.params,
                              [np.asarray(v) for v in invals], np.asarray(outs[0])))
            env.update(zip(eqn.outvars, outs))
        return [read(v) for v in jaxpr.outvars]

    closed = jax.make_jaxpr(fn)(*args)
    run(closed.jaxpr, closed.consts, args)
    return found


x = np.arange(24, dtype=np.int32).reshape(4, 6)
cases = {
    "take rows": (lambda a: a[jnp.array([3, 0, 3])], x),
    "take columns": (lambda a: a[:, jnp.array([5, 1])], x),
    "index matrix": (lambda a: a[jnp.array([[0, 1], [2, 0]])], x),
    "two index arrays": (lambda a: a[jnp.array([0, 3, 2]), jnp.array([5, 0, 1])], x),
    "negative index": (lambda a: a[jnp.array([-1, 1])], x),
    "scalar index array": (lambda a: a[jnp.array(2), 1:4], x),
    "batched take": (lambda a: jax.vmap(lambda r, i: r[i])(a, jnp.array([5, 0, 2, 1])), x),
    "batched rows": (lambda a: jax.vmap(lambda r, i: r[i], in_axes=(1, 0))(
        a, jnp.array([[0, 1], [3, 2], [1, 1], [2, 0], [0, 3], [3, 3]])), x),
    "take clip": (lambda a: jnp.take(a, jnp.array([7, -9, 2]), axis=1, mode="clip"), x),
    "set rows": (lambda a: a.at[jnp.array([1, 3])].set(jnp.full((2, 6), -1, a.dtype)), x),
    "set element": (lambda a: a.at[2, 4].set(-7), x),
    "set column": (lambda a: a.at[:, 2].set(jnp.arange(4, dtype=a.dtype) - 10), x),
    "set pairs": (lambda a: a.at[jnp.array([0, 3]), jnp.array([5, 1])].set(
        jnp.array([-1, -2], a.dtype)), x),
    "batched set": (lambda a: jax.vmap(lambda r, i: r.at[i].set(-1))(a, jnp.array([5, 0, 2, 1])),
                    x),
    "dynamic slice": (lambda a: lax.dynamic_slice(a, (jnp.array(1), jnp.array(2)), (2, 3)), x),
    "dynamic slice clamped": (lambda a: lax.dynamic_slice(a, (jnp.array(3), jnp.array(-4)),
                                                          (2, 3)), x),
}


@pytest.mark.parametrize("name", cases)
def test_replay_equals_jax(name):
    fn, arg = cases[name]
    found = _recorded(fn, arg)
    assert found, "the case writes no gather/scatter/dynamic_slice equation"
    for prim, params, operands, expected in found:
        got = REPLAY[prim](params, *operands)
        assert got is not None, f"{prim} was not replayed"
        assert got.dtype == expected.dtype and got.shape == expected.shape
        np.testing.assert_array_equal(got, expected)


def test_replay_hands_back_what_it_cannot_replay_exactly():
    # An index out of range under FILL_OR_DROP: the gather would fill, the scatter drop.
    (prim, params, operands, _), = _recorded(
        lambda a: jnp.take(a, jnp.array([1, 9]), axis=0, mode="fill", fill_value=0), x)
    assert gather_positions(params, *operands) is None
    (prim, params, operands, _), = _recorded(
        lambda a: a.at[jnp.array([1, 9])].set(0, mode="drop"), x)
    assert scatter_positions(params, *operands) is None
    # Two updates of one element: JAX leaves the order to the backend.
    (prim, params, operands, _), = _recorded(
        lambda a: a.at[jnp.array([1, 1])].set(jnp.zeros((2, 6), a.dtype)), x)
    assert scatter_positions(params, *operands) is None


@pytest.mark.parametrize("shape,dimension", [((5,), 0), ((3, 4), 0), ((3, 4), 1),
                                             ((2, 3, 2), 2)])
def test_iota_replay(shape, dimension):
    params = {"dtype": np.dtype(np.int32), "shape": shape, "dimension": dimension,
              "sharding": None}
    expected = np.asarray(lax.broadcasted_iota(np.int32, shape, dimension))
    got = iota_positions(params)
    assert got.dtype == expected.dtype
    np.testing.assert_array_equal(got, expected)
