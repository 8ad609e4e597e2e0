"""The paper's Figure 4 system: a fluid mem-inerter, a mass, a spring and a damper.

One definition of the system by each method, with its parameters in ``args``
(``{"device", "mass", "k", "c"}``, see :func:`figure4_args`), so that one system object, and
one compiled solver, serves every parameter value. The integrated Lagrangian is eq 43,
``L̄ = T̄*(ζ̇) + ½ M ζ̇² − ½ k ζ²`` with ``T̄*`` the mem-inerter's integrated co-energy (eq 35),
and ``D̄ = ½ c ζ̇²`` (eq 48); the classical one is eq 26 with the co-energy ``½ B(x) ẋ²``.
"""

from __future__ import annotations

from collections.abc import Mapping

import jax
import jax.numpy as jnp
import numpy as np

from ...elements import FluidMemInerter
from ...engine import (
    ClassicalLagrangian,
    Each,
    Extrema,
    IntegratedLagrangian,
    Mean,
    masked_ptp,
    masked_rms,
    simulate,
    simulate_batch,
)
from .. import SweepMember

#: Default member parameters: the Table 1 device, and a mass, spring, damper and initial
#: velocity for which the free response stays inside the usable stroke (the paper gives
#: none for Figure 4).
FIGURE4_DEFAULTS = {"D": 0.05, "d": 0.02, "r_h": 0.006, "P_h": 0.014, "w": 0.1, "rho": 760.0,
                    "mass": 10.0, "k": 1000.0, "c": 5.0, "v0": 0.12}


def _lbar(t, zeta, zeta_dot, args):  # eq 43
    device, mass, k = args["device"], args["mass"], args["k"]
    return (device.co_energy(zeta_dot[0]) + 0.5 * mass * zeta_dot[0] ** 2
            - 0.5 * k * zeta[0] ** 2)


def _lagrangian(t, x, v, args):  # eq 26
    device, mass, k = args["device"], args["mass"], args["k"]
    return (device.classical_co_energy(x[0], v[0]) + 0.5 * mass * v[0] ** 2
            - 0.5 * k * x[0] ** 2)


def _dissipation(t, q, q_dot, args):  # eq 48 (D̄ in ζ̇) or the Rayleigh function (in ẋ)
    return 0.5 * args["c"] * q_dot[0] ** 2


#: The stroke constraint: the run stops when the stroke leaves the device's domain on either
#: side (``FluidMemInerter.domain``, −w/2 < x < w/2 by default: eq 56).
_STROKE = {"mem-inerter stroke inside its domain (-w/2 < x < w/2 by default)":
           lambda t, s, args: args["device"].domain_margin(s.x[0])}

#: The Figure 4 system by the integrated Lagrangian method (eqs 43, 48).
FIGURE4 = IntegratedLagrangian(_lbar, 1, dissipation=_dissipation, constraints=_STROKE)
#: The same system by the classical Lagrangian method (eq 26): the mem-inerter force comes out
#: as ``B ẍ + ½ Ḃ ẋ`` (eq 28) instead of ``B ẍ + Ḃ ẋ`` (eq 24).
FIGURE4_CLASSICAL = ClassicalLagrangian(_lagrangian, 1, dissipation=_dissipation,
                                        constraints=_STROKE)


def figure4_args(device: FluidMemInerter | None = None, mass=10.0, k=1000.0, c=5.0) -> dict:
    """The ``args`` of :data:`FIGURE4` and :data:`FIGURE4_CLASSICAL`: the device (default:
    Table 1 geometry), mass [kg], spring [N/m] and damper [N·s/m], as arrays (traced)."""
    device = FluidMemInerter() if device is None else device
    return {"device": device, "mass": jnp.asarray(mass, float), "k": jnp.asarray(k, float),
            "c": jnp.asarray(c, float)}


