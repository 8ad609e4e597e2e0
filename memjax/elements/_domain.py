"""The interval where a memory element's constitutive relation holds, shared by every element.

Each constitutive relation of paper Section 2 (δ̂(x) of a mem-inerter, p̂(x) of a mem-damper,
p̂(ζ) of a mem-spring) is a model of a device over a range of its argument: the fluid
mem-inerter of Section 6.1, for one, describes its helical channel only while the engaged
channel length of eq 56 lies between zero and the channel's full length. An element states that
range as its ``domain`` ``(lower, upper)`` (``−inf``/``+inf`` where the law holds everywhere,
as for the linear elements), and a model stops a run whose state leaves it
(``domain_margin`` is the constraint ``g > 0`` of :func:`memjax.simulate`).

The domain contains the origin, ``lower < 0 < upper``: every relation passes through the
rest state (δ̂(0) = 0, p̂(0) = 0) with a positive slope there, and runs start at rest. A
fraction ``s`` of the domain, ``(s·lower, s·upper)``, is then the same interval shrunk about
the rest state, which is how a model's ``stroke_limit`` applies on both sides.
"""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import as_float_array, is_concrete


def unbounded_domain() -> tuple[Float[Array, ""], Float[Array, ""]]:
    """``(−inf, +inf)``: the domain of a law that holds for every value of its argument."""
    return jnp.asarray(-jnp.inf), jnp.asarray(jnp.inf)


def interval_margin(domain, x: Float[ArrayLike, "*shape"],
                    fraction: Float[ArrayLike, ""] = 1.0) -> Float[Array, "*shape"]:
    """``min(x − s·lower, s·upper − x)`` with ``s = fraction``: positive exactly while `x` lies
    strictly inside ``(s·lower, s·upper)``, the distance to the nearer end (``inf`` for an
    unbounded domain).

    **Arguments:**

    - `domain`: ``(lower, upper)`` with ``lower < 0 < upper`` (either may be infinite).
    - `x`: the argument of the constitutive relation.
    - `fraction`: ``s``, with ``0 < s <= 1``: the part of the domain that counts as usable.

    **Returns:**

    The margin, with the broadcast shape of `x` and the domain.
    """
    lower, upper = domain
    x = as_float_array(x)
    s = as_float_array(fraction)
    return jnp.minimum(x - s * lower, s * upper - x)


def check_domain(owner: str, lower: ArrayLike, upper: ArrayLike) -> None:
    """Raise `ValueError` unless the concrete domain ``(lower, upper)`` satisfies
    ``lower < 0 < upper`` everywhere (NaN fails; infinite ends pass)."""
    if not is_concrete(lower, upper):
        return
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    if not np.all((lo < 0) & (hi > 0)):
        raise ValueError(f"{owner}: the domain must satisfy lower < 0 < upper (it contains the "
                         f"rest state x = 0; got lower={lo.tolist()!r}, upper={hi.tolist()!r})")


class AbstractDomain(eqx.Module):
    """The domain API of every memory element: :attr:`domain` and :meth:`domain_margin`, of
    the argument of the element's constitutive relation (the displacement x of a mem-inerter or
    mem-damper, the absement ζ of a mem-spring). The default is unbounded; an element whose law
    holds on a bounded interval overrides :attr:`domain` (and may validate it with
    :func:`check_domain` in its ``__check_init__``).
    """

    @property
    def domain(self) -> tuple[Float[Array, "*batch"], Float[Array, "*batch"]]:
        """``(lower, upper)``: the open interval of the argument where the constitutive
        relation holds. Default ``(−inf, +inf)`` (the law holds everywhere)."""
        return unbounded_domain()

    def domain_margin(self, x: Float[ArrayLike, "*shape"],
                      fraction: Float[ArrayLike, ""] = 1.0) -> Float[Array, "*shape"]:
        """Two-sided margin ``min(x − s·lower, s·upper − x)`` to the domain shrunk by
        ``s = fraction`` about the rest state: positive exactly while `x` is inside it (the
        constraint ``g > 0`` a model gives :func:`memjax.simulate`).

        **Arguments:**

        - `x`: the argument of the constitutive relation.
        - `fraction`: ``0 < s <= 1`` (default 1: the whole domain).

        **Returns:**

        The margin, with the shape of `x` (``inf`` for an unbounded domain).
        """
        return interval_margin(self.domain, x, fraction)
