"""The vehicle shimmy model with mem-inerters (paper Section 6.2), by both methods.

Coordinates (eq 58): ``[θ1 θ2 θ3 z_b z_w1 z_w2 z_s1 z_s2 θ_r]``: shimmy angles of the left and
right front wheel, pitman-arm angle, body bounce, wheel displacements, the two massless nodes
between each mem-inerter and its damper c4, and body roll. Auxiliary first-order states: the
slip angles ``[α1, α2]`` (eq 78). The mem-inerter of side i sits between the lever point
``r·z_wi`` (``r = l_e/(l_c − l_d)``) and the node ``z_si``: its stroke is
``x_i = r z_wi − z_si`` (eq 70; the "ζ̇1" of eq 63 is ``r ζ̇_w1``); the damper c4 connects the
node to the body, ``z_si − z_b ∓ L_f θ_r`` (eq 65); the spring k4 connects the lever point to the
body, ``r z_wi − z_b ∓ L_f θ_r`` (eq 64).

The equations of motion are not written out here: memjax derives them from the (integrated)
Lagrangian by automatic differentiation. ``args`` of the systems is ``(params, road)``.
"""

from __future__ import annotations

import functools

import diffrax
import jax.numpy as jnp
import numpy as np

from ...engine import (
    ClassicalLagrangian,
    IntegratedLagrangian,
    Solution,
    State,
    simulate,
)
from ...engine.internal import is_concrete
from ._params import ShimmyParams
from ._road import AbstractRoad, RandomRoad
from ._tire import vertical_loads

#: Names of the nine coordinates, in order.
COORDINATES = ("theta1", "theta2", "theta3", "z_b", "z_w1", "z_w2", "z_s1", "z_s2", "theta_r")
TH1, TH2, TH3, ZB, ZW1, ZW2, ZS1, ZS2, THR = range(9)
#: Names of the constraints: stop the run when a mem-inerter stroke leaves the usable part of
#: its device's domain on either side (``stroke_limit`` × ``FluidMemInerter.domain``, by
#: default −w/2 < x < w/2: eq 56), one status code per side.
STROKE_CONSTRAINTS = ("meminerter stroke left (x inside stroke_limit·domain, default |x| < w/2)",
                      "meminerter stroke right (x inside stroke_limit·domain, default |x| < w/2)")


def strokes(params: ShimmyParams, x):
    """Mem-inerter strokes ``(x_1, x_2) = (r z_w1 − z_s1, r z_w2 − z_s2)`` [m] (eq 70) of
    coordinates (or their rates, or absements) `x` of shape ``(..., 9)``."""
    r = params.lever_ratio
    return jnp.stack([r * x[..., ZW1] - x[..., ZS1], r * x[..., ZW2] - x[..., ZS2]], axis=-1)


def spring_deflections(params: ShimmyParams, x):
    """Suspension spring deflections ``r z_wi − z_b ∓ L_f θ_r`` (eq 64, left −, right +)."""
    r, lf = params.lever_ratio, params.L_f
    return jnp.stack([r * x[..., ZW1] - x[..., ZB] - lf * x[..., THR],
                      r * x[..., ZW2] - x[..., ZB] + lf * x[..., THR]], axis=-1)


def damper_deflections(params: ShimmyParams, x):
    """Damper c4 deflections ``z_si − z_b ∓ L_f θ_r`` (eq 65, left −, right +)."""
    lf = params.L_f
    return jnp.stack([x[..., ZS1] - x[..., ZB] - lf * x[..., THR],
                      x[..., ZS2] - x[..., ZB] + lf * x[..., THR]], axis=-1)


def _quadratic_kinetic(p: ShimmyParams, w):
    """The inertia terms of eq 63 that are the same in both methods, at rates `w`.

    The wheel-spin ``½ J2 (u̇_i/R)²`` and forward-motion ``½ m_w u̇_i²``, ``½ m_b u̇²`` terms of
    eq 63 depend only on the constant speed, not on the configuration variables, so they add
    nothing to the equations of motion and are dropped.
    """
    return 0.5 * (p.J1 * (w[TH1] ** 2 + w[TH2] ** 2) + p.J3 * w[TH3] ** 2 + p.m_b * w[ZB] ** 2
                  + p.m_w * (w[ZW1] ** 2 + w[ZW2] ** 2) + p.roll_inertia * w[THR] ** 2)


