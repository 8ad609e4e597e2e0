"""The shimmy model as a sweep member: operating point in, Table 5 indicators out.

:func:`shimmy_batch` runs a batch of random-road cases of paper Section 6.3 (load, speed, road
class, road realisation and, optionally, the mem-inerter geometry of Section 6.1) with the
integrated method, in lockstep (:func:`memjax.simulate_batch`), and returns the RMS indicators
of Table 5, the peak mem-inerter stroke, the lift-off fractions and each run's status;
:func:`shimmy_member` is the same for one case (a batch of one). Both are plain JAX functions
of scalars, so they serve :func:`memjax.studies.run_sweep` (which takes
``shimmy_member.batched``, i.e. :func:`shimmy_batch`, for its chunks),
:func:`memjax.studies.value_and_gradient` and the objectives of
:func:`memjax.studies.size_meminerter`.

**Memory.** The run is reduced on the fly: the summaries (:class:`memjax.Mean` of the squared
indicator signals and of the lift-off flags, :class:`memjax.Extrema` of the strokes) are
folded in inside the solver's loop at every save time of the fine save grid (`save_dt`,
default 1 ms, the grid that :func:`~memjax.models.shimmy.indicator_values` uses), so a run
holds no time series: what a member needs is its state and the road itself (four arrays of
``duration / road_dt`` samples: 320 kB for 10 s at 1 ms), never a full-horizon solution; a
sweep's memory is then ``chunk_size × road``, independent of the number of members. The fine
grid keeps the RMS and peak values of the paper's definitions (a coarse save grid would change
them: a 10 ms grid under-samples the ~10 Hz wheel-hop content of DTL and misses stroke peaks).
A reverse-mode derivative stores the state at every step start (``simulate_batch``'s
``checkpoint``).

The runs take the equal steps of :func:`~memjax.models.shimmy.simulate_shimmy` on a random
road, so a member equals one ``simulate_shimmy`` call over the whole horizon reduced by
:func:`~memjax.models.shimmy.indicator_values` to rounding (``tests/studies/test_shimmy_sweep.py``
checks 1e-9 relative).
"""

from __future__ import annotations

from collections.abc import Mapping

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ...elements import FluidMemInerter
from ...engine import (
    Each,
    Extrema,
    Mean,
    simulate_batch,
    status_messages,
)
from .. import SweepMember
from ._indicators import INDICATOR_UNITS, INDICATORS, indicator_signals
from ._model import ROAD_SUBSTEPS, STROKE_CONSTRAINTS, ZW1, ZW2, integrated_system, strokes
from ._params import SPRUNG_MASS, ShimmyParams
from ._road import RandomRoad, random_road, road_class_gq
from ._tire import vertical_loads

#: The member parameters :func:`shimmy_member` understands (one of each pair at most), with
#: the geometry fields of the fluid mem-inerter (Table 1 by default).
MEMBER_PARAMETERS = ("load", "m_b", "speed", "road_class", "gq", "seed") + FluidMemInerter.GEOMETRY


def _one_of(member, a, b, default):
    if a in member and b in member:
        raise ValueError(f"give {a!r} or {b!r}, not both")
    if a in member:
        return a, member[a]
    if b in member:
        return b, member[b]
    return None, default


def _params(member: Mapping, base: ShimmyParams, also=(),
            caller="shimmy_member") -> tuple[ShimmyParams, jax.Array]:
    known = MEMBER_PARAMETERS + tuple(also)
    unknown = sorted(set(member) - set(known))
    if unknown:
        raise ValueError(f"unknown member parameters {unknown}; {caller} understands "
                         f"{list(known)}")
    which, value = _one_of(member, "load", "m_b", base.m_b)
    mass = jnp.asarray(value, float)
    if which == "load":  # the abscissa of Fig 13: 0 none, 0.5 half, 1 full load
        mass = SPRUNG_MASS["none"] + (SPRUNG_MASS["full"] - SPRUNG_MASS["none"]) * mass
    speed = jnp.asarray(member.get("speed", base.v), float)
    which, value = _one_of(member, "road_class", "gq", 1.0)  # default class B
    gq = road_class_gq(value) if which != "gq" else jnp.asarray(value, float)
    device = base.meminerter
    geometry = {name: jnp.asarray(member.get(name, getattr(device, name)), float)
                for name in FluidMemInerter.GEOMETRY}
    params = eqx.tree_at(lambda p: (p.m_b, p.v, p.meminerter), base,
                         (mass, speed, FluidMemInerter(**geometry)))
    return params, gq


