"""Displacement-controlled mem-dampers p = p̂(x) (paper Section 2, eq 6; Section 5.1, eqs 41-42)."""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import as_float_array, as_float_arrays, check_positive
from ._common import integrate_from_zero, newton_inverse
from ._domain import AbstractDomain


class AbstractMemDamper(AbstractDomain):
    """A displacement-controlled mem-damper: a two-terminal element defined by a constitutive
    relation p = p̂(x) between the momentum p = ∫ f dt and the relative displacement x of its
    terminals (paper Section 2). Differentiating in time gives f = C_M(x) v with the incremental
    mem-damping C_M = dp̂/dx (eq 6).

    A concrete (final) subclass implements `momentum` (with p̂(0) = 0 and C_M(0) > 0) and
    `damping`, `integrated_dissipation` and `displacement`, in closed form or by the generic
    derivations from `momentum`: :func:`generic_damping` (autodiff), :func:`generic_dissipation`
    (16-point Gauss-Legendre quadrature) and :func:`generic_damper_displacement` (a 20-step
    Newton inverse; see memjax/elements/_common.py). `force` and `co_dissipation` follow from
    those. All methods act elementwise on arrays.

    Its `domain` (:class:`~memjax.elements.AbstractDomain`) is the interval of x where p̂ holds
    (unbounded unless a subclass says otherwise), `domain_margin` the two-sided distance to it.
    """

    @abc.abstractmethod
    def momentum(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Constitutive relation p̂(x) (paper Section 2, before eq 6).

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        Momentum p = ∫ f dt [N·s].
        """

    @abc.abstractmethod
    def damping(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Incremental mem-damping C_M(x) = dp̂/dx (paper eq 6) [N·s/m].

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        C_M(x), with the shape of `x`.
        """

    def force(
        self, x: Float[ArrayLike, "*shape"], v: Float[ArrayLike, "*shape"]
    ) -> Float[Array, "*shape"]:
        """Damper force f = dp/dt = C_M(x) v (paper eq 6).

        **Arguments:**

        - `x`: relative displacement [m].
        - `v`: relative velocity [m/s].

        **Returns:**

        f [N].
        """
        x, v = as_float_arrays(x, v)
        return self.damping(x) * v

    @abc.abstractmethod
    def integrated_dissipation(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Integrated dissipation energy D̄(x) = ∫_0^x p̂(s) ds (paper eq 41) [J·s]: the area
        under the constitutive curve in the p-x plane.

        In the integrated Lagrangian method it is evaluated at x = ζ̇ (eqs 48, 65), so that
        ∂D̄/∂ζ̇ = p̂(ζ̇) is the damper's momentum; for a linear damper D̄ = ½ c ζ̇².

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        D̄(x), with the shape of `x`.
        """

    @abc.abstractmethod
    def displacement(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Inverse constitutive relation x = x̂(p) on the branch of p̂ through the origin.

        **Arguments:**

        - `p`: momentum [N·s], in the range of that branch.

        **Returns:**

        x [m], with the shape of `p`.
        """

    def co_dissipation(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Integrated dissipation co-energy D̄*(p) = ∫ x̂(p) dp = p x − D̄(x) with x = x̂(p)
        (paper eq 42), so that D̄ + D̄* = p x and x = dD̄*/dp.

        **Arguments:**

        - `p`: momentum [N·s].

        **Returns:**

        D̄*(p) [J·s], with the shape of `p`.
        """
        p = as_float_array(p)
        x = self.displacement(p)
        return p * x - self.integrated_dissipation(x)


def generic_damping(element, x):
    """C_M = dp̂/dx by automatic differentiation of `momentum` 
    (for elements without a closed form)."""
    return jnp.vectorize(jax.grad(element.momentum))(as_float_array(x))


def generic_dissipation(element, x):
    """D̄ by Gauss-Legendre quadrature of `momentum` 
    (for elements without a closed form)."""
    return integrate_from_zero(element.momentum, x)


def generic_damper_displacement(element, p):
    """x̂(p) by Newton iterations on `momentum` 
    (for elements without a closed form)."""
    return newton_inverse(element.momentum, element.damping, p)


class LinearDamper(AbstractMemDamper):
    """A linear mem-damper p = c x, i.e. an ordinary viscous damper f = c v (paper Section 2,
    after eq 7). D̄(x) = ½ c x²; evaluated at x = ζ̇ this is the Rayleigh-like ½ c ζ̇² of the
    integrated method (eq 65).

    **Arguments:**

    - `c`: damping coefficient [N·s/m], finite and > 0.
    """

    c: Float[Array, "*batch"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_positive("LinearDamper", "c", self.c)

    def momentum(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """p̂(x) = c x."""
        return self.c * as_float_array(x)

    def damping(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """C_M(x) = c (constant)."""
        return self.c * jnp.ones_like(as_float_array(x))

    def integrated_dissipation(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """D̄(x) = ½ c x²."""
        return 0.5 * self.c * as_float_array(x) ** 2

    def displacement(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(p) = p / c."""
        return as_float_array(p) / self.c


class TaperedMemDamper(AbstractMemDamper):
    """A tapered-dashpot mem-damper (the kind Oster and Auslander identified, paper Section 1)
    with a symmetric taper: the mem-damping grows quadratically away from mid-stroke,
    C_M(x) = c0 (1 + (x/ℓ)²), so p̂(x) = c0 (x + x³/(3ℓ²)) and, in closed form,
    D̄(x) = c0 (x²/2 + x⁴/(12ℓ²)) (eq 41). p̂ is strictly increasing, so it is invertible
    everywhere.

    **Arguments:**

    - `c0`: mid-stroke damping [N·s/m], finite and > 0.
    - `length`: taper length ℓ [m] at which the damping has doubled, finite and > 0.
    """

    c0: Float[Array, "*batch"] = eqx.field(converter=as_float_array)
    length: Float[Array, "*batch"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_positive("TaperedMemDamper", "c0", self.c0)
        check_positive("TaperedMemDamper", "length", self.length)

    def momentum(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """p̂(x) = c0 (x + x³/(3ℓ²))."""
        x = as_float_array(x)
        return self.c0 * (x + x**3 / (3 * self.length**2))

    def integrated_dissipation(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """D̄(x) = c0 (x²/2 + x⁴/(12ℓ²)) (paper eq 41)."""
        x = as_float_array(x)
        return self.c0 * (0.5 * x**2 + x**4 / (12 * self.length**2))

    def damping(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """C_M = dp̂/dx by automatic differentiation of `momentum` (the generic derivation)."""
        return generic_damping(self, x)

    def displacement(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(p) by Newton iterations on `momentum` (the generic derivation)."""
        return generic_damper_displacement(self, p)
