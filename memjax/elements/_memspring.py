"""Absement-controlled mem-springs p = p̂(ζ) (paper Section 2, eq 7; Section 5.1, eqs 38-40)."""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import abc

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import as_float_array, as_float_arrays, check_nonnegative, check_positive
from ._common import integrate_from_zero, newton_inverse
from ._domain import AbstractDomain


class AbstractMemSpring(AbstractDomain):
    """An absement-controlled mem-spring: a two-terminal element defined by a constitutive
    relation p = p̂(ζ) between the momentum p = ∫ f dt and the absement ζ = ∫ x dt of its
    terminals (paper eqs 5, 7). Differentiating in time gives f = K_M(ζ) x with the incremental
    mem-stiffness K_M = dp̂/dζ (eq 7).

    A concrete (final) subclass implements `momentum` (with p̂(0) = 0 and K_M(0) > 0) and
    `stiffness`, `integrated_energy` and `absement`, in closed form or by the generic
    derivations from `momentum`: :func:`generic_stiffness` (autodiff),
    :func:`generic_spring_energy` (16-point Gauss-Legendre quadrature) and
    :func:`generic_absement` (a 20-step Newton inverse; see memjax/elements/_common.py).
    `force` and `co_energy` follow from those. All methods act elementwise on arrays.

    Its `domain` (:class:`~memjax.elements.AbstractDomain`) is the interval of ζ where p̂ holds
    (unbounded unless a subclass says otherwise), `domain_margin` the two-sided distance to it.
    """

    @abc.abstractmethod
    def momentum(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Constitutive relation p̂(ζ) (paper eq 7 and the text before it).

        **Arguments:**

        - `zeta`: absement ζ = ∫ x dt [m·s].

        **Returns:**

        Momentum p = ∫ f dt [N·s].
        """

    @abc.abstractmethod
    def stiffness(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Incremental mem-stiffness K_M(ζ) = dp̂/dζ (paper eq 7) [N/m].

        **Arguments:**

        - `zeta`: absement [m·s].

        **Returns:**

        K_M(ζ), with the shape of `zeta`.
        """

    def force(
        self, zeta: Float[ArrayLike, "*shape"], x: Float[ArrayLike, "*shape"]
    ) -> Float[Array, "*shape"]:
        """Spring force f = dp/dt = K_M(ζ) x (paper eq 7).

        **Arguments:**

        - `zeta`: absement [m·s].
        - `x`: displacement x = ζ̇ [m].

        **Returns:**

        f [N].
        """
        zeta, x = as_float_arrays(zeta, x)
        return self.stiffness(zeta) * x

    @abc.abstractmethod
    def integrated_energy(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Integrated potential energy V̄(ζ) = ∫_0^ζ p̂(s) ds (paper eq 38) [J·s²]: the area
        under the constitutive curve in the p-ζ plane, the V̄ of L̄ = T̄* − V̄ (eq 46).

        **Arguments:**

        - `zeta`: absement [m·s].

        **Returns:**

        V̄(ζ), with the shape of `zeta`.
        """

    @abc.abstractmethod
    def absement(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Inverse constitutive relation ζ = ζ̂(p) on the branch of p̂ through the origin.

        **Arguments:**

        - `p`: momentum [N·s], in the range of that branch.

        **Returns:**

        ζ [m·s], with the shape of `p`.
        """

    def co_energy(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Integrated potential co-energy V̄*(p) = ∫ ζ̂(p) dp = p ζ − V̄(ζ) with ζ = ζ̂(p)
        (paper eqs 39-40): V̄ + V̄* = p ζ, ζ = dV̄*/dp, p = dV̄/dζ.

        **Arguments:**

        - `p`: momentum [N·s].

        **Returns:**

        V̄*(p) [J·s²], with the shape of `p`.
        """
        p = as_float_array(p)
        zeta = self.absement(p)
        return p * zeta - self.integrated_energy(zeta)


def generic_stiffness(element, zeta):
    """K_M = dp̂/dζ by automatic differentiation of `momentum` 
    (for elements without a closed form)."""
    return jnp.vectorize(jax.grad(element.momentum))(as_float_array(zeta))


def generic_spring_energy(element, zeta):
    """V̄ by Gauss-Legendre quadrature of `momentum` 
    (for elements without a closed form)."""
    return integrate_from_zero(element.momentum, zeta)


def generic_absement(element, p):
    """ζ̂(p) by Newton iterations on `momentum` 
    (for elements without a closed form)."""
    return newton_inverse(element.momentum, element.stiffness, p)


class LinearSpring(AbstractMemSpring):
    """A linear mem-spring p = k ζ, i.e. an ordinary Hooke spring f = k x (paper Section 2,
    after eq 7), with V̄ = ½ k ζ² (as in eqs 43 and 64).

    **Arguments:**

    - `k`: stiffness [N/m], finite and > 0.
    """

    k: Float[Array, "*batch"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_positive("LinearSpring", "k", self.k)

    def momentum(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """p̂(ζ) = k ζ."""
        return self.k * as_float_array(zeta)

    def stiffness(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """K_M(ζ) = k (constant)."""
        return self.k * jnp.ones_like(as_float_array(zeta))

    def integrated_energy(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """V̄(ζ) = ½ k ζ²."""
        return 0.5 * self.k * as_float_array(zeta) ** 2

    def absement(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """ζ̂(p) = p / k."""
        return as_float_array(p) / self.k


class CubicMemSpring(AbstractMemSpring):
    """A hardening nonlinear mem-spring p̂(ζ) = k ζ + k3 ζ³, so K_M(ζ) = k + 3 k3 ζ² and
    f = K_M(ζ) x (paper eq 7), with V̄(ζ) = ½ k ζ² + ¼ k3 ζ⁴ in closed form.

    **Arguments:**

    - `k`: linear mem-stiffness [N/m], finite and > 0.
    - `k3`: cubic coefficient [N/(m·(m·s)²)], finite and >= 0 (p̂ then stays invertible).
    """

    k: Float[Array, "*batch"] = eqx.field(converter=as_float_array)
    k3: Float[Array, "*batch"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_positive("CubicMemSpring", "k", self.k)
        check_nonnegative("CubicMemSpring", "k3", self.k3)

    def momentum(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """p̂(ζ) = k ζ + k3 ζ³."""
        zeta = as_float_array(zeta)
        return self.k * zeta + self.k3 * zeta**3

    def integrated_energy(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """V̄(ζ) = ½ k ζ² + ¼ k3 ζ⁴ (paper eq 38)."""
        zeta = as_float_array(zeta)
        return 0.5 * self.k * zeta**2 + 0.25 * self.k3 * zeta**4

    def stiffness(self, zeta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """K_M = dp̂/dζ by automatic differentiation of `momentum` (the generic derivation)."""
        return generic_stiffness(self, zeta)

    def absement(self, p: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """ζ̂(p) by Newton iterations on `momentum` (the generic derivation)."""
        return generic_absement(self, p)