def _key(seed):
    seed = jnp.asarray(seed)
    if not jnp.issubdtype(seed.dtype, jnp.integer):
        seed = seed.astype(jnp.int64 if jax.config.jax_enable_x64 else jnp.int32)
    return jax.random.key(seed)


def member_conditions(member: Mapping, base: ShimmyParams, *, duration: float,
                      road_dt: float, stroke_limit: float | None = None, also=(),
                      caller: str = "shimmy_member") -> tuple[ShimmyParams, RandomRoad]:
    """``(params, road)`` of one sweep member: its load (or ``m_b``), speed, mem-inerter
    geometry and stroke limit over `base`, and its road of eq 80 from ``jax.random.key(seed)``
    with its road class (or ``gq``). The one place where a member's conditions are read, for
    :func:`shimmy_member` and the variants of :mod:`memjax.models.fractional`; traceable in
    every parameter, the seed included.

    **Arguments:**

    - `member`: ``{name: scalar}`` with any of :data:`MEMBER_PARAMETERS` and of `also`.
    - `base`: the :class:`ShimmyParams` for everything else.
    - `duration`, `road_dt`: the road's horizon and grid [s].
    - `stroke_limit`: overrides ``base.stroke_limit`` (``None``: keep it).
    - `also`: names the caller reads itself (accepted here, not used); `caller`: its name, for
      the error on an unknown parameter.

    **Returns:**

    The member's parameters and road.
    """
    params, gq = _params(member, base, also, caller)
    if stroke_limit is not None:
        params = eqx.tree_at(lambda p: p.stroke_limit, params,
                             jnp.asarray(stroke_limit, jnp.result_type(float)))
    road = random_road(_key(member.get("seed", 0)), params=params, speed=params.v, gq=gq,
                       duration=duration, dt=road_dt)
    return params, road


#: Fraction of the usable stroke w/2 at which a sweep run stops (see :func:`shimmy_member`).
SWEEP_STROKE_LIMIT = 0.9


def _intervals(name: str, total: float, unit: float) -> int:
    n = total / unit
    if not (abs(n - round(n)) <= 1e-9 * max(n, 1.0) and round(n) >= 1):
        raise ValueError(f"{name} ({total}) must be a positive multiple of {unit}")
    return int(round(n))


def _setup(base, duration, substeps):
    """The system, the base parameters and the horizon of a sweep run, built outside any trace
    also when first called inside one (under ``jax.jit`` every array operation is staged; the
    defaults must be concrete numbers here, and the mass structure is detected eagerly)."""
    if not (isinstance(substeps, int) and substeps >= 1):
        raise ValueError(f"substeps must be an integer >= 1 (got {substeps!r})")
    with jax.ensure_compile_time_eval():
        base = ShimmyParams(stroke_limit=SWEEP_STROKE_LIMIT) if base is None else base
        duration = float(base.random_duration) if duration is None else float(duration)
        return integrated_system(), base, duration


def _member_run(system, member, base, stroke_limit, duration, road_dt):
    """``(state0, (params, road))`` of one member: its conditions (:func:`member_conditions`)
    and its initial state."""
    params, road = member_conditions(member, base, duration=duration, road_dt=road_dt,
                                     stroke_limit=stroke_limit)
    x0, v0, aux0 = params.initial_coordinates()
    return system.initial_state(x0, v0, aux0), (params, road)


#: The summaries of :func:`shimmy_batch`: the means of the squared indicator signals and of
#: the lift-off flags, and the extremes of the strokes.
_SUMMARIES = Each((Mean(), Extrema()))


def _sweep_signals(t, state, args):
    """What :func:`shimmy_batch` folds in at each save time: the squared indicator signals and
    the lift-off flags ``F_zi ≤ 0`` (their means), and the strokes (their extremes)."""
    params, road = args
    fz = vertical_loads(params, state.x[jnp.array([ZW1, ZW2])], road.profile(t))
    return ((indicator_signals(t, state, args) ** 2, (fz <= 0.0).astype(state.x.dtype)),
            strokes(params, state.x))