def _potential(p: ShimmyParams, y, road_level):
    """Eq 64, with configuration `y` and road `road_level` at the same level: absements ζ and
    road integrals ξ for V̄, coordinates x and road heights q for the classical V."""
    spring = spring_deflections(p, y)
    return 0.5 * (p.k1 * (p.l_a * y[TH1] - p.l_b * y[TH3]) ** 2
                  + p.k2 * (p.l_a * y[TH2] - p.l_b * y[TH3]) ** 2
                  + p.k3 * y[TH3] ** 2
                  + p.k_t * jnp.sum((road_level - y[jnp.array([ZW1, ZW2])]) ** 2)
                  + p.k4 * jnp.sum(spring**2)
                  - p.roll_gravity * y[THR] ** 2)


def _dissipation(t, y, w, args):
    """Eq 65 at rates `w` (ζ̇ = x for D̄, ẋ for the classical Rayleigh function), plus the
    optional parallel suspension damper ``½ c_p Σ (r ẇ_wi − ẇ_b ∓ L_f ẇ_r)²`` (not in the paper;
    ``ShimmyParams.c_p``, default 0)."""
    p, _ = args
    return 0.5 * (p.c_e * (w[TH1] ** 2 + w[TH2] ** 2)
                  + p.c1 * (p.l_a * w[TH1] - p.l_b * w[TH3]) ** 2
                  + p.c2 * (p.l_a * w[TH2] - p.l_b * w[TH3]) ** 2
                  + p.c3 * w[TH3] ** 2
                  + p.c4 * jnp.sum(damper_deflections(p, w) ** 2)
                  + p.c_p * jnp.sum(spring_deflections(p, w) ** 2))


def _integrated_lagrangian(t, zeta, zeta_dot, args):
    """L̄ = T̄* − V̄ (eqs 46, 63, 64): the mem-inerters enter through their integrated
    co-energy ``T̄*(r ζ̇_wi − ζ̇_si)`` (eq 35), the road through ``ξ_i(t)`` (eq 62)."""
    p, road = args
    kinetic = _quadratic_kinetic(p, zeta_dot) + jnp.sum(
        p.meminerter.co_energy(strokes(p, zeta_dot)))
    return kinetic - _potential(p, zeta, road.integral(t))


def _classical_lagrangian(t, x, v, args):
    """L = T* − V (eqs 18, 26): the mem-inerters enter through ``½ B(x_i) ẋ_i²``."""
    p, road = args
    kinetic = _quadratic_kinetic(p, v) + jnp.sum(
        p.meminerter.classical_co_energy(strokes(p, x), strokes(p, v)))
    return kinetic - _potential(p, x, road.profile(t))


def tire_loads(t, state: State, args):
    """Vertical loads ``(F_z1, F_z2)`` [N] (eq 76) at a state."""
    p, road = args
    return vertical_loads(p, state.x[..., jnp.array([ZW1, ZW2])], road.profile(t))


def lateral_forces(t, state: State, args):
    """Lateral tire forces ``(F_Y1, F_Y2)`` [N] (eqs 74-76) at a state."""
    p, _ = args
    return p.tire.lateral_force(state.aux, tire_loads(t, state, args), p.tire_force_sign,
                                p.tire_liftoff)


def _forces(t, state: State, args):
    """Generalised forces of eq 66 at force level (eq 58).

    ``Q_θi = −F_Yi (Rγ + e)``; ``Q_zw1 = −s k_t l_d γ θ1``, ``Q_zw2 = +s k_t l_d γ θ2`` with
    ``s = params.caster_sign`` (+1: eq 66; −1: eqs 70-71). With
    ``params.reciprocal_caster_torque`` also ``Q_θ1 = −s k_t l_d γ (z_w1 − q1)``,
    ``Q_θ2 = +s k_t l_d γ (z_w2 − q2)`` (not in the paper; see :class:`ShimmyParams`).
    """
    p, road = args
    x = state.x
    fy = lateral_forces(t, state, args)
    caster = p.caster_sign * p.k_t * p.l_d * p.gamma
    q = jnp.zeros(9, x.dtype)
    q = q.at[TH1].set(-fy[0] * (p.R * p.gamma + p.e))
    q = q.at[TH2].set(-fy[1] * (p.R * p.gamma + p.e))
    q = q.at[ZW1].set(-caster * x[TH1])
    q = q.at[ZW2].set(caster * x[TH2])
    if p.reciprocal_caster_torque:
        road_q = road.profile(t)
        q = q.at[TH1].add(-caster * (x[ZW1] - road_q[0]))
        q = q.at[TH2].add(caster * (x[ZW2] - road_q[1]))
    return q


