"""Derivatives of simulation outputs with respect to named parameters, in reverse or forward
mode, at one point or over a sweep, and the normalised sensitivities d ln y / d ln p."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import xarray as xr

from ._spec import AbstractSpec, as_spec
from ._sweep import FAILED, STATUS, run_sweep

MODES = ("auto", "reverse", "forward")
#: ``mode="auto"`` differentiates in forward mode with respect to at most this many parameters
#: and in reverse mode beyond. Forward mode costs one tangent per parameter, reverse mode one
#: cotangent per output plus the stored or recomputed forward run; on the shimmy pulse one
#: ``jax.jacfwd`` over the three geometry parameters D, P_h, r_h cost fewer forward runs than
#: one reverse-mode gradient (docs/performance.md), so for a handful of parameters forward mode
#: is the cheaper derivative.
AUTO_FORWARD_MAX = 4
SCALAR_OUTPUT = "y"  # the output label of a function that returns a bare scalar
_VALUE, _DERIV = "value__", "derivative__"


def resolve_mode(mode: str, n_parameters: int) -> str:
    """``"forward"`` or ``"reverse"``: `mode` itself, or for ``"auto"`` forward mode with
    respect to at most :data:`AUTO_FORWARD_MAX` parameters and reverse mode beyond."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES} (got {mode!r})")
    if mode == "auto":
        return "forward" if n_parameters <= AUTO_FORWARD_MAX else "reverse"
    return mode


def adjoint_for(mode: str) -> diffrax.AbstractAdjoint:
    """The diffrax adjoint that `mode` needs in every ``memjax.simulate`` call: reverse mode
    (``jax.grad``/``jax.jacrev``) differentiates through the solver's loop with the default
    ``RecursiveCheckpointAdjoint``; forward mode (``jax.jacfwd``) cannot go through its
    ``custom_vjp`` and needs ``diffrax.ForwardMode()``."""
    if mode == "reverse":
        return diffrax.RecursiveCheckpointAdjoint()
    if mode == "forward":
        return diffrax.ForwardMode()
    raise ValueError(f"mode must be 'reverse' or 'forward' here (got {mode!r}; resolve "
                     f"'auto' with resolve_mode first)")


def _split_outputs(out) -> tuple[dict, dict]:
    """Floating-point scalar outputs (differentiated) and integer/bool ones (passed through)."""
    if not isinstance(out, Mapping):
        out = jnp.asarray(out)
        if out.ndim != 0 or not jnp.issubdtype(out.dtype, jnp.floating):
            raise ValueError(f"fn must return a floating-point scalar or a dict of them "
                             f"(got {out.dtype}{list(out.shape)})")
        return {SCALAR_OUTPUT: out}, {}
    values, aux = {}, {}
    for name, value in out.items():
        value = jnp.asarray(value)
        if jnp.issubdtype(value.dtype, jnp.floating):
            if value.ndim != 0:
                raise ValueError(f"output {name!r} of fn must be a scalar (got shape "
                                 f"{value.shape})")
            values[name] = value
        else:
            aux[name] = value
    if not values:
        raise ValueError("fn returned no floating-point output to differentiate")
    return values, aux


def _as_arrays(params: Mapping) -> dict:
    """Every value as a strongly typed JAX array: Python numbers would be static under
    ``filter_jit`` (a recompilation per value) and weakly typed ones a second cache entry."""
    out = {}
    for name, value in params.items():
        array = jnp.asarray(value)
        out[name] = jnp.asarray(array, dtype=array.dtype)
    return out


def _check_wrt(params: Mapping, wrt) -> tuple[str, ...]:
    wrt = tuple(params) if wrt is None else ((wrt,) if isinstance(wrt, str) else tuple(wrt))
    if not wrt:
        raise ValueError("wrt must name at least one parameter")
    missing = [name for name in wrt if name not in params]
    if missing:
        raise ValueError(f"wrt names {missing}, which are not in params ({sorted(params)})")
    return wrt