def shimmy_batch(
    members: Mapping,
    *,
    duration: float | None = None,
    road_dt: float = 1e-3,
    save_dt: float = 1e-3,
    substeps: int = ROAD_SUBSTEPS,
    base: ShimmyParams | None = None,
    stroke_limit: float | None = None,
) -> dict:
    """:func:`shimmy_member` for a whole batch of members at once, in lockstep: the fast path
    that :func:`memjax.studies.run_sweep` takes for ``shimmy_member`` (``shimmy_member.batched``).

    One :func:`memjax.simulate_batch` over the whole horizon with the summaries folded in
    inside its loop (module docstring), so that the memory does not grow with the horizon.
    The members never mix: each member's results are those of its own run.

    **Arguments:**

    - `members`: ``{name: (B,) array}``, the parameters of :func:`shimmy_member` with a leading
      batch axis (a ``road_class`` letter, a string, applies to every member).
    - `duration`, `road_dt`, `save_dt`, `substeps`, `base`, `stroke_limit`: as for
      :func:`shimmy_member`.

    **Returns:**

    The outputs of :func:`shimmy_member`, each with a leading batch axis.
    """
    system, base, duration = _setup(base, duration, substeps)
    road_steps = _intervals("duration", duration, road_dt)
    n_save = _intervals("duration", duration, save_dt)
    fixed = {name: v for name, v in members.items() if isinstance(v, str)}
    batched = {name: v for name, v in members.items() if name not in fixed}
    if not batched:
        raise ValueError("members must give at least one parameter as a (B,) array (the "
                         "batch); use shimmy_member for a single run")
    shapes = {name: np.shape(v) for name, v in batched.items()}
    if any(len(shape) != 1 for shape in shapes.values()) or len(set(shapes.values())) != 1:
        raise ValueError(f"every member parameter must be a (B,) array of one length B (got "
                         f"shapes {shapes})")
    states, args = jax.vmap(lambda member: _member_run(
        system, {**fixed, **member}, base, stroke_limit, duration, road_dt))(
            {name: jnp.asarray(v) for name, v in batched.items()})
    # Clipped: save_dt·k can land one ulp past `duration`, which simulate_batch refuses.
    ts = np.minimum(save_dt * np.arange(n_save + 1), duration)
    sol = simulate_batch(system, states, args, t1=duration, ts=ts, steps=road_steps * substeps,
                         save_fn=_sweep_signals, reduction=_SUMMARIES)
    (mean_squares, liftoff), (high, low) = sol.saved
    out = {name: jnp.sqrt(mean_squares[:, i]) for i, name in enumerate(INDICATORS)}
    out.update(peak_stroke=jnp.max(high, axis=-1), lowest_stroke=jnp.min(low, axis=-1),
               liftoff_L=liftoff[:, 0],
               liftoff_R=liftoff[:, 1], t_final=sol.t_final, status=sol.status)
    return out


