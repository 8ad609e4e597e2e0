"""The geometry of a known device type, the fluid mem-inerter (paper eqs 52-57), from rig
histories: least squares in the logarithms of the geometric parameters, with Gauss-Newton
intervals, and the spectrum that says which parameters the data determine."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ...elements import FluidMemInerter
from ._fit import FitResult, check_measured, least_squares, signal_scale, weighted_residuals
from ._programme import Programme

#: The geometry a rig test can determine. The law δ̂(x) = (b0/2)(w − x) x (eq 52) depends on
#: the geometry through b0 and w only, and D, P_h, r_h (and d, ρ) enter only through b0
#: (eq 57), so at most one of them, with w, is identified; :func:`geometry_spectrum` shows
#: it. r_h is chosen because b0 ∝ r_h⁻² is its strongest and simplest dependence.
IDENTIFIABLE = ("r_h", "w")
#: The four geometric parameters the fit is asked about.
ASKED = ("D", "P_h", "r_h", "w")
#: Two-sided normal quantile of a 95 % interval.
Z95 = 1.959963984540054


def geometry_device(log_values, names, base: FluidMemInerter) -> FluidMemInerter:
    """`base` with the fields `names` set to exp(`log_values`)."""
    values = jnp.exp(jnp.asarray(log_values))
    return eqx.tree_at(lambda d: [getattr(d, n) for n in names], base,
                       [values[i] for i in range(len(names))])


def _check_names(names):
    bad = [n for n in names if n not in FluidMemInerter.GEOMETRY]
    if bad or len(set(names)) != len(names) or not names:
        raise ValueError(f"names must be distinct fields of {FluidMemInerter.GEOMETRY} "
                         f"(got {names!r})")


def _residual_fn(programme, names, base):
    def residual(theta, data):
        measured, scale = data
        predicted = programme.simulate(geometry_device(theta, names, base), forward_mode=True)
        return weighted_residuals(predicted, measured, scale)

    return residual


@eqx.filter_jit
def _fit(programme, measured, theta0, names, base):
    return least_squares(_residual_fn(programme, names, base), theta0,
                         (measured, signal_scale(measured)))


def fit_geometry(programme: Programme, measured, *, names=IDENTIFIABLE,
                 base: FluidMemInerter | None = None, start=None) -> FitResult:
    """Fit the geometric fields `names` of a fluid mem-inerter to measured histories.

    **Arguments:**

    - `programme`: the records that produced `measured`.
    - `measured`: (records, 2, samples) measured stroke and force histories (a leading batch
      axis of noise realisations is allowed under ``jax.vmap``).
    - `names`: the fields fitted (default :data:`IDENTIFIABLE`); the others stay at `base`'s.
    - `base`: the device's known geometry (default the Table 1 prototype).
    - `start`: starting values of `names` (default `base`'s).

    **Returns:**

    A :class:`FitResult` in θ = log(values of `names`).
    """
    names = tuple(names)
    _check_names(names)
    base = FluidMemInerter() if base is None else base
    check_measured(measured, programme.shape)
    start = [getattr(base, n) for n in names] if start is None else start
    if not isinstance(start, jax.core.Tracer) and not np.all(np.asarray(start) > 0):
        raise ValueError(f"start must be > 0 (got {start!r})")
    theta0 = jnp.log(jnp.asarray(start, float))
    return _fit(programme, measured, theta0, names, base)


def intervals(fit: FitResult, level_z: float = Z95):
    """Intervals exp(θ ± z·se) of the fitted values (a symmetric interval in log space):
    ``(low, high)``, each (p,) (or batched like `fit`)."""
    se = fit.standard_errors
    return jnp.exp(fit.theta - level_z * se), jnp.exp(fit.theta + level_z * se)


def geometry_jacobian(programme: Programme, measured, *, names=ASKED,
                      base: FluidMemInerter | None = None):
    """The Jacobian of the weighted residuals with respect to log(`names`) at `base` (for
    :func:`~memjax.studies.identification.hessian_spectrum`)."""
    names = tuple(names)
    _check_names(names)
    base = FluidMemInerter() if base is None else base
    check_measured(measured, programme.shape)
    theta = jnp.log(jnp.stack([jnp.asarray(getattr(base, n), float) for n in names]))
    fn = _residual_fn(programme, names, base)
    return eqx.filter_jit(jax.jacfwd(fn))(theta, (measured, signal_scale(measured)))


def coverage(programme: Programme, true: FluidMemInerter, noise: float, realisations: int,
             key, *, names=IDENTIFIABLE, start=None, level_z: float = Z95) -> dict:
    """Coverage of the Gauss-Newton intervals over noise realisations: the histories of
    `true` with `realisations` independent noise draws, each fitted (one batched fit under
    ``jax.vmap``), and the fraction whose interval holds the true value.

    **Arguments:**

    - `programme`, `true`: the records and the true device.
    - `noise`: relative noise level (see ``memjax.models.rig.measure``), > 0.
    - `realisations`: number of noise draws, >= 1.
    - `key`: ``jax.random`` key of the draws.
    - `names`, `start`: as for :func:`fit_geometry` (`true` is the base).
    - `level_z`: interval half-width in standard errors (default the 95 % quantile).

    **Returns:**

    ``{"covered": (p,) fraction per parameter, "converged": fraction of the fits that
    converged, "estimates": (n, p) fitted values, "low", "high": (n, p) intervals}``.
    """
    from ...models.rig import measure

    if not (np.isfinite(noise) and noise > 0):
        raise ValueError(f"noise must be finite and > 0 (got {noise!r})")
    if not (isinstance(realisations, int) and realisations >= 1):
        raise ValueError(f"realisations must be an integer >= 1 (got {realisations!r})")
    names = tuple(names)
    clean = programme.simulate(true)
    keys = jax.random.split(key, realisations)
    measured = jax.vmap(lambda k: measure(clean, noise, k))(keys)
    start = [getattr(true, n) for n in names] if start is None else start
    fits = jax.vmap(lambda m: fit_geometry(programme, m, names=names, base=true,
                                           start=start))(measured)
    low, high = intervals(fits, level_z)
    truth = jnp.stack([jnp.asarray(getattr(true, n), float) for n in names])
    inside = (low <= truth) & (truth <= high) & fits.converged[:, None]
    return {"covered": np.asarray(jnp.mean(inside, axis=0)),
            "converged": float(jnp.mean(fits.converged)),
            "estimates": np.asarray(jnp.exp(fits.theta)), "low": np.asarray(low),
            "high": np.asarray(high)}
