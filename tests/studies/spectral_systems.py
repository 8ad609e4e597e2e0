"""Small linear memjax systems of the spectral tests, each with a hand-derived state space."""

import jax.numpy as jnp
import numpy as np

import memjax
from memjax.paper import spectral as shimmy_spectral
from memjax.studies import spectral

#: The single-DOF oscillator: mass [kg], spring [N/m], damper [N·s/m].
SDOF = dict(m=2.0, k=800.0, c=6.0)
#: The quarter car: body and wheel mass [kg], suspension spring [N/m] and damper [N·s/m],
#: inerter [kg] (constant inertance), tire spring [N/m].
QUARTER = dict(m_b=300.0, m_w=40.0, k_s=2.0e4, c=1500.0, b=20.0, k_t=2.0e5)


def sdof_system() -> memjax.IntegratedLagrangian:
    """``m ẍ + c ẋ + k x = F`` by the integrated method (eqs 43, 48), ``F = args["F"]``."""

    def lbar(t, zeta, zeta_dot, a):
        return 0.5 * a["m"] * zeta_dot[0] ** 2 - 0.5 * a["k"] * zeta[0] ** 2

    def dbar(t, zeta, zeta_dot, a):
        return 0.5 * a["c"] * zeta_dot[0] ** 2

    def forces(t, state, a):
        return jnp.reshape(a["F"], (1,))

    return memjax.IntegratedLagrangian(lbar, 1, dissipation=dbar, forces=forces)


def _force(args, u):
    return {**args, "F": u[0]}


def _position_velocity(t, state, args):
    return jnp.concatenate([state.x, state.v])


_SDOF_SYSTEM = sdof_system()


def sdof_state_space(params=None) -> spectral.StateSpace:
    """The oscillator from the force ``F`` to ``(x, ẋ)``."""
    a = dict(SDOF if params is None else params, F=0.0)
    return spectral.state_space(_SDOF_SYSTEM, a, inject=_force, input_names=("F",),
                                outputs=_position_velocity, output_names=("x", "v"), drop=())


def quarter_car() -> memjax.IntegratedLagrangian:
    """A quarter car ``(z_b, z_w)`` with a spring, damper and inerter between body and wheel
    and a tire spring to the road, by the integrated method; ``args = (params, road)`` with a
    road of :mod:`memjax.models.shimmy` (its left track)."""

    def lbar(t, zeta, zeta_dot, args):
        p, road = args
        rel = zeta_dot[0] - zeta_dot[1]
        kinetic = 0.5 * (p["m_b"] * zeta_dot[0] ** 2 + p["m_w"] * zeta_dot[1] ** 2
                         + p["b"] * rel**2)
        xi = road.integral(t)[0]
        return kinetic - 0.5 * (p["k_s"] * (zeta[0] - zeta[1]) ** 2
                                + p["k_t"] * (zeta[1] - xi) ** 2)

    def dbar(t, zeta, zeta_dot, args):
        return 0.5 * args[0]["c"] * (zeta_dot[0] - zeta_dot[1]) ** 2

    return memjax.IntegratedLagrangian(lbar, 2, dissipation=dbar, names=("z_b", "z_w"))


#: Outputs of the quarter car: body acceleration, suspension deflection, dynamic tire load [N].
QUARTER_OUTPUTS = ("BA", "SWS", "DTL")


def quarter_outputs(system):
    def outputs(t, state, args):
        p, road = args
        acc = system.accelerations(t, state, args)
        return jnp.stack([acc[0], state.x[0] - state.x[1],
                          -p["k_t"] * (state.x[1] - road.profile(t)[0])])

    return outputs


def quarter_state_space(speed) -> spectral.StateSpace:
    system = quarter_car()
    zero = jnp.zeros(2)
    road = shimmy_spectral.RoadInput(q=zero, rate=zero, speed=jnp.asarray(speed, float))

    def inject(args, u):
        return args[0], shimmy_spectral.RoadInput(q=u[:2], rate=u[2:], speed=args[1].speed)

    return spectral.state_space(system, (QUARTER, road), inject=inject,
                                input_names=shimmy_spectral.ROAD_INPUTS,
                                outputs=quarter_outputs(system), output_names=QUARTER_OUTPUTS,
                                drop=())


def quarter_by_hand():
    """``(A, B_q, C, D_q)`` of the quarter car in ``(z_b, z_w, ż_b, ż_w)`` from Newton's law:
    ``(m_b + b) z̈_b − b z̈_w = −k_s (z_b − z_w) − c (ż_b − ż_w)``,
    ``−b z̈_b + (m_w + b) z̈_w = k_s (z_b − z_w) + c (ż_b − ż_w) − k_t (z_w − q)``."""
    p = QUARTER
    mass = np.array([[p["m_b"] + p["b"], -p["b"]], [-p["b"], p["m_w"] + p["b"]]])
    stiff = np.array([[p["k_s"], -p["k_s"]], [-p["k_s"], p["k_s"] + p["k_t"]]])
    damp = np.array([[p["c"], -p["c"]], [-p["c"], p["c"]]])
    minv = np.linalg.inv(mass)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-minv @ stiff, -minv @ damp]])
    bq = np.concatenate([np.zeros(2), minv @ np.array([0.0, p["k_t"]])])
    c = np.array([a[2], [1.0, -1.0, 0, 0], [0, -p["k_t"], 0, 0]])
    d = np.array([bq[2], 0.0, p["k_t"]])
    return a, bq, c, d
