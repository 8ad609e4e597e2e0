"""The random road of eq 80 as an exact shaping filter: white noise in, road heights out.

Eq 80 is the first-order process ``q̇ = −2π f0 q + b w`` with ``f0 = n00 v`` and
``b = 2π n0 √(G_q(n0) v / 2)`` for unit white noise (``E w(t) w(s) = δ(t − s)``), the
normalisation :func:`memjax.models.shimmy.random_road` uses: its PSD is the ISO 8608 target
``G_q(n0) (n/n0)⁻²`` well above the cut-off and its variance
:func:`memjax.models.shimmy.stationary_variance`. As a :class:`StateSpace` with unit-intensity
inputs it is exact, not an approximation of the road: augmented to the vehicle's state
(:func:`~memjax.studies.spectral.series`), the Lyapunov equation gives the vehicle's response
to the road of the time-domain runs. A time-domain road started at rest (``q(0) = 0``)
corresponds to the filter's state started at zero.
"""

from __future__ import annotations

import jax.numpy as jnp

from memjax.models import shimmy
from memjax.studies.spectral import StateSpace

#: The road inputs of the shimmy model: heights and their rates under the left and right wheel.
ROAD_INPUTS = ("q_L", "q_R", "dq_L/dt", "dq_R/dt")


def iso8608_filter(speed, gq, *, n0=0.1, n00=0.011, independent: bool = True) -> StateSpace:
    """The road of eq 80 under both front wheels as a shaping filter (module docstring).

    **Arguments:**

    - `speed`: v [m/s]; `gq`: ``G_q(n0)`` [m³] (:func:`memjax.models.shimmy.road_class_gq`).
    - `n0`, `n00`: reference and cut-off spatial frequencies [1/m] (the defaults of
      :class:`memjax.models.shimmy.ShimmyParams`).
    - `independent`: independent left and right tracks (two noise inputs, two filter states)
      or identical ones (one of each), as ``ShimmyParams.independent_tracks``.

    **Returns:**

    A :class:`StateSpace` with unit white-noise inputs ``w_L, w_R`` (or ``w``) and the outputs
    :data:`ROAD_INPUTS`.
    """
    v, gq = jnp.asarray(speed, float), jnp.asarray(gq, float)
    rate = 2.0 * jnp.pi * jnp.asarray(n00, float) * v
    gain = 2.0 * jnp.pi * jnp.asarray(n0, float) * jnp.sqrt(gq * v / 2.0)
    if independent:
        eye = jnp.eye(2)
        spread, names, inputs = eye, ("q_L (filter)", "q_R (filter)"), ("w_L", "w_R")
    else:
        spread, names, inputs = jnp.ones((2, 1)), ("q (filter)",), ("w",)
    m = spread.shape[1]
    a = -rate[..., None, None] * jnp.eye(m)
    b = gain[..., None, None] * jnp.eye(m)
    c = jnp.concatenate([jnp.broadcast_to(spread, a.shape[:-2] + spread.shape),
                         -rate[..., None, None] * spread], axis=-2)
    d = jnp.concatenate([jnp.zeros(a.shape[:-2] + spread.shape),
                         gain[..., None, None] * spread], axis=-2)
    return StateSpace(A=a, B=b, C=c, D=d, state_names=names, input_names=inputs,
                      output_names=ROAD_INPUTS)


def road_filter_for(params: shimmy.ShimmyParams, road_class="B", gq=None) -> StateSpace:
    """:func:`iso8608_filter` at ``params.v`` with its ``n0``, ``n00`` and
    ``independent_tracks``, for an ISO class (letter or index,
    :func:`memjax.models.shimmy.road_class_gq`) or, if given, the value `gq` [m³]."""
    gq = shimmy.road_class_gq(road_class) if gq is None else gq
    return iso8608_filter(params.v, gq, n0=params.n0, n00=params.n00,
                          independent=params.independent_tracks)