@eqx.filter_jit
def _value_and_jacobian(fn, wrt, mode, params):
    # fn, wrt and mode are static; the parameter values are traced, so new values (or a vmap
    # over them) reuse the compiled derivative.
    adjoint = adjoint_for(mode)
    x = {name: jnp.asarray(params[name], float) for name in wrt}
    fixed = {name: value for name, value in params.items() if name not in wrt}

    def f(x_):
        values, aux = _split_outputs(fn({**fixed, **x_}, adjoint))
        return values, (values, aux)

    jac = jax.jacrev if mode == "reverse" else jax.jacfwd
    derivatives, (values, aux) = jac(f, has_aux=True)(x)
    return values, derivatives, aux


def value_and_gradient(
    fn: Callable[[dict, diffrax.AbstractAdjoint], jax.Array],
    params: Mapping,
    wrt: str | Sequence[str] | None = None,
    *,
    mode: str = "auto",
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """Value and gradient of a scalar function of a parameter dict w.r.t. the named entries.

    ``fn(params, adjoint)`` takes the parameter dict and the diffrax adjoint to hand to *every*
    ``memjax.simulate`` call it makes (``simulate(..., adjoint=adjoint)``): that is how one
    function serves both modes, since forward mode needs ``diffrax.ForwardMode()`` and reverse
    mode the default ``RecursiveCheckpointAdjoint`` (see :func:`adjoint_for`). Use fixed steps
    (``simulate(..., steps=N)``) when comparing with finite differences: the derivative is then
    the exact derivative of the discrete solution.

    Compiled once per ``(fn, wrt, mode)`` and parameter shapes (``fn`` hashed by identity).
    Works under ``jax.vmap`` over batched parameter values, and inside ``jax.jit``.

    **Arguments:**

    - `fn`: ``fn(params: dict, adjoint) -> scalar`` (floating point).
    - `params`: ``{name: scalar}``; entries not in `wrt` are held fixed (still traced).
    - `wrt`: a name or names to differentiate with respect to (default: all of `params`).
    - `mode`: ``"auto"`` (default: ``"forward"`` for at most four (:data:`AUTO_FORWARD_MAX`)
      parameters in `wrt`, else ``"reverse"``), ``"reverse"`` (``jax.grad``: one backward pass
      for any number of parameters) or ``"forward"`` (``jax.jacfwd``: one tangent per
      parameter; cheaper in memory, and for few parameters in time too).

    **Returns:**

    ``(fn(params), {name: d fn / d params[name]})``, in the order of `wrt`.
    """
    wrt = _check_wrt(params, wrt)
    mode = resolve_mode(mode, len(wrt))  # a bad mode fails here, not inside a trace
    values, derivatives, _ = _value_and_jacobian(fn, wrt, mode, _as_arrays(params))
    if set(values) != {SCALAR_OUTPUT}:
        raise ValueError("fn must return a scalar for gradient(); use normalized_sensitivities "
                         "for several outputs")
    return values[SCALAR_OUTPUT], {name: derivatives[SCALAR_OUTPUT][name] for name in wrt}


def gradient(
    fn: Callable[[dict, diffrax.AbstractAdjoint], jax.Array],
    params: Mapping,
    wrt: str | Sequence[str] | None = None,
    *,
    mode: str = "auto",
) -> dict[str, jax.Array]:
    """``{name: d fn / d params[name]}`` of a scalar ``fn(params, adjoint)``; see
    :func:`value_and_gradient` (same arguments) for the calling convention."""
    return value_and_gradient(fn, params, wrt, mode=mode)[1]


class _SensitivityMember(eqx.Module):
    """The sweep member of :func:`normalized_sensitivities`: values, derivatives and the
    parameter values, flattened to one dict. Static fields only, so two equal instances hash
    equal and share the compiled sweep."""

    fn: Callable = eqx.field(static=True)
    wrt: tuple[str, ...] = eqx.field(static=True)
    mode: str = eqx.field(static=True)

    def __call__(self, member):
        values, derivatives, aux = _value_and_jacobian(self.fn, self.wrt, self.mode, member)
        out = dict(aux)
        for name, value in values.items():
            out[_VALUE + name] = value
            out[_DERIV + name] = jnp.stack([derivatives[name][p] for p in self.wrt])
        return out


def normalized_sensitivities(
    fn: Callable[[dict, diffrax.AbstractAdjoint], jax.Array | dict],
    params,
    wrt: str | Sequence[str] | None = None,
    *,
    mode: str = "auto",
    chunk_size: int = 64,
    store=None,
    progress: bool = False,
    devices=None,
) -> xr.Dataset:
    """Table of normalised sensitivities ``S = d ln y / d ln p = (p / y) dy/dp``.

    ``S`` is the relative change of an output per relative change of a parameter: ``S = 0.5``
    means that 1 % more ``p`` gives 0.5 % more ``y``. It is ``±inf``/NaN where ``y = 0``.

    **Arguments:**

    - `fn`: ``fn(params, adjoint)`` returning a floating-point scalar, or a dict of them (one
      row of outputs each); integer or bool entries of the dict (e.g. ``"status"``) are passed
      through undifferentiated. See :func:`value_and_gradient` for `adjoint`.
    - `params`: ``{name: scalar}`` for one point, or a :class:`Grid` / :class:`Cases` / list of
      dicts to evaluate the derivatives at every member of a sweep (with :func:`run_sweep`:
      vmapped, chunked, resumable with `store`, sharded over `devices`).
    - `wrt`: the parameters (default: all of them).
    - `mode`: ``"auto"`` (default; see :func:`value_and_gradient`), ``"reverse"`` or
      ``"forward"``.
    - `chunk_size`, `store`, `progress`, `devices`: passed to :func:`run_sweep` (sweep only).

    **Returns:**

    An ``xarray.Dataset`` with ``value`` (dims ``output``), ``derivative`` and ``sensitivity``
    (dims ``output, parameter``), preceded on a sweep by the spec's dimensions, where ``status``
    and ``failed`` also come from :func:`run_sweep`. Coordinate ``parameter_value`` holds ``p``.
    """
    resolve_mode(mode, 0)  # a bad mode fails here, not inside a trace
    if isinstance(params, Mapping):
        wrt = _check_wrt(params, wrt)
        mode = resolve_mode(mode, len(wrt))
        member = _SensitivityMember(fn, wrt, mode)
        outputs = jax.device_get(member(_as_arrays(params)))
        outputs = {k: np.asarray(v) for k, v in outputs.items()}
        p = np.array([float(params[name]) for name in wrt])
        return _table(outputs, (), p, wrt, {})
    spec: AbstractSpec = as_spec(params)
    wrt = _check_wrt(spec.members(), wrt)
    mode = resolve_mode(mode, len(wrt))
    sweep = run_sweep(_SensitivityMember(fn, wrt, mode), spec, chunk_size=chunk_size,
                      store=store, progress=progress, devices=devices)
    dims = spec.dims
    outputs = {name: sweep[name].values for name in sweep.data_vars}
    like = sweep[STATUS]
    p = np.stack([sweep[name].broadcast_like(like).transpose(*dims).values for name in wrt],
                 axis=-1)
    return _table(outputs, dims, p, wrt, dict(sweep.coords), attrs=sweep.attrs)


def _table(outputs, dims, p, wrt, coords, attrs=None) -> xr.Dataset:
    names = [k[len(_VALUE):] for k in outputs if k.startswith(_VALUE)]
    value = np.stack([outputs[_VALUE + n] for n in names], axis=-1)
    derivative = np.stack([outputs[_DERIV + n] for n in names], axis=-2)
    with np.errstate(divide="ignore", invalid="ignore"):
        sensitivity = derivative * p[..., None, :] / value[..., :, None]
    data = {"value": (dims + ("output",), value),
            "derivative": (dims + ("output", "parameter"), derivative),
            "sensitivity": (dims + ("output", "parameter"), sensitivity)}
    for name, array in outputs.items():
        if not name.startswith((_VALUE, _DERIV)):
            data[name] = (dims, array)
    coords = {**coords, "output": names, "parameter": list(wrt),
              "parameter_value": (dims + ("parameter",), p)}
    ds = xr.Dataset(data, coords=coords, attrs=dict(attrs or {}))
    if not dims and STATUS in ds:
        ds[FAILED] = (ds[STATUS] != 0) | ~np.all(np.isfinite(value))
    return ds
