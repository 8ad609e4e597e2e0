"""Numerics shared by the memory elements: the quadrature behind the default memory state
functions and the Newton inverse behind the default complementary functions."""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import as_float_array

# Order of the Gauss-Legendre rule that evaluates a memory state function ∫_0^x f (paper eqs
# 35, 38, 41) when a concrete element gives no closed form. 16 nodes integrate polynomials of
# degree <= 31 exactly, and a smooth (analytic) constitutive relation over a stroke that is
# small compared with its radius of analyticity to rounding error; each evaluation costs 16
# evaluations of the constitutive relation, which is cheap next to a solver step.
QUADRATURE_ORDER = 16

# Number of Newton iterations of the inverse constitutive relation x = x̂(y) (needed by the
# complementary functions, eqs 36, 39, 42). Fixed, with no convergence test, so that the
# inverse is jit-able, vmap-able and differentiable to any order by unrolling; differentiating
# through converged Newton iterations gives the derivatives of the exact inverse, because the
# Newton map has zero derivative with respect to its iterate at the root. Started from the
# linearisation x0 = y / f'(0), Newton converges quadratically while f' stays away from zero;
# 20 iterations also cover a root where f' is small (near the end of the invertible branch).
NEWTON_ITERATIONS = 20

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(QUADRATURE_ORDER)
# Mapped from [-1, 1] to [0, 1].
_NODES01 = 0.5 * (_GL_NODES + 1.0)
_WEIGHTS01 = 0.5 * _GL_WEIGHTS


def integrate_from_zero(
    f: Callable[[Float[Array, ""]], Float[Array, ""]], x: Float[ArrayLike, "*shape"]
) -> Float[Array, "*shape"]:
    """∫_0^x f(s) ds by the `QUADRATURE_ORDER`-point Gauss-Legendre rule, elementwise in x.

    Written as x ∫_0^1 f(x u) du, so the rule is smooth in x and differentiable to any order.

    **Arguments:**

    - `f`: a scalar-to-scalar JAX function (a constitutive relation).
    - `x`: upper limit(s) of integration.

    **Returns:**

    The integral(s), with the shape of `x`.
    """

    def scalar(xi):
        nodes = jnp.asarray(_NODES01, dtype=xi.dtype)
        weights = jnp.asarray(_WEIGHTS01, dtype=xi.dtype)
        return xi * jnp.sum(weights * jax.vmap(f)(xi * nodes))

    return jnp.vectorize(scalar)(as_float_array(x))


def newton_inverse(
    f: Callable[[Float[Array, ""]], Float[Array, ""]],
    fprime: Callable[[Float[Array, ""]], Float[Array, ""]],
    y: Float[ArrayLike, "*shape"],
) -> Float[Array, "*shape"]:
    """The root x of f(x) = y on the branch of f through f(0) = 0, elementwise in y.

    `NEWTON_ITERATIONS` Newton steps from x0 = y / f'(0). For a monotone f that is convex or
    concave on each side of 0 the iterates converge monotonically after at most one step.
    There is no convergence test: outside the range of the branch the result is meaningless
    (or NaN), so callers must stay inside it.

    **Arguments:**

    - `f`: scalar constitutive relation with f(0) = 0 and f'(0) != 0.
    - `fprime`: its derivative.
    - `y`: value(s) to invert.

    **Returns:**

    x with f(x) = y, with the shape of `y`.
    """

    def scalar(yi):
        x0 = yi / fprime(jnp.zeros_like(yi))

        def step(_, x):
            return x - (f(x) - yi) / fprime(x)

        return jax.lax.fori_loop(0, NEWTON_ITERATIONS, step, x0)

    return jnp.vectorize(scalar)(as_float_array(y))
