"""Output-error least squares through the simulation: Levenberg-Marquardt (optimistix) on the
weighted residuals of measured histories, and the Gauss-Newton covariance of the estimate."""

from __future__ import annotations

from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

#: Relative and absolute tolerances of the Levenberg-Marquardt iteration (on the parameters'
#: step, in the log parameters of the fits, so 1e-8 is a relative change of 1e-8) and its step
#: limit: the fits here converge in a few tens of steps; the limit only bounds a failed fit.
RTOL, ATOL, MAX_STEPS = 1e-8, 1e-8, 200


class FitResult(eqx.Module):
    """A least-squares estimate and its Gauss-Newton statistics (one noise realisation, or a
    batch of them under ``jax.vmap``).

    **Fields:**

    - `theta`: (p,) the estimate.
    - `residuals`: (m,) weighted residuals at the estimate.
    - `jacobian`: (m, p) their Jacobian (``jax.jacfwd`` through the simulation).
    - `sigma2`: residual variance ``Σ r² / (m − p)`` (in the weighted units: about the
      squared relative noise level).
    - `covariance`: (p, p) ``sigma2 · (JᵀJ)⁻¹``, the Gauss-Newton covariance of `theta`
      (pseudo-inverse: meaningful only where `JᵀJ` is well conditioned, see
      :func:`hessian_spectrum`).
    - `steps`: Levenberg-Marquardt steps taken.
    - `converged`: whether the iteration met its tolerances.
    """

    theta: Float[Array, " p"]
    residuals: Float[Array, " m"]
    jacobian: Float[Array, "m p"]
    sigma2: Float[Array, ""]
    covariance: Float[Array, "p p"]
    steps: Array
    converged: Array

    @property
    def standard_errors(self) -> Float[Array, " p"]:
        """Square roots of the covariance's diagonal."""
        return jnp.sqrt(jnp.diagonal(self.covariance, axis1=-2, axis2=-1))


def weighted_residuals(predicted: Float[Array, "R S T"], measured: Float[Array, "R S T"],
                       scale: Float[Array, "R S 1"]) -> Float[Array, " m"]:
    """(predicted − measured) / scale, flattened; samples where the prediction left the
    model's domain (NaN) count as a prediction of zero, a finite penalty that a fit's step
    then avoids instead of a NaN that would stop it."""
    predicted = jnp.where(jnp.isnan(predicted), 0.0, predicted)
    return jnp.ravel((predicted - measured) / scale)


def signal_scale(measured: Float[Array, "R S T"]) -> Float[Array, "R S 1"]:
    """The RMS of each measured signal: the weight 1/RMS makes the residuals relative, so
    records and signals of different units and sizes count alike (with a relative noise
    level, this is the maximum-likelihood weighting)."""
    return jnp.sqrt(jnp.mean(measured**2, axis=-1, keepdims=True))


def check_measured(measured, shape) -> None:
    """Raise ``ValueError`` unless `measured` has the programme's shape and is finite."""
    if isinstance(measured, jax.core.Tracer):
        return
    if np.shape(measured) != tuple(shape):
        raise ValueError(f"measured must have shape (records, 2, samples) = {tuple(shape)} "
                         f"(got {np.shape(measured)})")
    if not np.all(np.isfinite(np.asarray(measured))):
        raise ValueError("measured must be finite")


def least_squares(residual_fn: Callable[[Array, object], Array], theta0: Float[Array, " p"],
                  data, *, max_steps: int = MAX_STEPS) -> FitResult:
    """Minimise ½ Σ r(θ)² by Levenberg-Marquardt, then take the Gauss-Newton statistics.

    **Arguments:**

    - `residual_fn`: ``r(θ, data) -> (m,)``, differentiable in forward mode.
    - `theta0`: (p,) starting point.
    - `data`: passed to `residual_fn` (the measurements; a batch axis under ``jax.vmap``).
    - `max_steps`: step limit (reaching it gives ``converged = False``, not an exception).

    **Returns:**

    A :class:`FitResult`.
    """
    solver = optx.LevenbergMarquardt(rtol=RTOL, atol=ATOL)
    sol = optx.least_squares(residual_fn, solver, theta0, args=data, max_steps=max_steps,
                             throw=False)
    theta = sol.value
    r = residual_fn(theta, data)
    J = jax.jacfwd(residual_fn)(theta, data)
    m, p = J.shape
    sigma2 = jnp.sum(r**2) / (m - p)
    cov = sigma2 * jnp.linalg.pinv(J.T @ J)
    return FitResult(theta=theta, residuals=r, jacobian=J, sigma2=sigma2, covariance=cov,
                     steps=sol.stats["num_steps"],
                     converged=sol.result == optx.RESULTS.successful)


def hessian_spectrum(jacobian: Float[Array, "m p"]):
    """Eigen-decomposition of the Gauss-Newton Hessian JᵀJ, to tell which parameter
    combinations the data determine: ``(eigenvalues ascending, eigenvectors as columns,
    condition number λ_max / λ_min)``. An eigenvalue at rounding level (relative to the
    largest) marks a direction the data do not see at all."""
    H = np.asarray(jacobian).T @ np.asarray(jacobian)
    values, vectors = np.linalg.eigh(H)
    cond = values[-1] / max(abs(values[0]), np.finfo(float).tiny)
    return values, vectors, cond