def shimmy_member(
    member: Mapping,
    adjoint: diffrax.AbstractAdjoint | None = None,
    *,
    duration: float | None = None,
    road_dt: float = 1e-3,
    save_dt: float = 1e-3,
    substeps: int = ROAD_SUBSTEPS,
    base: ShimmyParams | None = None,
    stroke_limit: float | None = None,
) -> dict:
    """One random-road run of the shimmy model (integrated method), reduced to scalars.

    The road of eq 80 is built inside the function (:func:`~memjax.models.shimmy.random_road` from
    ``jax.random.key(seed)``, with the member's speed and ``G_q``), so every parameter,
    the seed included, may be a traced (vmapped) value. The run takes equal Tsit5 steps of
    ``road_dt / substeps`` (as :func:`~memjax.models.shimmy.simulate_shimmy` does on a random road),
    which also makes it differentiable with exact derivatives of the discrete solution, in
    forward and reverse mode. It is :func:`shimmy_batch` on a batch of one: for many members,
    call :func:`shimmy_batch` (or :func:`memjax.studies.run_sweep`, which does) rather than
    ``jax.vmap`` of this function.

    **Arguments:**

    - `member`: ``{name: scalar}``, any of (missing ones take the defaults of `base`):
      ``load`` (load fraction, ``m_b = 600 + 360·load`` kg: 0, 0.5, 1 for the no, half and
      full load of Section 6.3) or ``m_b`` (sprung mass [kg]); ``speed`` [m/s];
      ``road_class`` (ISO 8608 class: its letter ``"A"`` ... ``"H"`` or its index 0 = A,
      1 = B, ...; default 1; in a sweep the index, which may be a float, ``G_q = 16e-6·4^k``;
      see :func:`~memjax.models.shimmy.road_class_gq`) or ``gq`` (``G_q(n0)`` [m³]);
      ``seed`` (integer; the same seed gives the same road; default 0); the mem-inerter
      geometry ``D, d, r_h, P_h, w, rho`` (Table 1 by default).
    - `adjoint`: accepted so that the function has the signature ``fn(params, adjoint)`` of
      :func:`memjax.studies.value_and_gradient`; not needed (the lockstep run is
      differentiable in both modes as it is), so it is not used.
    - `duration`: simulated time [s] (default ``base.random_duration``, 10 s), a multiple of
      `road_dt` and `save_dt`.
    - `road_dt`: road grid spacing [s]; `save_dt`: sampling step of the indicators [s];
      `substeps`: equal solver steps per road interval.
    - `base`: :class:`~memjax.models.shimmy.ShimmyParams` for everything else (default
      ``ShimmyParams(stroke_limit=SWEEP_STROKE_LIMIT)``).
    - `stroke_limit`: the run stops when a mem-inerter stroke leaves
      ``(−stroke_limit·w/2, stroke_limit·w/2)`` (``stroke_limit`` × the device's domain).
      ``None`` (default) takes ``base.stroke_limit``, which is :data:`SWEEP_STROKE_LIMIT` = 0.9
      for the default `base` (see below); a value given here replaces ``base.stroke_limit``.
      1.0 runs to the end of the stroke.

    **Returns:**

    ``{name: scalar}``: the RMS of each of :data:`~memjax.models.shimmy.INDICATORS` (``BA`` [m/s²],
    ``SWS_L``, ``SWS_R`` [m], ``DTL_L``, ``DTL_R`` [kN], ``theta1``, ``theta2``, ``theta3``
    [rad], ``BRAA`` [rad/s²]; definitions in :func:`memjax.models.shimmy.time_series`, samples
    ``0, save_dt, ..., duration``), ``peak_stroke`` and ``lowest_stroke`` (largest and smallest
    mem-inerter stroke of either side [m]: the domain has two ends), ``liftoff_L``,
    ``liftoff_R`` (fraction of the samples with no tire load, ``F_zi ≤ 0``), ``t_final`` (end of
    the run [s]) and ``status`` (0 ok; otherwise the first failure, e.g. the stroke constraint
    ``−w/2 < x < w/2``; then only the samples of the run's valid window count, those before the
    first one outside the model's domain).

    **Near the stroke limit.** As ``x → w/2`` the inertance ``B(x) = (b0/2)(w − 2x)`` of the
    mem-inerter in series with the damper c4 vanishes, and so does the time constant
    ``B(x)/c4`` of its node: with the default equal steps of 0.5 ms it drops below the
    explicit solver's stability limit at about ``B ≈ 0.03 B(0)``, ``x ≈ 0.485 w`` (Table 1
    device). A run integrated there amplifies rounding errors, so that a batched and an
    unbatched program no longer agree on it (docs/performance.md has the measurement). Hence
    the default ``stroke_limit = 0.9``: such a run stops, with
    the stroke status, where its integration is still resolved (``B ≥ 0.1 B(0)``, time constant
    at least 3 times the step's stability limit), and every value of the sweep is reproducible.
    """
    del adjoint
    one = {name: v if isinstance(v, str) else jnp.asarray(v)[None]
           for name, v in member.items()}
    if all(isinstance(v, str) for v in one.values()):
        one["seed"] = jnp.zeros((1,), int)  # the default seed, as the batch axis
    if any(jnp.ndim(v) != 1 for v in one.values() if not isinstance(v, str)):
        raise ValueError("member values must be scalars (use shimmy_batch for (B,) arrays)")
    out = shimmy_batch(one, duration=duration, road_dt=road_dt, save_dt=save_dt,
                       substeps=substeps, base=base, stroke_limit=stroke_limit)
    return {name: value[0] for name, value in out.items()}


#: :func:`shimmy_member` as a :class:`~memjax.models.SweepMember`: its batched form
#: (:func:`shimmy_batch`), the units of its outputs (the RMS of each indicator has the
#: indicator's unit, :data:`INDICATOR_UNITS`; ``-`` for the lift-off fractions, fractions of
#: the samples) and the message of each status code (the stroke constraints are 5 and 6).
shimmy_member = SweepMember(
    shimmy_member, batched=shimmy_batch,
    units={**INDICATOR_UNITS, "peak_stroke": "m", "lowest_stroke": "m", "liftoff_L": "-",
           "liftoff_R": "-", "t_final": "s"},
    status_messages=status_messages(STROKE_CONSTRAINTS))
