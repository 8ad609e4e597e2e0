"""The shimmy model (paper Section 6) in state-space form, on the random road of eq 80.

The linearisation is about straight running (:func:`memjax.paper.stability.shimmy_linearization`:
the zero state, every mem-inerter at its equilibrium stroke 0, so its inertance is frozen at
``B(0)``), with the two damper-node positions removed (structural zeros; no indicator reads
them). The inputs are the road heights and their rates under both front wheels
(:data:`ROAD_INPUTS`), the outputs the nine indicators of Tables 4-5
(:data:`memjax.models.shimmy.INDICATORS`, the same functions the time-domain runs use:
BA and BRAA from the accelerations of eq 58, SWS of eq 64, DTL of eq 76, θ1-3). The road enters
through a road object whose height is linear in time about ``t = 0``,
``q(t) = q + q̇ t`` with the exact integral ``ξ(t) = q t + q̇ t²/2`` (eq 62), so ``B`` and ``D``
are derivatives of the model's own equations, not a hand-written input matrix.
"""

from __future__ import annotations

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from memjax.models import shimmy
from memjax.paper.stability import NEUTRAL
from memjax.studies.spectral import (
    StateSpace,
    horizon_covariance,
    series,
    state_space,
    stationary_covariance,
)

from ._road import ROAD_INPUTS, road_filter_for


class RoadInput(shimmy.AbstractRoad):
    """A road whose heights are linear in time about ``t = 0``: the operating point of the
    road inputs (module docstring).

    **Fields:**

    - `q`: heights ``(q_L, q_R)`` at ``t = 0`` [m]; `rate`: their rates [m/s].
    - `speed`: v [m/s].
    """

    q: Float[Array, 2]
    rate: Float[Array, 2]
    speed: Float[Array, ""]

    def profile(self, t):
        return self.q + self.rate * t

    def integral(self, t):
        return self.q * t + 0.5 * self.rate * t**2

    @property
    def duration(self) -> float:
        return float("inf")


def _inject(args, u):
    params, road = args
    return params, RoadInput(q=u[:2], rate=u[2:], speed=road.speed)


def _indicators(t, state, args, system):
    return shimmy.indicator_signals(t, state, args, system=system)


def _strokes(t, state, args, system):
    return shimmy.strokes(args[0], state.x)


def _all(t, state, args, system):
    return jnp.concatenate([_indicators(t, state, args, system),
                            _strokes(t, state, args, system)])


#: Outputs of :func:`shimmy_state_space`: ``(function, names, states removed)``. The strokes
#: read the damper nodes, so their neutral positions stay (a zero eigenvalue: the strokes of
#: the linear model drift, and only their finite-horizon variance exists).
STROKES = ("stroke_L", "stroke_R")
OUTPUT_SETS = {"indicators": (_indicators, shimmy.INDICATORS, NEUTRAL),
               "strokes": (_strokes, STROKES, ()),
               "all": (_all, shimmy.INDICATORS + STROKES, ())}


@eqx.filter_jit
def shimmy_state_space(params: shimmy.ShimmyParams, method: str = "integrated", *,
                       outputs: str = "indicators") -> StateSpace:
    """``(A, B, C, D)`` of the shimmy model about straight running at ``params.v``, from the
    road inputs :data:`ROAD_INPUTS` to the indicators of Tables 4-5 (module docstring).

    **Arguments:**

    - `params`: :class:`memjax.models.shimmy.ShimmyParams` (may carry traced leaves).
    - `method`: ``"integrated"`` or ``"classical"``: the same linear system (the methods
      differ by ``½ Ḃ ẋ``, which has no linear part at rest).
    - `outputs`: ``"indicators"`` (the nine of Tables 4-5; 18 states, the node positions
      removed), ``"strokes"`` (the mem-inerter strokes of eq 70; all 20 states) or ``"all"``
      (both; 20 states: for finite horizons only, as the node positions are marginal).

    **Returns:**

    A :class:`StateSpace` with 4 inputs.
    """
    if outputs not in OUTPUT_SETS:
        raise ValueError(f"outputs must be one of {sorted(OUTPUT_SETS)} (got {outputs!r})")
    fn, names, drop = OUTPUT_SETS[outputs]
    system = shimmy.system_for(method)
    zero = jnp.zeros(2, jnp.result_type(params.v, float))
    args = (params, RoadInput(q=zero, rate=zero, speed=params.v))
    return state_space(system, args, inject=_inject, input_names=ROAD_INPUTS,
                       outputs=functools.partial(fn, system=system), output_names=names,
                       drop=drop)


def shimmy_road_state_space(params: shimmy.ShimmyParams, road_class="B", *, gq=None,
                            method: str = "integrated",
                            outputs: str = "indicators") -> StateSpace:
    """:func:`shimmy_state_space` driven through the road filter of eq 80
    (:func:`~memjax.paper.spectral.road_filter_for`): unit white noise in, `outputs` out."""
    return series(shimmy_state_space(params, method, outputs=outputs),
                  road_filter_for(params, road_class, gq))


def shimmy_initial_state(params: shimmy.ShimmyParams, ss: StateSpace):
    """The time-domain runs' initial state (``params.initial_coordinates()``: the initial
    shimmy angles) in the states of `ss` (road filter at rest)."""
    x0, v0, aux0 = params.initial_coordinates()
    z = jnp.concatenate([x0, v0, aux0])
    if ss.state_names[6] != "z_s1":  # the node positions were removed
        z = jnp.delete(z, np.asarray(NEUTRAL))
    return jnp.concatenate([z, jnp.zeros(ss.n_states - z.shape[0], z.dtype)])


def shimmy_rms(params: shimmy.ShimmyParams, road_class="B", *, gq=None, horizon=None,
               initial: bool = True, method: str = "integrated"):
    """Exact RMS of the nine indicators on the random road of eq 80.

    **Arguments:**

    - `params`: the operating point (speed ``v``, load ``m_b``, ``c_p``, ...).
    - `road_class`, `gq`: the road (ISO class, or ``G_q(n0)`` [m³]).
    - `horizon`: ``None`` for the stationary response; a time ``T`` [s] for the time-averaged
      mean square over ``[0, T]`` from the time-domain runs' start (what their RMS over a run
      of length ``T`` estimates).
    - `initial`: with a horizon, start from ``params.initial_coordinates()`` (the initial
      shimmy of the time-domain runs) rather than from rest.
    - `method`: ``"integrated"`` or ``"classical"`` (the same result).

    **Returns:**

    A :class:`~memjax.studies.spectral.Covariance`; its ``rms_dict()`` maps indicators to RMS.
    Stationary: status ``UNSTABLE`` and NaN values above the critical speed.
    """
    ss = shimmy_road_state_space(params, road_class, gq=gq, method=method)
    if horizon is None:
        return stationary_covariance(ss)
    z0 = shimmy_initial_state(params, ss) if initial else None
    return horizon_covariance(ss, 1.0, horizon, initial_state=z0)


def stroke_rms(params: shimmy.ShimmyParams, road_class="B", *, gq=None, horizon=10.0):
    """RMS of the two mem-inerter strokes (eq 70) at the time `horizon` [s] after a start at
    rest: ``(left, right)`` [m]. The linear strokes have no stationary value (their damper
    nodes have no restoring force), so only a horizon is meaningful."""
    ss = shimmy_road_state_space(params, road_class, gq=gq, outputs="strokes")
    return horizon_covariance(ss, 1.0, horizon, average=False).rms
