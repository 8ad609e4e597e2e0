"""Ride comfort over a set of operating conditions: the design objective of a mem-inerter.

Section 6 of the paper judges a mem-inerter by the indicators of Table 5 on random roads; the
body acceleration ``BA`` is the ride-comfort one. :func:`ride_objective` turns a set of
operating conditions (speeds, road classes, loads, road realisations) into the objective
``J(device)`` of :func:`memjax.studies.size_meminerter` and :func:`memjax.studies.grid_search`:
the weighted RMS body acceleration over the conditions, with the peak mem-inerter stroke
over all of them for the stroke constraint. All conditions run as one lockstep batch
(:func:`~memjax.models.shimmy.shimmy_batch`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ...elements import FluidMemInerter
from ._sweep import MEMBER_PARAMETERS, shimmy_batch


def ride_objective(
    conditions: Mapping,
    weights=None,
    **options,
) -> Callable[..., tuple[jax.Array, jax.Array]]:
    """The objective ``device -> (J, peak_stroke)`` of a mem-inerter sizing on random roads.

    ``J`` is ``Σ_k w_k · RMS(BA)_k``, the weighted RMS body acceleration [m/s²] of the runs of
    :func:`~memjax.models.shimmy.shimmy_member` at the conditions ``k`` with the candidate
    device's geometry, and ``peak_stroke`` [m] the largest |stroke| of the mem-inerters of all of
    them, ``max(peak_stroke, −lowest_stroke)`` of the runs: the sizing's stroke constraint
    ``peak_stroke < w/2 − margin`` then keeps both ends of the domain −w/2 < x < w/2.
    A design with a run that stopped (status != 0: it left the model's domain, e.g. reached
    the stroke limit) gets ``J = inf``, since a stopped run's summaries cover only its valid
    window.

    **Arguments:**

    - `conditions`: ``{name: values}``, parameters of
      :func:`~memjax.models.shimmy.shimmy_member` other than the geometry (``load`` or
      ``m_b``, ``speed``, ``road_class`` or ``gq``, ``seed``): ``(N,)`` arrays for the N
      conditions, or scalars shared by all of them.
    - `weights`: ``(N,)`` weights ``w_k`` (default ``1/N`` each).
    - `options`: keyword arguments of :func:`~memjax.models.shimmy.shimmy_batch`
      (``duration``, ``base``, ``stroke_limit``, ...).

    **Returns:**

    ``objective(device, adjoint=None)``: a JAX function of a
    :class:`~memjax.elements.FluidMemInerter`. It runs the conditions as one lockstep batch,
    which is differentiable in forward and reverse mode as it is; `adjoint` is accepted (and
    not used) so that :func:`memjax.studies.size_meminerter` may choose forward mode.
    """
    geometry = sorted(set(conditions) & set(FluidMemInerter.GEOMETRY))
    if geometry:
        raise ValueError(f"conditions may not set the geometry {geometry}: it is the design")
    unknown = sorted(set(conditions) - set(MEMBER_PARAMETERS))
    if unknown:
        raise ValueError(f"unknown conditions {unknown}; allowed: "
                         f"{[p for p in MEMBER_PARAMETERS if p not in FluidMemInerter.GEOMETRY]}")
    arrays = {k: v for k, v in conditions.items() if not isinstance(v, str)}
    sizes = {np.size(v) for v in arrays.values() if np.ndim(v) > 0}
    if len(sizes) > 1 or any(np.ndim(v) > 1 for v in arrays.values()):
        raise ValueError(f"conditions must be (N,) arrays of one length N or scalars (got "
                         f"shapes { {k: np.shape(v) for k, v in arrays.items()} })")
    n = sizes.pop() if sizes else 1
    weights = np.full(n, 1.0 / n) if weights is None else np.asarray(weights, float)
    if weights.shape != (n,):
        raise ValueError(f"weights must have shape ({n},) (one per condition; got "
                         f"{weights.shape})")
    batch = {k: (v if isinstance(v, str) else np.broadcast_to(np.asarray(v), (n,)))
             for k, v in conditions.items()}

    def objective(device: FluidMemInerter, adjoint=None):
        del adjoint
        members = {**batch, **{name: jnp.broadcast_to(getattr(device, name), (n,))
                               for name in FluidMemInerter.GEOMETRY}}
        out = shimmy_batch(members, **options)
        j = jnp.where(jnp.all(out["status"] == 0), jnp.sum(weights * out["BA"]), jnp.inf)
        return j, jnp.maximum(jnp.max(out["peak_stroke"]), -jnp.min(out["lowest_stroke"]))

    return objective
