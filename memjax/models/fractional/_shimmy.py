"""The shimmy model of paper Section 6 with a fractional damper in place of each damper c4
(eq 65): ``f_i = c_α ᶜD^α d_i`` on the deflection ``d_i = z_si − z_b ∓ L_f θ_r`` (eq 15 with
t_A = 0), built from the public pieces of :mod:`memjax.models.shimmy`.

The integer-order model's L̄, the rest of its D̄ (c4 set to zero), its forces, slip-angle
rates and stroke constraints are reused unchanged; the fractional dampers add their
causal left-Caputo forces to Q (eq 58) and ``2 · damper.n_states`` kernel states to the slip
angles. ``args = (params, road, damper)``, where ``damper`` is one
:class:`~memjax.elements.FractionalMemDamper` used on both sides.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import memjax
from memjax import elements
from memjax.models import SweepMember, shimmy

_ZB, _ZS1, _ZS2, _THR = (shimmy.COORDINATES.index(n) for n in ("z_b", "z_s1", "z_s2", "theta_r"))
#: Slip angles of the integer-order model come first among the auxiliary states.
_N_SLIP = 2


def c4_deflections(params, x):
    """Deflections ``z_si − z_b ∓ L_f θ_r`` (left −, right +) of the two dampers c4 (eq 65) of
    coordinates (or their rates) `x`, shape ``(..., 9)`` -> ``(..., 2)``."""
    lf = params.L_f
    return jnp.stack([x[..., _ZS1] - x[..., _ZB] - lf * x[..., _THR],
                      x[..., _ZS2] - x[..., _ZB] + lf * x[..., _THR]], axis=-1)


def _layout(n_states):
    """The auxiliary states: the integer-order model's slip angles first, then the kernel
    states of the left and right damper."""
    return memjax.AuxLayout(slip=_N_SLIP, c4=(2, n_states))


def _split(layout, state, args):
    params, road, _ = args
    aux = layout.split(state.aux)
    # The integer-order model's functions see its own state (slip angles only) and its own
    # args, with c4 = 0 so that its D̄ no longer contains the dampers the fractional ones replace.
    base_state = memjax.State(x=state.x, v=state.v, aux=aux["slip"], zeta=state.zeta)
    base_args = (eqx.tree_at(lambda p: p.c4, params, jnp.zeros_like(params.c4)), road)
    return base_state, base_args, aux["c4"]


def _model(n_states):
    base = shimmy.integrated_system()
    layout = _layout(n_states)

    def lagrangian(t, zeta, zeta_dot, args):
        params, road, _ = args
        return base.lagrangian(t, zeta, zeta_dot, (params, road))

    def dissipation(t, zeta, zeta_dot, args):
        params, road, _ = args
        no_c4 = eqx.tree_at(lambda p: p.c4, params, jnp.zeros_like(params.c4))
        return base.dissipation(t, zeta, zeta_dot, (no_c4, road))

    def forces(t, state, args):
        params, _, damper = args
        base_state, base_args, modes = _split(layout, state, args)
        d, d_dot = c4_deflections(params, state.x), c4_deflections(params, state.v)
        f = damper.force(modes, d, d_dot)
        # Q = −(∂d/∂x)ᵀ f: the deflections are linear in the coordinates.
        _, transpose = jax.vjp(lambda x: c4_deflections(params, x), state.x)
        return base.forces(t, base_state, base_args) - transpose(f)[0]

    def aux_rate(t, state, args):
        params, _, damper = args
        base_state, base_args, modes = _split(layout, state, args)
        rates = damper.state_rates(modes, c4_deflections(params, state.x))
        return layout.join(slip=base.aux_rate(t, base_state, base_args), c4=rates)

    def constraint(g):
        def margin(t, state, args):
            base_state, base_args, _ = _split(layout, state, args)
            return g(t, base_state, base_args)

        return margin

    return memjax.IntegratedLagrangian(
        lagrangian, base.n_dof, dissipation=dissipation, forces=forces,
        aux_rate=aux_rate, n_aux=layout.size,
        constraints={name: constraint(g) for name, g in base.constraints},
        names=base.names, mass_structure=base.mass_structure)


@functools.cache
def shimmy_fractional_system(n_states: int) -> memjax.IntegratedLagrangian:
    """The shimmy model with fractional dampers c4 of `n_states` kernel states each
    (``damper.n_states``). The mass matrix is that of the integer-order model (damping does not
    enter it), so its detected sparsity structure is reused. One object per `n_states`."""
    return _model(n_states)


def shimmy_fractional_initial_state(params, damper) -> memjax.State:
    """Initial state: ``params.initial_coordinates()``, zero absements, zero kernel states
    (the dampers' history starts at t = 0; their deflections are zero there)."""
    x0, v0, aux0 = params.initial_coordinates()
    system = shimmy_fractional_system(damper.n_states)
    return system.initial_state(x0, v0, _layout(damper.n_states).join(
        slip=jnp.asarray(aux0, float), c4=damper.initial_states((2,))))


_OWN = ("alpha", "c")
#: Member parameters of :func:`shimmy_fractional_member`: the order and coefficient of the
#: dampers, and the conditions of :func:`memjax.models.shimmy.member_conditions`.
PARAMETERS = _OWN + shimmy.MEMBER_PARAMETERS


def fractional_damper(alpha, c, *, max_rate: float, min_rate: float = 1e-3,
                      spacing: float = 0.5) -> elements.FractionalMemDamper:
    """The linear fractional damper ``f = c ᶜD^α d`` used for c4 (c in N·s^α/m)."""
    return elements.FractionalMemDamper(elements.LinearDamper(c), alpha, min_rate=min_rate,
                                        max_rate=max_rate, spacing=spacing)


def _grid(duration, road_dt, save_dt, substeps, min_rate, max_rate, spacing):
    """``(system, ts, n_steps, max_rate)`` shared by every member: the system (its number of
    kernel states follows from the rate grid, not from α), the save times, the number of
    equal steps and the dampers' largest rate."""
    n_steps = int(round(duration / road_dt)) * int(substeps)
    max_rate = 2.0 * n_steps / duration if max_rate is None else max_rate
    n_states = fractional_damper(0.5, 1.0, max_rate=max_rate, min_rate=min_rate,
                                 spacing=spacing).n_states
    # Clipped: save_dt·k can land one ulp past `duration`, which simulate refuses.
    ts = np.minimum(save_dt * np.arange(int(round(duration / save_dt)) + 1), duration)
    return shimmy_fractional_system(n_states), ts, n_steps, max_rate


def _run(member, base, duration, road_dt, stroke_limit, min_rate, max_rate, spacing):
    """``(state0, args)`` of one member of :func:`shimmy_fractional_member`: its parameters
    over `base`, its road (eq 80) from ``jax.random.key(seed)`` and its dampers."""
    # Half load unless the member says otherwise (the integer-order member's default is base.m_b).
    defaults = {} if ("load" in member or "m_b" in member) else {"load": 0.5}
    params, road = shimmy.member_conditions(
        {**defaults, **member}, base, duration=duration, road_dt=road_dt,
        stroke_limit=stroke_limit, also=_OWN, caller="shimmy_fractional_member")
    damper = fractional_damper(member.get("alpha", 0.5), member.get("c", base.c4),
                               max_rate=max_rate, min_rate=min_rate, spacing=spacing)
    return shimmy_fractional_initial_state(params, damper), (params, road, damper)


def _base(base):
    with jax.ensure_compile_time_eval():  # concrete defaults also when called under jax.jit
        return shimmy.ShimmyParams() if base is None else base


def shimmy_fractional_member(
    member: Mapping,
    adjoint: diffrax.AbstractAdjoint | None = None,
    *,
    duration: float = 1.0,
    road_dt: float = 1e-3,
    save_dt: float = 1e-3,
    substeps: int = 2,
    base: shimmy.ShimmyParams | None = None,
    stroke_limit: float = shimmy.SWEEP_STROKE_LIMIT,
    min_rate: float = 1e-3,
    max_rate: float | None = None,
    spacing: float = 0.5,
) -> dict:
    """One random-road run (eq 80) of the shimmy model with fractional dampers c4, reduced to the
    RMS of the Table 5 indicators: a sweep member for :func:`memjax.studies.run_sweep` with α as
    a swept parameter (which runs its chunks through :func:`shimmy_fractional_batch`,
    ``shimmy_fractional_member.batched``), and (with `adjoint`) a function for
    :func:`memjax.studies.gradient`.

    One :func:`memjax.simulate` call over the whole `duration` with equal Tsit5 steps of
    ``road_dt/substeps`` (memory O(duration/save_dt); the batched form folds the indicators
    in inside its loop instead).

    **Arguments:**

    - `member`: ``{name: scalar}``, any of ``alpha`` (order, default 0.5), ``c`` (c_α
      [N·s^α/m], default ``base.c4``) and the conditions that
      :func:`memjax.models.shimmy.member_conditions` reads for every shimmy member: ``load``
      (0 no, 1 full load; default 0.5 here) or ``m_b``, ``speed`` [m/s] (default ``base.v``),
      ``road_class`` (ISO 8608 index, 1 = B, default 1, or its letter) or ``gq``, ``seed``
      (default 0), the mem-inerter geometry.
    - `adjoint`: diffrax adjoint for :func:`memjax.simulate`.
    - `duration`, `road_dt`, `save_dt`, `substeps`: horizon, road grid, indicator sampling [s],
      equal solver steps per road interval.
    - `base`: :class:`~memjax.models.shimmy.ShimmyParams` for everything else.
    - `stroke_limit`: stop when a mem-inerter stroke leaves ``stroke_limit`` × its domain
      (``|x| < stroke_limit·w/2`` by default).
    - `min_rate`, `max_rate`, `spacing`: the dampers' rate grid (default `max_rate`: two over
      the step, the largest rate the explicit steps integrate stably with margin).

    **Returns:**

    ``{name: RMS}`` for each of :data:`memjax.models.shimmy.INDICATORS`, plus ``t_final`` and
    ``status`` (0 ok).
    """
    system, ts, n_steps, max_rate = _grid(duration, road_dt, save_dt, substeps, min_rate,
                                          max_rate, spacing)
    state0, args = _run(member, _base(base), duration, road_dt, stroke_limit, min_rate,
                        max_rate, spacing)
    params, road, _ = args
    sol = memjax.simulate(system, state0, args, t1=duration, ts=jnp.asarray(ts),
                          steps=n_steps, adjoint=adjoint)
    series = shimmy.time_series(sol, params, road)
    out = {name: memjax.masked_rms(series[name], sol.valid) for name in shimmy.INDICATORS}
    out.update(t_final=sol.t_final, status=sol.status)
    return out


def shimmy_fractional_batch(
    members: Mapping,
    *,
    duration: float = 1.0,
    road_dt: float = 1e-3,
    save_dt: float = 1e-3,
    substeps: int = 2,
    base: shimmy.ShimmyParams | None = None,
    stroke_limit: float = shimmy.SWEEP_STROKE_LIMIT,
    min_rate: float = 1e-3,
    max_rate: float | None = None,
    spacing: float = 0.5,
) -> dict:
    """:func:`shimmy_fractional_member` for a batch of members at once, in lockstep
    (:func:`memjax.simulate_batch`), with the mean squares of the indicator signals folded in
    inside the loop (:class:`memjax.Mean`): the fast path of
    :func:`memjax.studies.run_sweep`. The same runs and values as ``jax.vmap`` of the member
    to rounding.

    **Arguments:**

    - `members`: ``{name: (B,) array}``, the parameters of :func:`shimmy_fractional_member`
      with a leading batch axis.
    - the others: as for :func:`shimmy_fractional_member`.

    **Returns:**

    The outputs of :func:`shimmy_fractional_member`, each with a leading batch axis.
    """
    system, ts, n_steps, max_rate = _grid(duration, road_dt, save_dt, substeps, min_rate,
                                          max_rate, spacing)
    base = _base(base)
    state0, args = jax.vmap(lambda m: _run(m, base, duration, road_dt, stroke_limit, min_rate,
                                           max_rate, spacing))(
        {name: jnp.asarray(v) for name, v in members.items()})

    def squares(t, state, args):
        return shimmy.indicator_signals(t, state, args, system) ** 2

    sol = memjax.simulate_batch(system, state0, args, t1=duration, ts=ts, steps=n_steps,
                                save_fn=squares, reduction=memjax.Mean())
    out = {name: jnp.sqrt(sol.saved[:, i]) for i, name in enumerate(shimmy.INDICATORS)}
    out.update(t_final=sol.t_final, status=sol.status)
    return out


def shimmy_alpha_sensitivity(member: Mapping, **kwargs) -> dict:
    """``d(RMS indicator)/dα`` of :func:`shimmy_fractional_member` for every indicator, from one
    forward-mode pass (``jax.jvp`` with ``diffrax.ForwardMode()``); exact derivatives of the
    fixed-step discrete solution.

    **Arguments:**

    - `member`: as :func:`shimmy_fractional_member` (``alpha`` default 0.5).
    - `kwargs`: passed to :func:`shimmy_fractional_member`.

    **Returns:**

    ``{name: (value, d value/dα)}`` for each of :data:`memjax.models.shimmy.INDICATORS`.
    """
    rest = {k: v for k, v in member.items() if k != "alpha"}
    alpha = jnp.asarray(member.get("alpha", 0.5), float)

    def indicators(a):
        out = shimmy_fractional_member({**rest, "alpha": a}, diffrax.ForwardMode(), **kwargs)
        return {name: out[name] for name in shimmy.INDICATORS}

    values, tangents = jax.jvp(indicators, (alpha,), (jnp.ones_like(alpha),))
    return {name: (values[name], tangents[name]) for name in values}


#: :func:`shimmy_fractional_member` as a :class:`~memjax.models.SweepMember`: its batched form
#: (:func:`shimmy_fractional_batch`), the units of its outputs and its status legend (the
#: stroke constraints of the integer-order model, reused unchanged).
shimmy_fractional_member = SweepMember(
    shimmy_fractional_member, batched=shimmy_fractional_batch,
    units={name: unit for name, unit in shimmy.shimmy_member.units.items()
           if name in (*shimmy.INDICATORS, "t_final")},
    status_messages=shimmy.shimmy_member.status_messages)
