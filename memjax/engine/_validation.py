"""Construction-time validation of parameters, shared by every layer that builds models.

Bad construction-time input raises a plain `ValueError` that names the owner, the field and
the allowed range. Checks run on concrete values only: under `jax.grad`, `jax.vmap` or
`jax.jit` a field is a tracer whose value cannot be inspected, and a module rebuilt from
tracers was checked when it was first built from concrete values.
"""

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike


def as_float_array(value: ArrayLike) -> Array:
    """Field converter: a JAX array of inexact dtype.

    Integers are promoted to the default float dtype, so that every parameter is a
    differentiable leaf (`jax.grad`, `eqx.filter_grad`) and not a Python scalar.
    """
    value = jnp.asarray(value)
    if not jnp.issubdtype(value.dtype, jnp.inexact):
        value = value.astype(jnp.result_type(float))
    return value


def as_float_arrays(*values: ArrayLike) -> list[Array]:
    """Several arguments as float arrays of one common dtype and one broadcast shape."""
    arrays = [as_float_array(v) for v in values]
    dtype = jnp.result_type(*arrays)
    return jnp.broadcast_arrays(*[a.astype(dtype) for a in arrays])


def is_concrete(*values: object) -> bool:
    """Whether none of `values` is a JAX tracer.

    Construction-time validation only runs on concrete values: under `jax.grad`, `jax.vmap`
    or `jax.jit` the fields are tracers whose values cannot be inspected, and an element
    rebuilt from tracers was already validated when it was first built from concrete values.
    """
    return not any(isinstance(v, jax.core.Tracer) for v in values)


def _format(value: np.ndarray) -> str:
    return repr(float(value)) if value.ndim == 0 else np.array2string(value)


def check_finite(owner: str, name: str, value: ArrayLike) -> None:
    """Raise `ValueError` unless every entry of the concrete `value` is finite."""
    if not is_concrete(value):
        return
    array = np.asarray(value)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{owner}: {name} must be finite (got {name}={_format(array)})")


def check_positive(owner: str, name: str, value: ArrayLike) -> None:
    """Raise `ValueError` unless every entry of the concrete `value` is finite and > 0."""
    if not is_concrete(value):
        return
    array = np.asarray(value)
    # Written so that NaN fails too.
    if not np.all(np.isfinite(array) & (array > 0)):
        raise ValueError(f"{owner}: {name} must be finite and > 0 (got {name}={_format(array)})")


def check_nonnegative(owner: str, name: str, value: ArrayLike) -> None:
    """Raise `ValueError` unless every entry of the concrete `value` is finite and >= 0."""
    if not is_concrete(value):
        return
    array = np.asarray(value)
    if not np.all(np.isfinite(array) & (array >= 0)):
        raise ValueError(f"{owner}: {name} must be finite and >= 0 (got {name}={_format(array)})")




def check_in_range(owner: str, name: str, value: ArrayLike, low: float, high: float,
                   unit: str = "", *, low_open: bool = False, reason: str = "") -> None:
    """Raise `ValueError` unless every entry of the concrete `value` lies in ``[low, high]``
    (``(low, high]`` if `low_open`); the message names the range, its unit and its `reason`."""
    if not is_concrete(value):
        return
    array = np.asarray(value)
    above = array > low if low_open else array >= low
    # Written so that NaN fails too.
    if not np.all(above & (array <= high)):
        left = "(" if low_open else "["
        why = f"; {reason}" if reason else ""
        raise ValueError(f"{owner}: {name} must be in {left}{low:g}, {high:g}]"
                         f"{' ' + unit if unit else ''}{why} (got {name}={_format(array)})")
