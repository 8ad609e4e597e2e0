"""The test rig of a memory device, as an integrated Lagrangian (paper eqs 43, 46, 48, 58):
the device, a centring spring and a damper in parallel between a base and a mass.

Two variants, as on a real rig:

- displacement-driven: the base moves as u(t) (a :class:`MultiSine`); the stroke is
  x = y − u, and L̄ = T̄*(ζ̇ − u) + ½ M ζ̇² − ½ k (ζ − ∫u)², D̄ = ½ c (ζ̇ − u)² (the base's
  absement enters V̄ as the road's does in eq 64);
- force-driven: the base is fixed and a force F(t) acts on the mass (a force-level
  generalised force Q, eq 58); the stroke is x = y, L̄ = T̄*(ζ̇) + ½ M ζ̇² − ½ k ζ²,
  D̄ = ½ c ζ̇².

The measured histories are the stroke x(t) and the force the assembly (device, spring and
damper) transmits to the mass, which a load cell at the base reads: M ÿ for the
displacement-driven rig, F − M ÿ for the force-driven one (the assembly's reaction).
"""

from __future__ import annotations

import dataclasses

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ...engine import IntegratedLagrangian, simulate
from ...engine.internal import as_float_array, check_positive
from ._excitation import MultiSine

KINDS = ("displacement", "force")
#: Name of the constraint that stops a run where the device's law stops being physical.
DOMAIN_CONSTRAINT = "device stroke inside its domain"


class Rig(eqx.Module):
    """The rig's own parts (not stated by the paper; chosen so that with a device of B ≈ 20 kg
    the rig resonates near 1 Hz, inside the excitation band).

    **Arguments:**

    - `mass`: M [kg], > 0. Default 10.
    - `stiffness`: k of the centring spring [N/m], > 0. Default 1000.
    - `damping`: c of the damper [N·s/m], > 0. Default 40 (about a fifth of critical, so that
      a step in the force settles within a record).
    """

    mass: Float[Array, ""] = eqx.field(converter=as_float_array, default=10.0)
    stiffness: Float[Array, ""] = eqx.field(converter=as_float_array, default=1000.0)
    damping: Float[Array, ""] = eqx.field(converter=as_float_array, default=40.0)

    def __check_init__(self):
        for name in ("mass", "stiffness", "damping"):
            check_positive("Rig", name, getattr(self, name))


def _margin(device, stroke):
    """The device's two-sided domain margin (`domain_margin`, ``inf`` for a law that holds on
    the whole line, so that the constraint never stops the run)."""
    return device.domain_margin(stroke)


def _base_lagrangian(t, zeta, zeta_dot, args):
    device, rig, u = args
    x = zeta_dot[0] - u.value(t)
    return (device.co_energy(x) + 0.5 * rig.mass * zeta_dot[0] ** 2
            - 0.5 * rig.stiffness * (zeta[0] - u.integral(t)) ** 2)


def _base_dissipation(t, zeta, zeta_dot, args):
    _, rig, u = args
    return 0.5 * rig.damping * (zeta_dot[0] - u.value(t)) ** 2


def _force_lagrangian(t, zeta, zeta_dot, args):
    device, rig, _ = args
    return (device.co_energy(zeta_dot[0]) + 0.5 * rig.mass * zeta_dot[0] ** 2
            - 0.5 * rig.stiffness * zeta[0] ** 2)


def _force_dissipation(t, zeta, zeta_dot, args):
    _, rig, _ = args
    return 0.5 * rig.damping * zeta_dot[0] ** 2


DISPLACEMENT_RIG = IntegratedLagrangian(
    _base_lagrangian, 1, dissipation=_base_dissipation, names=("y",),
    constraints={DOMAIN_CONSTRAINT: lambda t, s, args: _margin(args[0], s.x[0] - args[2].value(t))})
FORCE_RIG = IntegratedLagrangian(
    _force_lagrangian, 1, dissipation=_force_dissipation, names=("y",),
    forces=lambda t, s, args: jnp.stack([args[2].value(t)]),
    constraints={DOMAIN_CONSTRAINT: lambda t, s, args: _margin(args[0], s.x[0])})


@dataclasses.dataclass(frozen=True)
class RigHistory:
    """Histories of one rig run at its save times (JAX arrays; NaN outside `valid`).

    **Fields:**

    - `t`: (T,) save times [s].
    - `stroke`: (T,) device stroke x [m].
    - `force`: (T,) force transmitted to the mass by the device, spring and damper [N].
    - `valid`: (T,) the run's valid window.
    - `status`: the run's status code (``memjax.Status``).
    """

    t: Array
    stroke: Array
    force: Array
    valid: Array
    status: Array

    def signals(self) -> Float[Array, "2 T"]:
        """``stack([stroke, force])``."""
        return jnp.stack([self.stroke, self.force])


def simulate_rig(device, excitation: MultiSine, *, rig: Rig | None = None,
                 kind: str = "displacement", duration: float = 4.0, samples: int = 201,
                 steps: int = 800, forward_mode: bool = False) -> RigHistory:
    """Run the rig with `device` (any mem-inerter) under `excitation` from rest at zero stroke.

    **Arguments:**

    - `device`: an ``AbstractMemInerter`` (its `domain_margin` stops the run
      where its law stops being physical).
    - `excitation`: the base displacement u(t) [m] (``kind="displacement"``) or the force on
      the mass F(t) [N] (``kind="force"``).
    - `rig`: the rig's mass, spring and damper (default :class:`Rig`).
    - `kind`: ``"displacement"`` or ``"force"``.
    - `duration`: record length [s], > 0.
    - `samples`: number of save times on [0, duration], >= 2.
    - `steps`: equal Tsit5 steps over the record (fixed steps: the fit differentiates through
      the same discretisation at every iterate).
    - `forward_mode`: differentiate the run in forward mode (``diffrax.ForwardMode``), for
      ``jax.jacfwd`` (the least-squares fits' Jacobians).

    **Returns:**

    A :class:`RigHistory`.
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {KINDS} (got {kind!r})")
    if not (isinstance(samples, int) and samples >= 2):
        raise ValueError(f"samples must be an integer >= 2 (got {samples!r})")
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an integer >= 1 (got {steps!r})")
    if not np.isfinite(duration) or duration <= 0:
        raise ValueError(f"duration must be finite and > 0 (got {duration!r})")
    rig = Rig() if rig is None else rig
    system = DISPLACEMENT_RIG if kind == "displacement" else FORCE_RIG
    x0 = excitation.value(0.0) if kind == "displacement" else jnp.zeros(())
    state0 = system.initial_state(x0=jnp.reshape(x0, (1,)), v0=[0.0])
    ts = jnp.linspace(0.0, duration, samples)
    adjoint = diffrax.ForwardMode() if forward_mode else None
    sol = simulate(system, state0, (device, rig, excitation), t1=duration, ts=ts, steps=steps,
                   adjoint=adjoint)
    y, a = sol.state.x[:, 0], sol.accelerations[:, 0]
    if kind == "displacement":
        stroke = y - _vmapped_value(excitation, ts)
        force = rig.mass * a
    else:
        stroke = y
        force = _vmapped_value(excitation, ts) - rig.mass * a
    return RigHistory(t=ts, stroke=stroke, force=force, valid=sol.valid, status=sol.status)


def _vmapped_value(excitation, ts):
    return jax.vmap(excitation.value)(ts)
