"""memjax.AuxLayout: named blocks of the auxiliary states, against hand-written slicing."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import memjax


def test_split_and_join_are_the_hand_written_slices():
    layout = memjax.AuxLayout(slip=2, c4=(2, 3), extra=1)
    assert layout.names == ("slip", "c4", "extra") and layout.size == 2 + 6 + 1
    aux = jnp.arange(9.0)
    parts = layout.split(aux)
    np.testing.assert_array_equal(parts["slip"], [0.0, 1.0])
    np.testing.assert_array_equal(parts["c4"], [[2.0, 3.0, 4.0], [5.0, 6.0, 7.0]])
    np.testing.assert_array_equal(parts["extra"], [8.0])
    np.testing.assert_array_equal(layout.join(parts), aux)
    np.testing.assert_array_equal(layout.join(**parts), aux)
    assert layout.zeros((4,)).shape == (4, 9)


def test_batched_and_traced():
    layout = memjax.AuxLayout(a=1, b=(2, 2))
    aux = jnp.arange(15.0).reshape(3, 5)
    parts = layout.split(aux)
    assert parts["a"].shape == (3, 1) and parts["b"].shape == (3, 2, 2)
    np.testing.assert_array_equal(layout.join(parts), aux)
    # Under jit and vmap, and through a gradient (the layout is static).
    f = jax.jit(jax.vmap(lambda v: jnp.sum(layout.split(v)["b"] ** 2)))
    np.testing.assert_array_equal(f(aux), jnp.sum(aux[:, 1:] ** 2, axis=1))
    g = jax.grad(lambda v: layout.split(v)["a"][0] * 3.0)(aux[0])
    np.testing.assert_array_equal(g, [3.0, 0, 0, 0, 0])


@pytest.mark.bad_input
@pytest.mark.parametrize("call, match", [
    (lambda: memjax.AuxLayout(), "at least one block"),
    (lambda: memjax.AuxLayout(a=0), "block 'a'"),
    (lambda: memjax.AuxLayout(a=(2, -1)), "block 'a'"),
    (lambda: memjax.AuxLayout(a=2.0), "block 'a'"),
    (lambda: memjax.AuxLayout(a=2).split(jnp.zeros(3)), "length 2"),
    (lambda: memjax.AuxLayout(a=2, b=1).join(a=jnp.zeros(2)), r"missing \['b'\]"),
    (lambda: memjax.AuxLayout(a=2).join(a=jnp.zeros(2), c=1.0), r"unknown \['c'\]"),
    (lambda: memjax.AuxLayout(a=(2, 3)).join(a=jnp.zeros((3, 2))), r"end in shape \(2, 3\)"),
    (lambda: memjax.AuxLayout(a=1, b=1).join(a=jnp.zeros((2, 1)), b=jnp.zeros((3, 1))),
     "leading shape"),
])
def test_bad_layouts_and_parts_name_the_block(call, match):
    with pytest.raises(ValueError, match=match):
        call()
