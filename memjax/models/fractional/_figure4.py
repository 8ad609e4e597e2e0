"""The paper's Figure 4 system (mem-inerter, mass, spring) with a fractional mem-damper in place
of its linear damper: ``f = C_M(y) ᶜD^α x`` (eq 15), α swept like any other parameter."""

from __future__ import annotations

import functools
from collections.abc import Mapping

import jax.numpy as jnp

import memjax
from memjax import elements
from memjax.models import examples

#: Default member parameters: those of :data:`memjax.models.examples.FIGURE4_DEFAULTS`, with
#: the damper coefficient ``c`` read as ``c_α`` [N·s^α/m], and the order α.
FIGURE4_FRACTIONAL_DEFAULTS = {**examples.FIGURE4_DEFAULTS, "alpha": 0.5}
GEOMETRY = ("D", "d", "r_h", "P_h", "w", "rho")


def _forces(t, state, args):
    # The damper sits between the mass and the ground: its deflection is the coordinate x.
    damper = args["damper"]
    return -damper.force(state.aux, state.x[0], state.v[0])[None]


def _state_rates(t, state, args):
    return args["damper"].state_rates(state.aux, state.x[0])


@functools.cache
def figure4_fractional_system(n_states: int) -> memjax.IntegratedLagrangian:
    """The Figure 4 system with a :class:`~memjax.elements.FractionalMemDamper` of `n_states`
    auxiliary states (``damper.n_states``): L̄ of eq 43 (the same function as
    :data:`memjax.models.examples.FIGURE4`), no D̄, the damper's causal left-Caputo force as
    generalised force Q (eq 58), its kernel states as auxiliary states, the stroke constraint
    of the mem-inerter's domain on both sides (−w/2 < x < w/2 by default). The linear
    fractional damper's law holds everywhere (its domain is unbounded), so it adds none.
    ``args = {"device", "mass", "k", "damper"}``; one object (and one compiled program) per
    `n_states`.
    """
    base = examples.FIGURE4
    return memjax.IntegratedLagrangian(base.lagrangian, 1, forces=_forces,
                                       aux_rate=_state_rates, n_aux=n_states,
                                       constraints=dict(base.constraints))


def figure4_fractional_response(device, mass, k, damper, v0, adjoint=None, *, t1: float = 2.0,
                                steps: int = 400, n_save: int = 101, solution: bool = False):
    """Free response of the fractional Figure 4 system from ``x = 0, ẋ = v0``.

    **Arguments:**

    - `device`: the fluid mem-inerter (eqs 52-57); `mass` [kg]; `k` [N/m].
    - `damper`: a :class:`~memjax.elements.FractionalMemDamper` (its kernel's ``max_rate``
      must be below about ``2 steps/t1`` for the explicit fixed steps).
    - `v0`: initial velocity [m/s]; `adjoint`: diffrax adjoint for :func:`memjax.simulate`.
    - `t1`, `steps`, `n_save`: horizon [s], fixed Tsit5 steps, save times.
    - `solution`: also return the :class:`memjax.Solution` under ``"solution"``.

    **Returns:**

    ``{"ptp_x", "rms_acc", "peak_stroke", "t_final", "status"}`` as
    :func:`memjax.models.examples.figure4_response`.
    """
    system = figure4_fractional_system(damper.n_states)
    args = {"device": device, "mass": mass, "k": k, "damper": damper}
    v0 = jnp.asarray(v0, float)
    state0 = system.initial_state(jnp.zeros(1), v0[None], damper.initial_states())
    ts = jnp.linspace(0.0, t1, n_save)
    sol = memjax.simulate(system, state0, args, t1=t1, ts=ts, steps=steps, adjoint=adjoint)
    x, acc, valid = sol.state.x[:, 0], sol.accelerations[:, 0], sol.valid
    out = {"ptp_x": memjax.masked_ptp(x, valid), "rms_acc": memjax.masked_rms(acc, valid),
           "peak_stroke": jnp.max(jnp.where(valid, x, -jnp.inf)), "t_final": sol.t_final,
           "status": sol.status}
    if solution:
        out["solution"] = sol
    return out


def figure4_fractional_member(params: Mapping, adjoint=None, *, t1: float = 2.0,
                              steps: int = 400, n_save: int = 101, min_rate: float = 1e-3,
                              max_rate: float | None = None, spacing: float = 0.5) -> dict:
    """:func:`figure4_fractional_response` of a parameter dict: a sweep member for
    :func:`memjax.studies.run_sweep` (α in a :class:`memjax.studies.Grid`) and, with `adjoint`, a
    function for :func:`memjax.studies.value_and_gradient`.

    **Arguments:**

    - `params`: any of :data:`FIGURE4_FRACTIONAL_DEFAULTS`: the mem-inerter geometry, `mass`,
      `k`, `c` (c_α of the linear fractional damper), `alpha`, `v0`.
    - `adjoint`, `t1`, `steps`, `n_save`: as :func:`figure4_fractional_response`.
    - `min_rate`, `max_rate`, `spacing`: the damper's rate grid (default `max_rate`:
      ``2 steps/t1``, the largest rate the fixed explicit steps integrate stably with margin).
    """
    p = {**FIGURE4_FRACTIONAL_DEFAULTS, **params}
    device = elements.FluidMemInerter(**{name: p[name] for name in GEOMETRY})
    max_rate = 2.0 * steps / t1 if max_rate is None else max_rate
    damper = elements.FractionalMemDamper(elements.LinearDamper(p["c"]), p["alpha"],
                                          min_rate=min_rate, max_rate=max_rate, spacing=spacing)
    return figure4_fractional_response(device, p["mass"], p["k"], damper, p["v0"], adjoint,
                                       t1=t1, steps=steps, n_save=n_save)
