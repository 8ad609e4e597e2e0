"""A cheap sweep member: the paper's Figure 4 system (mem-inerter + mass + spring + damper).

Used by the tests and by ``benchmarks/sweep_memory.py``, and a template for a member function
of a bigger model: parameters in, a few reduced numbers out, nothing of the size of the time
horizon.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax.numpy as jnp

from .._simulate import simulate
from .._system import IntegratedLagrangian
from ..elements import FluidMemInerter

#: Default member parameters: the Table 1 device and the Figure 4 demo's mass, spring, damper
#: and initial velocity (``memjax._demo.figure4_demo``).
FIGURE4_DEFAULTS = {"D": 0.05, "d": 0.02, "r_h": 0.006, "P_h": 0.014, "w": 0.1, "rho": 760.0,
                    "mass": 10.0, "k": 1000.0, "c": 5.0, "v0": 0.12}
GEOMETRY = ("D", "d", "r_h", "P_h", "w", "rho")


def _lbar(t, zeta, zeta_dot, args):  # eq 43: T̄* of the mem-inerter, mass, spring
    device, mass, k = args["device"], args["mass"], args["k"]
    return (device.co_energy(zeta_dot[0]) + 0.5 * mass * zeta_dot[0] ** 2
            - 0.5 * k * zeta[0] ** 2)


def _dbar(t, zeta, zeta_dot, args):  # eq 48 with a linear damper
    return 0.5 * args["c"] * zeta_dot[0] ** 2


#: The Figure 4 system with its parameters in ``args`` (``{"device", "mass", "k", "c"}``), so
#: one system object (and one compiled solver) serves every parameter value.
FIGURE4 = IntegratedLagrangian(
    _lbar, 1, dissipation=_dbar,
    constraints={"mem-inerter stroke x < w/2":
                 lambda t, s, args: args["device"].stroke_margin(s.x[0])})


def masked_ptp(x, valid):
    """``max − min`` of ``x`` over the save times a run reached (``valid``)."""
    return jnp.max(jnp.where(valid, x, -jnp.inf)) - jnp.min(jnp.where(valid, x, jnp.inf))


def masked_rms(x, valid):
    """``√(mean x²)`` over the save times a run reached; NaN-safe under ``jax.grad``."""
    x = jnp.where(valid, x, 0.0)  # before squaring: a NaN must not reach the backward pass
    return jnp.sqrt(jnp.sum(x**2) / jnp.sum(valid))


def figure4_response(device: FluidMemInerter, mass, k, c, v0, adjoint=None, *,
                     t1: float = 2.0, steps: int = 400, n_save: int = 101) -> dict:
    """Free response of the Figure 4 system from ``x = 0, ẋ = v0``, reduced to scalars.

    **Arguments:**

    - `device`: the fluid mem-inerter (eqs 52-57).
    - `mass`, `k`, `c`: mass [kg], spring [N/m], damper [N·s/m].
    - `v0`: initial velocity [m/s].
    - `adjoint`: diffrax adjoint for :func:`memjax.simulate` (``diffrax.ForwardMode()`` for
      forward-mode derivatives; see :func:`memjax.sweep.value_and_gradient`).
    - `t1`, `steps`, `n_save`: horizon [s], number of fixed Tsit5 steps, number of save times.

    **Returns:**

    ``{"ptp_x", "rms_acc", "peak_stroke", "t_final", "status"}``: peak-to-peak stroke [m], RMS
    mass acceleration [m/s²], largest stroke reached [m], end time of the run [s] and the run's
    status (0 ok; the stroke constraint x < w/2 stops a run with a non-zero status). Only the
    save times the run reached count.
    """
    args = {"device": device, "mass": mass, "k": k, "c": c}
    v0 = jnp.asarray(v0, float)
    state0 = FIGURE4.initial_state(jnp.zeros(1), v0[None])
    ts = jnp.linspace(0.0, t1, n_save)
    sol = simulate(FIGURE4, state0, args, t1=t1, ts=ts, steps=steps, adjoint=adjoint)
    x, acc, valid = sol.state.x[:, 0], sol.accelerations[:, 0], sol.valid
    return {"ptp_x": masked_ptp(x, valid), "rms_acc": masked_rms(acc, valid),
            "peak_stroke": jnp.max(jnp.where(valid, x, -jnp.inf)), "t_final": sol.t_final,
            "status": sol.status}


def figure4_member(params: Mapping, adjoint=None, **kwargs) -> dict:
    """:func:`figure4_response` of a parameter dict: a sweep member (:func:`run_sweep`) and,
    with `adjoint`, a function for :func:`memjax.sweep.value_and_gradient`.

    **Arguments:**

    - `params`: any of :data:`FIGURE4_DEFAULTS` (missing ones take the default): geometry of
      the fluid mem-inerter, `mass`, `k`, `c`, `v0`.
    - `adjoint`, `**kwargs`: passed to :func:`figure4_response`.
    """
    p = {**FIGURE4_DEFAULTS, **params}
    device = FluidMemInerter(**{name: p[name] for name in GEOMETRY})
    return figure4_response(device, p["mass"], p["k"], p["c"], p["v0"], adjoint, **kwargs)