def _slip_rates(t, state: State, args):
    """Eq 78: ``α̇_i = −(v/σ)(α_i + θ_i) + (a_m/σ) θ̇_i``."""
    p, _ = args
    theta, theta_dot = state.x[jnp.array([TH1, TH2])], state.v[jnp.array([TH1, TH2])]
    return -(p.v / p.sigma) * (state.aux + theta) + (p.a_m / p.sigma) * theta_dot


def _stroke_margin(side):
    def margin(t, state: State, args):
        p, _ = args
        # min(x − s·x_lower, s·x_upper − x), s = stroke_limit: both ends of the domain,
        # shrunk about the rest state; with the default s = 1 the device's own domain.
        return p.meminerter.domain_margin(strokes(p, state.x)[side], p.stroke_limit)

    return margin


def _constraints():
    return {STROKE_CONSTRAINTS[0]: _stroke_margin(0), STROKE_CONSTRAINTS[1]: _stroke_margin(1)}


def _mass_pattern():
    pattern = np.eye(9, dtype=bool)
    for wheel, node in ((ZW1, ZS1), (ZW2, ZS2)):
        pattern[wheel, node] = pattern[node, wheel] = True
    pattern.flags.writeable = False
    return pattern


#: Where the shimmy model's mass matrix may be non-zero, by both methods: the diagonal (every
#: coordinate carries its own inertia in eq 63) and the pairs (z_wi, z_si), which each side's
#: mem-inerter couples through its stroke ``r ζ̇_wi − ζ̇_si``. It holds for every parameter
#: value; stated, not detected, so that no process traces and compiles the dense mass matrix
#: to find it (the model's tests compare it with the detected pattern).
MASS_PATTERN = _mass_pattern()


@functools.cache
def integrated_system() -> IntegratedLagrangian:
    """The shimmy model by the integrated Lagrangian method (eqs 58-66, 78).

    ``L̄ = T̄* − V̄`` of eqs 63-64, ``D̄`` of eq 65, ``Q`` of eq 66 (tire forces from the slip
    angles through the Magic Formula), slip-angle rates eq 78, and one constraint per side that
    stops the run when the stroke of that side's mem-inerter leaves the usable part of its
    domain on either side (``−stroke_limit·w/2 < x_i < stroke_limit·w/2`` for the default
    domain; with the default ``ShimmyParams.stroke_limit = 1`` the ends of eq 56: at w/2 the
    inertance B(x) = (b0/2)(w − 2x) vanishes and the node mass matrix becomes singular, below
    −w/2 the model would describe more channel than the device has).

    The same object is returned on every call, so that every run shares one compiled program;
    ``args = (params, road)``. The mass matrix's sparsity is :data:`MASS_PATTERN`
    (:meth:`memjax.IntegratedLagrangian.with_mass_pattern`), which makes the vector field
    cheaper without changing it.
    """
    return IntegratedLagrangian(
        _integrated_lagrangian, 9, dissipation=_dissipation, forces=_forces,
        aux_rate=_slip_rates, n_aux=2, constraints=_constraints(), names=COORDINATES,
    ).with_mass_pattern(MASS_PATTERN)


@functools.cache
def classical_system() -> ClassicalLagrangian:
    """The same model by the classical Lagrangian method: ``T*`` with ``½ B(x_i) ẋ_i²`` for the
    mem-inerters (eq 26), ``V`` of eq 64 with the road heights ``q_i(t)``, the Rayleigh function
    of eq 65, and the same forces, slip-angle rates and constraints as
    :func:`integrated_system`."""
    return ClassicalLagrangian(
        _classical_lagrangian, 9, dissipation=_dissipation, forces=_forces,
        aux_rate=_slip_rates, n_aux=2, constraints=_constraints(), names=COORDINATES,
    ).with_mass_pattern(MASS_PATTERN)


def system_for(method: str):
    """:func:`integrated_system` (``"integrated"``) or :func:`classical_system`
    (``"classical"``)."""
    if method == "integrated":
        return integrated_system()
    if method == "classical":
        return classical_system()
    raise ValueError(f"method must be 'integrated' or 'classical' (got {method!r})")


def initial_state(params: ShimmyParams, method: str = "integrated") -> State:
    """Initial :class:`~memjax.State` from ``params.initial_coordinates()`` (absements zero)."""
    x0, v0, aux0 = params.initial_coordinates()
    return system_for(method).initial_state(x0, v0, aux0)


