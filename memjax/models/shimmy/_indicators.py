"""Evaluation indicators of the shimmy model (paper Section 6.3, Tables 4-5).

Definitions (the paper names the indicators but does not define SWS and DTL; docs/paper.md §3):

- ``BA``: body vertical acceleration ``z̈_b`` [m/s²].
- ``SWS_L``, ``SWS_R``: suspension working space, the deflection of the suspension spring k4
  as it appears in eq 64, ``r z_wi − z_b ∓ L_f θ_r`` [m] (left −, right +). It is the relative
  displacement across the suspension at the body, where the spring, the mem-inerter/damper
  branch and the body meet. (With the defaults its pulse PTP, 0.0785 m, is within 1 % of
  Table 4's 0.078 m; the unscaled wheel-to-body distance ``z_wi − z_b ∓ L_f θ_r`` would give
  0.107 m.)
- ``DTL_L``, ``DTL_R``: dynamic tire load ``F_zi − F_f0 = −k_t (z_wi − q_i)`` [kN] (eqs 76-77),
  the linear tire spring force about the static load (below ``−F_f0`` the wheel is lifted).
- ``theta1``, ``theta2``: shimmy angles of the left and right wheel [rad]; ``theta3``: swing
  angle of the pitman arm [rad].
- ``BRAA``: body roll angular acceleration ``θ̈_r`` [rad/s²].

Statistics over a window ``[t_a, t_b]`` of the save times (default: the whole run; only save
times the run reached count): ``PTP = max − min`` (Table 4, "in a period": here the whole 5 s
pulse run), ``RMS = √(mean x²)`` of the signal itself, not de-meaned (Table 5; the save times
are uniform, so the mean over samples is the time mean). The relative error between the methods
is ``|classical − integrated| / |integrated|``: the integrated method is the reference.

All functions use ``jax.numpy`` only, so they work on batched solutions under ``jax.vmap`` and
inside ``jax.grad``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ...engine import Solution, masked_ptp, masked_rms
from ._model import THR, ZB, ZW1, ZW2, integrated_system, spring_deflections, strokes
from ._tire import static_front_load, vertical_loads

#: The indicators of Tables 4-5, in the tables' order.
INDICATORS = ("BA", "SWS_L", "SWS_R", "DTL_L", "DTL_R", "theta1", "theta2", "theta3", "BRAA")
#: The unit of each indicator (the tables' units: DTL in kN), in the plain-text spelling that
#: a NetCDF ``units`` attribute takes (``m/s^2``); the one place where they are written, so
#: that sweeps, the command line and the reproduction's tables agree (the tables typeset the
#: exponent as ``²``). A statistic of an indicator (PTP, RMS) has the indicator's unit.
INDICATOR_UNITS = {"BA": "m/s^2", "SWS_L": "m", "SWS_R": "m", "DTL_L": "kN", "DTL_R": "kN",
                   "theta1": "rad", "theta2": "rad", "theta3": "rad", "BRAA": "rad/s^2"}


def _road_heights(sol: Solution, road):
    return jax.vmap(road.profile)(sol.ts)


def _signals(params, x, acc, road_height):
    """The indicator signals (last axis, in the order of :data:`INDICATORS`) of coordinates
    `x` and accelerations `acc` (``(..., 9)``) over road heights `road_height`."""
    sws = spring_deflections(params, x)
    dtl = (vertical_loads(params, x[..., jnp.array([ZW1, ZW2])], road_height)
           - static_front_load(params)) / 1000.0
    return jnp.stack([acc[..., ZB], sws[..., 0], sws[..., 1], dtl[..., 0], dtl[..., 1],
                      x[..., 0], x[..., 1], x[..., 2], acc[..., THR]], axis=-1)


def indicator_signals(t, state, args, system=None):
    """The nine indicator signals of :data:`INDICATORS` at one state, as a ``(9,)`` array in
    that order: a `save_fn` for :func:`memjax.simulate` and :func:`memjax.simulate_batch`
    (with ``reduction=memjax.Extrema()`` its extremes give the PTP indicators in the loop).

    **Arguments:**

    - `t`, `state`, `args`: as a `save_fn` receives them: ``args = (params, road)``, or a
      longer tuple that starts with them (a variant of the model with arguments of its own,
      e.g. :mod:`memjax.models.fractional`).
    - `system`: the system whose accelerations give BA and BRAA (default: the integrated
      method's, :func:`~memjax.models.shimmy.integrated_system`); it receives all of `args`.
    """
    params, road = args[0], args[1]
    system = integrated_system() if system is None else system
    acc = system.accelerations(t, state, args)
    return _signals(params, state.x, acc, road.profile(t))


def time_series(sol: Solution, params, road) -> dict:
    """The indicators of :data:`INDICATORS` as time series at ``sol.ts`` (see the module
    docstring for the definitions).

    **Arguments:**

    - `sol`: a :class:`memjax.Solution` of :func:`~memjax.models.shimmy.simulate_shimmy`,
      with accelerations.
    - `params`: the :class:`~memjax.models.shimmy.ShimmyParams` of the run.
    - `road`: the road of the run.

    **Returns:**

    ``{name: (T,) array}`` (NaN outside the run's valid window).
    """
    if sol.accelerations is None:
        raise ValueError("the solution has no accelerations (simulate with accelerations=True)")
    signals = _signals(params, sol.state.x, sol.accelerations, _road_heights(sol, road))
    return {name: signals[:, i] for i, name in enumerate(INDICATORS)}


def _mask(sol: Solution, window):
    mask = sol.valid
    if window is not None:
        start, stop = window
        mask = mask & (sol.ts >= start) & (sol.ts <= stop)
    return mask


def indicator_values(sol: Solution, params, road, statistic: str = "ptp", window=None) -> dict:
    """PTP or RMS of every indicator over a window.

    **Arguments:**

    - `sol`, `params`, `road`: as for :func:`time_series`.
    - `statistic`: ``"ptp"`` (Table 4) or ``"rms"`` (Table 5).
    - `window`: ``(t_a, t_b)`` or ``None`` for the whole run.

    **Returns:**

    ``{name: scalar}``.
    """
    if statistic not in ("ptp", "rms"):
        raise ValueError(f"statistic must be 'ptp' or 'rms' (got {statistic!r})")
    stat = masked_ptp if statistic == "ptp" else masked_rms
    mask = _mask(sol, window)
    return {name: stat(s, mask) for name, s in time_series(sol, params, road).items()}


def relative_error(classical, integrated):
    """``|classical − integrated| / |integrated|`` (the "absolute value of error" of Tables 4-5,
    with the integrated method as the accurate value). Values that are not JAX arrays (Python
    or NumPy numbers) are compared in NumPy: eager ``jax.numpy`` would compile a program."""
    if not any(isinstance(a, jax.Array) for a in (classical, integrated)):
        classical, integrated = np.asarray(classical, float), np.asarray(integrated, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.abs(classical - integrated) / np.abs(integrated)
    return jnp.abs(classical - integrated) / jnp.abs(integrated)


def compare(sol_integrated: Solution, sol_classical: Solution, params, road,
            statistic: str = "ptp", window=None) -> dict:
    """Tables 4-5 for one case: ``{name: (integrated, classical, relative error)}``."""
    vi = indicator_values(sol_integrated, params, road, statistic, window)
    vc = indicator_values(sol_classical, params, road, statistic, window)
    return {name: (vi[name], vc[name], relative_error(vc[name], vi[name])) for name in vi}


def liftoff_fraction(sol: Solution, params, road, window=None):
    """Fraction of the (uniform) save times in the window at which each front tire carries no
    load, ``F_zi ≤ 0`` (eq 76): ``(left, right)`` in ``[0, 1]``."""
    fz = vertical_loads(params, sol.state.x[:, jnp.array([ZW1, ZW2])], _road_heights(sol, road))
    mask = _mask(sol, window)[:, None]
    return jnp.sum(mask & (fz <= 0.0), axis=0) / jnp.sum(mask, axis=0)


def peak_stroke(sol: Solution, params, window=None):
    """Largest mem-inerter stroke ``x_i = r z_wi − z_si`` of each side over the window [m],
    ``(left, right)``; the run stops when it reaches the upper end of the usable domain
    (``stroke_limit·w/2`` by default)."""
    x = strokes(params, sol.state.x)
    mask = _mask(sol, window)[:, None]
    return jnp.max(jnp.where(mask, x, -jnp.inf), axis=0)


def lowest_stroke(sol: Solution, params, window=None):
    """Lowest mem-inerter stroke of each side over the window [m], ``(left, right)``; the run
    stops when it reaches the lower end of the usable domain (``−stroke_limit·w/2`` by
    default, where eq 56 puts the whole channel on the piston)."""
    x = strokes(params, sol.state.x)
    mask = _mask(sol, window)[:, None]
    return jnp.min(jnp.where(mask, x, jnp.inf), axis=0)