def figure4_response(device: FluidMemInerter, mass, k, c, v0, adjoint=None, *,
                     t1: float = 2.0, steps: int = 400, n_save: int = 101) -> dict:
    """Free response of the Figure 4 system from ``x = 0, ẋ = v0``, reduced to scalars.

    **Arguments:**

    - `device`: the fluid mem-inerter (eqs 52-57).
    - `mass`, `k`, `c`: mass [kg], spring [N/m], damper [N·s/m].
    - `v0`: initial velocity [m/s].
    - `adjoint`: diffrax adjoint for :func:`memjax.simulate` (``diffrax.ForwardMode()`` for
      forward-mode derivatives; see :func:`memjax.studies.value_and_gradient`).
    - `t1`, `steps`, `n_save`: horizon [s], number of fixed Tsit5 steps, number of save times.

    **Returns:**

    ``{"ptp_x", "rms_acc", "peak_stroke", "t_final", "status"}``: peak-to-peak stroke [m], RMS
    mass acceleration [m/s²], largest stroke reached [m], end time of the run [s] and the run's
    status (0 ok; the stroke constraint −w/2 < x < w/2 stops a run with a non-zero status). Only the
    save times in the run's valid window count.
    """
    args = figure4_args(device, mass, k, c)
    v0 = jnp.asarray(v0, float)
    state0 = FIGURE4.initial_state(jnp.zeros(1), v0[None])
    ts = jnp.linspace(0.0, t1, n_save)
    sol = simulate(FIGURE4, state0, args, t1=t1, ts=ts, steps=steps, adjoint=adjoint)
    x, acc, valid = sol.state.x[:, 0], sol.accelerations[:, 0], sol.valid
    return {"ptp_x": masked_ptp(x, valid), "rms_acc": masked_rms(acc, valid),
            "peak_stroke": jnp.max(jnp.where(valid, x, -jnp.inf)), "t_final": sol.t_final,
            "status": sol.status}


def figure4_member(params: Mapping, adjoint=None, **kwargs) -> dict:
    """:func:`figure4_response` of a parameter dict: a sweep member
    (:func:`memjax.studies.run_sweep`) and, with `adjoint`, a function for
    :func:`memjax.studies.value_and_gradient`.

    **Arguments:**

    - `params`: any of :data:`FIGURE4_DEFAULTS` (missing ones take the default): geometry of
      the fluid mem-inerter (``FluidMemInerter.GEOMETRY``), `mass`, `k`, `c`, `v0`.
    - `adjoint`, `**kwargs`: passed to :func:`figure4_response`.
    """
    p = {**FIGURE4_DEFAULTS, **params}
    device = FluidMemInerter(**{name: p[name] for name in FluidMemInerter.GEOMETRY})
    return figure4_response(device, p["mass"], p["k"], p["c"], p["v0"], adjoint, **kwargs)



def _member_run(params: Mapping):
    """``(state0, args)`` of one parameter dict of :func:`figure4_member`."""
    p = {**FIGURE4_DEFAULTS, **params}
    device = FluidMemInerter(**{name: p[name] for name in FluidMemInerter.GEOMETRY})
    v0 = jnp.asarray(p["v0"], float)
    return (FIGURE4.initial_state(jnp.zeros(1), v0[None]),
            figure4_args(device, p["mass"], p["k"], p["c"]))


def _signals(t, state, args):
    """The stroke (its extremes) and the squared mass acceleration (its mean) at a save time."""
    return state.x[0], FIGURE4.accelerations(t, state, args)[0] ** 2


def figure4_batch(params: Mapping, *, t1: float = 2.0, steps: int = 400,
                  n_save: int = 101) -> dict:
    """:func:`figure4_member` for a batch of parameter dicts at once, in lockstep
    (:func:`memjax.simulate_batch`, the peak-to-peak, RMS and peak folded in inside its loop
    with ``Each((Extrema(), Mean()))``): the fast path that :func:`memjax.studies.run_sweep`
    takes for ``figure4_member`` (``figure4_member.batched``). The same values as
    ``jax.vmap(figure4_member)`` to rounding.

    **Arguments:**

    - `params`: ``{name: (B,) array}``, any of :data:`FIGURE4_DEFAULTS` with a leading batch
      axis (missing ones take the default).
    - `t1`, `steps`, `n_save`: as for :func:`figure4_response`.

    **Returns:**

    The outputs of :func:`figure4_member`, each with a leading batch axis.
    """
    shapes = {name: np.shape(v) for name, v in params.items()}
    if not shapes or any(len(s) != 1 for s in shapes.values()) or len(set(shapes.values())) != 1:
        raise ValueError(f"params must be (B,) arrays of one length B (got shapes {shapes})")
    states, args = jax.vmap(_member_run)({name: jnp.asarray(v, float)
                                          for name, v in params.items()})
    sol = simulate_batch(FIGURE4, states, args, t1=t1, ts=np.linspace(0.0, t1, n_save),
                         steps=steps, save_fn=_signals,
                         reduction=Each((Extrema(), Mean())))
    (high, low), mean_square = sol.saved
    return {"ptp_x": high - low, "rms_acc": jnp.sqrt(mean_square), "peak_stroke": high,
            "t_final": sol.t_final, "status": sol.status}


#: :func:`figure4_member` as a :class:`~memjax.models.SweepMember`: its batched form
#: (:func:`figure4_batch`), the units of its outputs and the message of each status code.
figure4_member = SweepMember(
    figure4_member, batched=figure4_batch,
    units={"ptp_x": "m", "rms_acc": "m/s^2", "peak_stroke": "m", "t_final": "s"},
    status_messages=FIGURE4.status_messages)
