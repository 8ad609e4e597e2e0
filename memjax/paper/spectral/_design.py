"""A random-road ride objective on the exact RMS: the spectral counterpart of
:func:`memjax.models.shimmy.ride_objective` for :func:`memjax.studies.size_meminerter`.

``J(device) = Σ_k w_k · RMS(BA)_k`` over operating conditions ``k`` (load, speed, road), with
the RMS of the linearised shimmy model on the road of eq 80: over a horizon from the
time-domain runs' start (default 10 s, what ``ride_objective`` estimates from road samples)
or stationary. No road seeds: the expectation over roads is exact. The second value is a
stroke bound for the sizing's stroke constraint, ``peak_factor · σ_stroke(T)``, the largest
RMS mem-inerter stroke at the horizon times a Gaussian peak factor.

Conditions that differ only in the road's roughness share one linearisation and one Gramian
pass: the road of eq 80 enters the state space only through its input matrix ``B ∝ √G_q``, so
the noise part of every second moment is proportional to ``G_q`` (``Q = B Bᵀ``), and the part
from the initial shimmy does not depend on it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from memjax.elements import FluidMemInerter
from memjax.models import shimmy
from memjax.studies.spectral import SERIES_BOUND, horizon_gramians, series_norm

from ._shimmy import shimmy_initial_state, shimmy_rms, shimmy_road_state_space, stroke_rms

#: Condition names :func:`spectral_ride_objective` understands.
CONDITIONS = ("load", "m_b", "speed", "road_class", "gq")
#: The ``‖Ã‖₁`` [1/s] (balanced state matrix) that :func:`spectral_ride_objective`'s default
#: doublings cover: about twice the shimmy model's 448 /s at Table 1's geometry (any load and
#: speed), above the 635 /s of the worst feasible corner of the sizing box of
#: ``tests/paper/test_spectral_shimmy.py``. Narrow fluid channels raise it (3443 /s at an
#: infeasible corner of that box); each doubling of it costs one doubling, about 3 % of an
#: evaluation.
SERIES_NORM = 1000.0
#: Default Gaussian peak factor of the stroke bound: 3σ, exceeded at a given instant with
#: probability 0.27 %. A rule of thumb, not a peak statistic over the run (overridable).
PEAK_FACTOR = 3.0


def _condition_arrays(conditions: Mapping):
    unknown = sorted(set(conditions) - set(CONDITIONS))
    if unknown:
        raise ValueError(f"unknown conditions {unknown}; allowed: {list(CONDITIONS)}")
    for a, b in (("load", "m_b"), ("road_class", "gq")):
        if a in conditions and b in conditions:
            raise ValueError(f"give {a!r} or {b!r}, not both")
    sizes = {np.size(v) for v in conditions.values()
             if not isinstance(v, str) and np.ndim(v) > 0}
    if len(sizes) > 1 or any(np.ndim(v) > 1 for v in conditions.values()
                             if not isinstance(v, str)):
        raise ValueError("conditions must be (N,) arrays of one length N or scalars")
    n = sizes.pop() if sizes else 1

    def column(value):
        return jnp.broadcast_to(jnp.asarray(value, float), (n,))

    if "m_b" in conditions:
        m_b = column(conditions["m_b"])
    else:
        load = column(conditions.get("load", 0.0))
        lo, hi = shimmy.SPRUNG_MASS["none"], shimmy.SPRUNG_MASS["full"]
        m_b = lo + (hi - lo) * load
    if "gq" in conditions:
        gq = column(conditions["gq"])
    else:
        road = conditions.get("road_class", "B")
        gq = (column(shimmy.road_class_gq(road)) if isinstance(road, str)
              else jnp.stack([shimmy.road_class_gq(r) for r in np.atleast_1d(road)])
              * jnp.ones(n))
    speed = column(conditions.get("speed", 20.0))
    return n, m_b, speed, gq


def spectral_ride_objective(
    conditions: Mapping,
    weights=None,
    *,
    horizon: float | None = 10.0,
    base: shimmy.ShimmyParams | None = None,
    indicator: str = "BA",
    peak_factor: float = PEAK_FACTOR,
    doublings: int | None = None,
) -> Callable[..., tuple[jax.Array, jax.Array]]:
    """The objective ``device -> (J, stroke bound)`` on the exact RMS (module docstring).

    **Arguments:**

    - `conditions`: ``{name: values}`` with names from :data:`CONDITIONS` (``load`` 0-1 or
      ``m_b`` [kg]; ``speed`` [m/s]; ``road_class`` letters or indices, or ``gq`` [m³]):
      ``(N,)`` arrays or scalars shared by all N conditions.
    - `weights`: ``(N,)`` (default ``1/N`` each).
    - `horizon`: ``T`` [s] of the time-averaged RMS from the runs' start, or ``None`` for the
      stationary RMS (then an unstable condition makes ``J = inf``, as a failed run does in
      ``ride_objective``).
    - `base`: parameters other than load, speed and geometry (default ``ShimmyParams()``).
    - `indicator`: which of :data:`memjax.models.shimmy.INDICATORS` (default ``"BA"``).
    - `peak_factor`: of the stroke bound (:data:`PEAK_FACTOR`); the stroke's RMS is taken at
      `horizon` (10 s if `horizon` is ``None``).
    - `doublings`: of :func:`~memjax.studies.spectral.horizon_gramians` (with a horizon).
      Default: enough for ``‖Ã‖₁ ≤`` :data:`SERIES_NORM` (18 for 10 s). A design whose first
      interval leaves the series' range (:data:`~memjax.studies.spectral.SERIES_BOUND`) stops
      the call with an error, rather than returning a less accurate value;
      :func:`~memjax.studies.spectral.horizon_doublings` of its state space says how many it
      needs.

    **Returns:**

    ``objective(device, adjoint=None)``, a JAX function of a
    :class:`~memjax.elements.FluidMemInerter`, differentiable in both modes; `adjoint` is
    accepted and not used (as in ``ride_objective``).
    """
    if indicator not in shimmy.INDICATORS:
        raise ValueError(f"indicator must be one of {list(shimmy.INDICATORS)} (got "
                         f"{indicator!r})")
    if horizon is not None and not (np.isfinite(horizon) and horizon > 0):
        raise ValueError(f"horizon must be None (stationary) or finite and > 0 [s] (got "
                         f"{horizon})")
    if not (np.isfinite(peak_factor) and peak_factor > 0):
        raise ValueError(f"peak_factor must be finite and > 0 (got {peak_factor})")
    n, m_b, speed, gq = _condition_arrays(conditions)
    weights = np.full(n, 1.0 / n) if weights is None else np.asarray(weights, float)
    if weights.shape != (n,):
        raise ValueError(f"weights must have shape ({n},) (one per condition; got "
                         f"{weights.shape})")
    base = shimmy.ShimmyParams() if base is None else base
    k = shimmy.INDICATORS.index(indicator)
    stroke_horizon = 10.0 if horizon is None else horizon
    # One Gramian pass per (m_b, speed), at the first condition's G_q; the others scale by
    # their G_q ratio (module docstring).
    _, first, inverse = np.unique(np.stack([np.asarray(m_b), np.asarray(speed)], axis=1),
                                  axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    ratio = gq / gq[first][inverse]
    if horizon is not None and doublings is None:
        doublings = max(0, int(np.ceil(np.log2(SERIES_NORM * horizon / SERIES_BOUND))))
    elif horizon is not None and not (isinstance(doublings, int) and doublings >= 0):
        raise ValueError(f"doublings must be None or an integer >= 0 (got {doublings!r})")

    @eqx.filter_jit
    def _evaluate(device):
        def one(m, v, g):
            p = eqx.tree_at(lambda p_: (p_.m_b, p_.v, p_.meminerter), base, (m, v, device))
            if horizon is None:
                cov = shimmy_rms(p, gq=g)
                stroke = jnp.max(stroke_rms(p, gq=g, horizon=stroke_horizon))
                return cov.rms[k], cov.status, stroke
            # One state space (all 20 states) for the indicator and the strokes, one Gramian
            # pass for the noise and the initial shimmy together.
            ss = shimmy_road_state_space(p, gq=g, outputs="all")
            t = jnp.asarray(horizon, float)
            z0 = shimmy_initial_state(p, ss)
            a = eqx.error_if(
                ss.A, series_norm(ss.A, t, doublings) > SERIES_BOUND,
                f"spectral_ride_objective: this design leaves the series' range of "
                f"{doublings} doublings (series_norm > {SERIES_BOUND}); pass more doublings "
                f"(horizon_doublings of its state space says how many)")
            gram, s, _, gram0 = horizon_gramians(a, ss.B @ ss.B.T, t,
                                                 q0=jnp.outer(z0, z0), doublings=doublings)
            c = ss.C
            strokes = jnp.diagonal(c[-2:] @ gram @ c[-2:].T)
            return c[k] @ s @ c[k] / t, c[k] @ gram0 @ c[k] / t, strokes

        if horizon is None:
            values, status, strokes = jax.vmap(one)(m_b, speed, gq)
        else:
            noise, start, stroke_var = jax.vmap(one)(m_b[first], speed[first], gq[first])
            values = jnp.sqrt(ratio * noise[inverse] + start[inverse])
            strokes = jnp.max(jnp.sqrt(ratio[:, None] * stroke_var[inverse]), axis=1)
            status = jnp.zeros(values.shape, jnp.int32)
        j = jnp.where(jnp.all(status == 0), jnp.sum(jnp.asarray(weights) * values), jnp.inf)
        return j, peak_factor * jnp.max(strokes)

    def objective(device: FluidMemInerter, adjoint=None):
        del adjoint
        return _evaluate(device)

    return objective
