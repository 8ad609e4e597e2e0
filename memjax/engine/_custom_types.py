"""Type aliases shared across memjax (one place, as in diffrax/_custom_types.py)."""

from collections.abc import Callable
from typing import Any

from jaxtyping import Array, ArrayLike, Bool, Float, Int, PyTree

Scalar = Float[Array, ""]
ScalarLike = float | Float[ArrayLike, ""]
Args = PyTree[Any]
#: ``f(t, q, q_dot, args) -> scalar``: a Lagrangian or a dissipation function.
ScalarFunction = Callable[[Scalar, Float[Array, " n"], Float[Array, " n"], Args], Scalar]

__all__ = ["Array", "ArrayLike", "Args", "Bool", "Float", "Int", "PyTree", "Scalar",
           "ScalarFunction", "ScalarLike"]
