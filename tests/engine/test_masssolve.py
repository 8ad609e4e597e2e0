"""The mass solve's derivative rule (engine._masssolve) and the element-wise interpreter's
handling of ``jax.custom_jvp`` (engine._elementwise): forward and reverse mode against JAX's
own derivative of an unfactored solve, dense and structured, batched and not."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax import elementwise_batch
from memjax.engine._masssolve import mass_solver
from memjax.engine._structure import MassStructure

N = 6


def _structure():
    pattern = np.eye(N, dtype=bool)
    for i, j in ((0, 3), (1, 2), (2, 5), (3, 4)):
        pattern[i, j] = pattern[j, i] = True
    return MassStructure.from_pattern(pattern)


def _inputs(seed, batch=None):
    """A symmetric positive definite matrix on the pattern, a right-hand side and tangents
    (the mass tangent symmetric on the pattern, as the derivative of a mass matrix is)."""
    rng = np.random.default_rng(seed)
    p = np.asarray(_structure().pattern)
    shape = () if batch is None else (batch,)

    def sym(scale, diag):
        a = rng.normal(size=shape + (N, N)) * scale
        return np.where(p, a + np.swapaxes(a, -1, -2), 0.0) + diag * np.eye(N)

    return (jnp.asarray(sym(0.5, 4.0 * N)), jnp.asarray(rng.normal(size=shape + (N,))),
            jnp.asarray(sym(1.0, 0.0)), jnp.asarray(rng.normal(size=shape + (N,))))


def _reference(mass, rhs):
    return jnp.linalg.solve(mass, rhs)


@pytest.mark.parametrize("structured", [False, True])
def test_mass_solve_derivatives_equal_unfactored_solve(structured):
    solve = mass_solver(_structure() if structured else None, 1e-12)
    mass, rhs, dmass, drhs = _inputs(0)
    (y, ok), (dy, _) = jax.jvp(solve, (mass, rhs), (dmass, drhs))
    y_ref, dy_ref = jax.jvp(_reference, (mass, rhs), (dmass, drhs))
    assert bool(ok)
    np.testing.assert_allclose(y, y_ref, rtol=1e-13)
    np.testing.assert_allclose(dy, dy_ref, rtol=1e-12, atol=1e-14)
    # Reverse mode transposes the rule: the same gradient (on the pattern of M, the only
    # entries a structured solve reads) as the unfactored solve's.
    weights = jnp.arange(1.0, N + 1.0)

    def loss(solver):
        return lambda m, b: jnp.sum(weights * jnp.sin(solver(m, b)))

    g = jax.grad(loss(lambda m, b: solve(m, b)[0]), argnums=(0, 1))(mass, rhs)
    g_ref = jax.grad(loss(_reference), argnums=(0, 1))(mass, rhs)
    mask = np.asarray(_structure().pattern) if structured else np.ones((N, N), bool)
    np.testing.assert_allclose(np.where(mask, g[0], 0.0), np.where(mask, g_ref[0], 0.0),
                               rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(g[1], g_ref[1], rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("structured", [False, True])
def test_mass_solve_derivative_against_finite_differences(structured):
    solve = mass_solver(_structure() if structured else None, 1e-12)
    mass, rhs, dmass, drhs = _inputs(1)
    _, (dy, _) = jax.jvp(solve, (mass, rhs), (dmass, drhs))
    eps = 1e-6
    fd = (solve(mass + eps * dmass, rhs + eps * drhs)[0]
          - solve(mass - eps * dmass, rhs - eps * drhs)[0]) / (2 * eps)
    np.testing.assert_allclose(dy, fd, rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("structured", [False, True])
def test_failed_mass_solve_has_zero_derivative(structured):
    solve = mass_solver(_structure() if structured else None, 1e-12)
    mass, rhs, dmass, drhs = _inputs(2)
    indefinite = mass - 10.0 * N * jnp.eye(N)
    (y, ok), (dy, _) = jax.jvp(solve, (indefinite, rhs), (dmass, drhs))
    assert not bool(ok)
    assert np.all(np.asarray(y) == 0.0) and np.all(np.asarray(dy) == 0.0)
    g = jax.grad(lambda m, b: jnp.sum(solve(m, b)[0]), argnums=(0, 1))(indefinite, rhs)
    assert all(np.all(np.asarray(x) == 0.0) for x in g)


def test_elementwise_batch_keeps_the_mass_solve_rule():
    """Batched element-wise, the solve and both of its derivatives are the unbatched ones,
    with tangents on the right-hand side only (a symbolic zero for the mass) or on both."""
    solve = mass_solver(_structure(), 1e-12)
    batch = 5
    mass, rhs, dmass, drhs = _inputs(3, batch)

    def member(m, b):
        return solve(m, b)[0]

    batched = elementwise_batch(member, mass[0], rhs[0])

    def trailing(a):
        return jnp.moveaxis(a, 0, -1)

    def f(m, b):
        return batched(batch, trailing(m), trailing(b))

    y, dy = jax.jvp(f, (mass, rhs), (dmass, drhs))
    y_ref, dy_ref = jax.vmap(lambda *a: jax.jvp(member, a[:2], a[2:]))(mass, rhs, dmass, drhs)
    np.testing.assert_allclose(y, trailing(y_ref), rtol=1e-13)
    np.testing.assert_allclose(dy, trailing(dy_ref), rtol=1e-12, atol=1e-14)
    _, dy_b = jax.jvp(lambda b: f(mass, b), (rhs,), (drhs,))
    dy_b_ref = jax.vmap(lambda m, b, t: jax.jvp(lambda b_: member(m, b_), (b,), (t,))[1])(
        mass, rhs, drhs)
    np.testing.assert_allclose(dy_b, trailing(dy_b_ref), rtol=1e-12, atol=1e-14)
    g = jax.grad(lambda m, b: jnp.sum(jnp.sin(f(m, b))), argnums=(0, 1))(mass, rhs)
    g_ref = jax.grad(lambda m, b: jnp.sum(jnp.sin(jax.vmap(member)(m, b))),
                     argnums=(0, 1))(mass, rhs)
    for a, b in zip(g, g_ref):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("symbolic_zeros", [False, True])
def test_elementwise_batch_uses_custom_jvp_rules(symbolic_zeros):
    """A rule that is not the derivative of its primal (here 3x it) shows which one JAX
    differentiated: the batched function's derivatives are the rule's, in forward and in
    reverse mode, also with an integer operand and an operand without a tangent."""

    @jax.custom_jvp
    def f(x, k, c):
        return jnp.sin(x) * c + k

    def rule(primals, tangents):
        x, k, c = primals
        dx = tangents[0]
        out = f(x, k, c)
        if symbolic_zeros and isinstance(dx, jax.custom_derivatives.SymbolicZero):
            return out, jnp.zeros_like(out)
        return out, 3.0 * jnp.cos(x) * c * dx

    f.defjvp(rule, symbolic_zeros=symbolic_zeros)

    def member(x, c):
        return f(x, jnp.arange(3), c)

    batch = 4
    x = jnp.linspace(0.1, 1.0, 3 * batch).reshape(3, batch)
    c = jnp.asarray(2.0)
    batched = elementwise_batch(member, x[:, 0], c)
    y, dy = jax.jvp(lambda x_: batched(batch, x_, c), (x,), (jnp.ones_like(x),))
    np.testing.assert_allclose(y, jnp.sin(x) * c + jnp.arange(3)[:, None], rtol=1e-14)
    np.testing.assert_allclose(dy, 3.0 * jnp.cos(x) * c, rtol=1e-14)
    g = jax.grad(lambda x_: jnp.sum(batched(batch, x_, c)))(x)
    np.testing.assert_allclose(g, 3.0 * jnp.cos(x) * c, rtol=1e-14)
