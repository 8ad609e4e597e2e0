"""A saturating mem-inerter law that memjax's elements do not have, written as a user would
write their own element: δ̂(x) = δ_s tanh(x / x_s)."""
# jaxtyping shape strings are not Python expressions (pyflakes F722).
# ruff: noqa: F722

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ...elements import AbstractMemInerter
from ...engine.internal import as_float_array, check_positive


class TanhMemInerter(AbstractMemInerter):
    """δ̂(x) = δ_s tanh(x / x_s): the integrated momentum saturates at ±δ_s, so the inertance
    B(x) = (δ_s / x_s) sech²(x / x_s) (eq 4) falls from B(0) = δ_s / x_s towards zero as the
    stroke grows. B > 0 on the whole line, so it has no stroke limit; T̄*(x) = δ_s x_s
    log cosh(x / x_s) (eq 35) in closed form.

    **Arguments:**

    - `delta_s`: saturation value of δ̂ [kg·m], finite and > 0. Default 0.6.
    - `x_s`: saturation stroke [m], finite and > 0. Default 0.02 (so B(0) = 30 kg).
    """

    delta_s: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.6)
    x_s: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.02)

    def __check_init__(self):
        check_positive("TanhMemInerter", "delta_s", self.delta_s)
        check_positive("TanhMemInerter", "x_s", self.x_s)

    def delta(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """δ̂(x) = δ_s tanh(x / x_s)."""
        return self.delta_s * jnp.tanh(as_float_array(x) / self.x_s)

    def inertance(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """B(x) = (δ_s / x_s) sech²(x / x_s)."""
        return self.delta_s / self.x_s / jnp.cosh(as_float_array(x) / self.x_s) ** 2

    def co_energy(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """T̄*(x) = δ_s x_s log cosh(x / x_s), written as logaddexp(u, −u) − log 2 (u = x / x_s):
        smooth, and without overflow for large u."""
        u = as_float_array(x) / self.x_s
        return self.delta_s * self.x_s * (jnp.logaddexp(u, -u) - jnp.log(2.0))

    def displacement(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(δ) = x_s artanh(δ / δ_s) (NaN for |δ| >= δ_s, outside the range of δ̂)."""
        return self.x_s * jnp.arctanh(as_float_array(delta) / self.delta_s)
