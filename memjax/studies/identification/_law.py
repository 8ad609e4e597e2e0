"""A free-form mem-inerter law from rig histories: the knot values of a
:class:`~memjax.elements.SplineMemInerter` by least squares through the simulation."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ...elements import SplineMemInerter
from ._fit import FitResult, check_measured, least_squares, signal_scale, weighted_residuals
from ._programme import Programme

#: Weight λ of the smoothness penalty λ Σ_k (h² B''_k / B̄)², with B''_k the second divided
#: differences of the knot values, h the mean knot spacing and B̄ their geometric mean. It
#: penalises the curvature of B itself, so a law linear in x (the fluid mem-inerter, eq 53)
#: costs nothing. 1e-4 is small next to the data term at a 1 % noise level (about m · 1e-4
#: for m residuals), so it decides only what the data barely see: knot values near the ends
#: of the domain, where the strokes rarely go.
SMOOTHNESS = 1e-4
#: Starting inertance of a fit [kg], the same at every knot (a rough prior guess; it only
#: needs to keep the starting runs inside the knot domain).
START_INERTANCE = 10.0


def _curvature(knots, theta):
    b = jnp.exp(theta)
    h = jnp.diff(knots)
    slopes = jnp.diff(b) / h
    second = 2 * jnp.diff(slopes) / (h[1:] + h[:-1])
    return second * jnp.mean(h) ** 2 / jnp.exp(jnp.mean(theta))


def _residual_fn(programme, knots, smoothness):
    def residual(theta, data):
        measured, scale = data
        predicted = programme.simulate(SplineMemInerter(knots, theta), forward_mode=True)
        r = weighted_residuals(predicted, measured, scale)
        return jnp.concatenate([r, jnp.sqrt(smoothness) * _curvature(knots, theta)])

    return residual


@eqx.filter_jit
def _fit(programme, measured, knots, theta0, smoothness):
    return least_squares(_residual_fn(programme, knots, smoothness), theta0,
                         (measured, signal_scale(measured)))


def fit_law(programme: Programme, measured, knots, *, smoothness=SMOOTHNESS,
            start=START_INERTANCE) -> tuple[SplineMemInerter, FitResult]:
    """Fit a spline mem-inerter on `knots` to measured histories.

    **Arguments:**

    - `programme`: the records that produced `measured`.
    - `measured`: (records, 2, samples) measured stroke and force histories.
    - `knots`: the spline's knots (see :class:`~memjax.elements.SplineMemInerter`); they must
      cover the measured strokes, or the runs stop at the knot domain's edge.
    - `smoothness`: λ of the curvature penalty (see :data:`SMOOTHNESS`), >= 0.
    - `start`: starting inertance [kg], > 0: one value or one per knot.

    **Returns:**

    ``(element, fit)``: the fitted :class:`~memjax.elements.SplineMemInerter` and the
    :class:`FitResult` in θ = log(b_k / 1 kg).
    """
    knots = jnp.asarray(knots, float)
    SplineMemInerter(knots, jnp.zeros_like(knots))  # validates the knots
    check_measured(measured, programme.shape)
    if not (np.isfinite(smoothness) and smoothness >= 0):
        raise ValueError(f"smoothness must be finite and >= 0 (got {smoothness!r})")
    start = np.broadcast_to(np.asarray(start, float), knots.shape)
    if not np.all(start > 0):
        raise ValueError(f"start must be > 0 (got {start.tolist()!r})")
    fit = _fit(programme, measured, knots, jnp.log(jnp.asarray(start)), jnp.asarray(smoothness))
    return SplineMemInerter(knots, fit.theta), fit