#: Default number of equal solver steps per road grid interval on a :class:`RandomRoad`.
ROAD_SUBSTEPS = 2


def simulate_shimmy(
    params: ShimmyParams,
    road: AbstractRoad,
    *,
    method: str = "integrated",
    t1: float | None = None,
    ts=None,
    save_dt: float = 1e-3,
    state0: State | None = None,
    solver: diffrax.AbstractSolver | None = None,
    stepsize_controller: diffrax.AbstractStepSizeController | None = None,
    dt0=None,
    substeps: int = ROAD_SUBSTEPS,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int | None = None,
    formulation: str = "momentum",
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> Solution:
    """Simulate the shimmy model over one road with either method.

    On a :class:`~memjax.models.shimmy.RandomRoad` the default is ``Tsit5`` with equal steps of
    ``road.dt / substeps`` (``memjax.simulate(..., steps=...)``; steps never straddle a kink of
    the interpolated road, and `t1` must be a multiple of ``road.dt``); on a smooth road (the
    pulse) an adaptive ``Tsit5`` with ``rtol``/``atol``. Parameters, road and
    times are data: a second call with other values of the same shapes reuses the compiled
    program. Works under ``jax.vmap``/``jax.grad`` over `params` and `road` (then pass `t1` and
    `ts` as concrete values).

    **Arguments:**

    - `params`: :class:`~memjax.models.shimmy.ShimmyParams`.
    - `road`: a :class:`~memjax.models.shimmy.PulseRoad` or
      :class:`~memjax.models.shimmy.RandomRoad` built for ``params.v``.
    - `method`: ``"integrated"`` (the paper's method, the reference) or ``"classical"``.
    - `t1`: end time (default ``params.pulse_duration`` for a pulse, the road's duration for a
      random road).
    - `ts`: save times (default ``0, save_dt, ..., t1``).
    - `state0`: initial state (default :func:`initial_state`).
    - `solver`, `stepsize_controller`, `dt0`, `rtol`, `atol`, `formulation`, `adjoint`:
      passed to :func:`memjax.simulate`.
    - `substeps`: equal steps per road grid interval (random road, unless `dt0` or
      `stepsize_controller` is given).
    - `max_steps`: step limit of an adaptive run (default 100,000).

    **Returns:**

    A :class:`memjax.Solution`; ``sol.status`` names a failed run (e.g. the mem-inerter
    stroke constraint).
    """
    system = system_for(method)
    if not isinstance(road, AbstractRoad):
        raise ValueError(f"road must be a PulseRoad or RandomRoad (got {type(road).__name__})")
    if is_concrete(road.speed, params.v) and not np.allclose(np.asarray(road.speed),
                                                             np.asarray(params.v), rtol=1e-12):
        raise ValueError(f"road.speed ({np.asarray(road.speed)}) must equal params.v "
                         f"({np.asarray(params.v)}): the road was built for another speed")
    random = isinstance(road, RandomRoad)
    if t1 is None:
        t1 = road.duration if random else float(params.pulse_duration)
    if random and is_concrete(t1) and float(t1) > road.duration * (1 + 1e-12):
        raise ValueError(f"t1 ({float(t1)}) must not exceed the road duration ({road.duration})")
    if ts is None:
        ts = jnp.linspace(0.0, t1, int(round(float(t1) / save_dt)) + 1)
    if state0 is None:
        state0 = initial_state(params, method)
    solver = diffrax.Tsit5() if solver is None else solver
    steps = None
    if random and stepsize_controller is None and dt0 is None:
        # Equal steps on a grid that contains the road grid (diffrax.StepTo through
        # `steps`): no step straddles a kink, and gradients through the fixed steps are exact.
        intervals = float(t1) / float(road.dt)
        if abs(intervals - round(intervals)) > 1e-9 * max(intervals, 1.0):
            raise ValueError(f"t1 ({float(t1)}) must be a multiple of road.dt "
                             f"({float(road.dt)}) for equal steps on the road grid")
        steps = int(round(intervals)) * int(substeps)
    sol = simulate(system, state0, (params, road), t1=t1, ts=ts, solver=solver, rtol=rtol,
                   atol=atol, dt0=dt0, max_steps=100_000 if max_steps is None else max_steps,
                   adjoint=adjoint, stepsize_controller=stepsize_controller,
                   formulation=formulation, steps=steps)
    return sol
