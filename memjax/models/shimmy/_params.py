"""Parameters of the vehicle shimmy model with mem-inerters (paper Section 6, Tables 1-3).

Every value the paper prints is a field with that default; every value it does not print, and
every choice between readings of a misprinted equation, is a field too, with its default and the
reason in the docstring below (docs/paper.md §3). Nothing is a hidden constant.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from ...elements import FluidMemInerter
from ...engine.internal import (
    as_float_array,
    check_finite,
    check_in_range,
    check_nonnegative,
    check_positive,
    is_concrete,
)
from ._tire import TIRE_LIFTOFF, MagicFormula

#: Sprung masses of the three load cases of Section 6.3 [kg] (m_2N, m_2H, m_2F).
SPRUNG_MASS = {"none": 600.0, "half": 780.0, "full": 960.0}

#: Load fraction of each load case (the abscissa of Fig 13): 0, 0.5, 1.
LOAD_FRACTION = {"none": 0.0, "half": 0.5, "full": 1.0}

_POSITIVE = ("J1", "J2", "J3", "J_br", "m_w", "m_b", "a", "b", "L_f", "k1", "k2", "k3", "k4",
             "k_t", "c1", "c2", "c3", "c4", "c_e", "R", "l_a", "l_b", "l_c", "l_e", "l_g", "e",
             "sigma", "a_m", "v", "g", "pulse_amplitude", "pulse_length", "n0", "n00",
             "pulse_duration", "random_duration")
_FINITE = ("gamma", "l_d", "theta1_0", "theta2_0", "theta3_0")

#: Lengths of the suspension and steering geometry and of the tire contact [m].
_LENGTHS = ("a", "b", "L_f", "R", "l_a", "l_b", "l_c", "l_e", "l_g", "e", "sigma", "a_m")
_SMALL_ANGLE = ("the linkage of eqs 63-66 is written for small angles, with no sin or cos; "
                "a value in degrees is caught")
#: The physical inputs with a bounded range: name -> (low, high, unit, low open, reason). The
#: class docstring ("Ranges") states the same bounds and reasons.
RANGES = {
    "v": (0.0, 150.0, "m/s", True, "the slip-angle dynamics (eq 78) need a rolling wheel; "
          "150 m/s (540 km/h) is above any road vehicle's speed"),
    "m_b": (100.0, 3000.0, "kg", False, "the rest of the model (Table 3) is a passenger car's "
            "front axle, loaded with 600-960 kg (Section 6.3)"),
    **{name: (0.0, 10.0, "m", True, "a vehicle's dimension; a length in mm is caught")
       for name in _LENGTHS},
    "l_d": (-10.0, 10.0, "m", False, "a vehicle's dimension; a length in mm is caught"),
    "gamma": (-0.5, 0.5, "rad", False, "caster enters eqs 66-71 as a small angle; a value "
              "in degrees is caught"),
    **{name: (-0.5, 0.5, "rad", False, _SMALL_ANGLE)
       for name in ("theta1_0", "theta2_0", "theta3_0")},
    "pulse_amplitude": (0.0, 0.5, "m", True, "the linear tire spring k_t of eq 64 holds for "
                        "road heights small against the wheel radius R = 0.4 m"),
    **{name: (0.0, 600.0, "s", True, "the states saved on the 1 ms grid of a run grow with "
              "the duration (29 float64 per ms); the paper's runs are 5 s and 10 s")
       for name in ("pulse_duration", "random_duration")},
}


class ShimmyParams(eqx.Module):
    """All parameters of the shimmy model (paper Section 6): one differentiable pytree.

    Array fields are leaves (``jax.grad``/``jax.vmap`` pass through them); the few modelling
    switches are static fields (changing one recompiles, as it changes the equations).

    **Table 3** (SI units; the table's kN/m are converted to N/m):
    `J1` = 8 kg·m² (wheel about its diameter), `J2` = 6 kg·m² (wheel spin; it multiplies the
    spin term of eq 63, which is constant in the configuration variables and drops out, so
    `J2` has no effect: kept for completeness), `J3` = 3 kg·m² (pitman arm), `m_w` = 45 kg,
    `a` = 1.22 m, `b` = 1.473 m, `L_f` = 0.37 m, `k1` = `k2` = 2.24e6 N/m (tie rods),
    `k3` = 6e4 N·m/rad (pitman arm; printed in kN/m, it multiplies an angle in eq 69),
    `k4` = 2.2e4 N/m, `k_t` = 1.92e5 N/m, `c1` = `c2` = 630 N·s/m, `c3` = 100 N·m·s/rad,
    `c4` = 4500 N·s/m, `c_e` = 44 N·m·s/rad, `gamma` = 0.06 rad (caster), `R` = 0.4 m,
    `l_a` = 0.125 m, `l_b` = 0.1 m, `l_c` = 0.612 m, `l_d` = 0.2 m, `l_e` = 0.14 m,
    `l_g` = 0.55 m, `e` = 0.07 m (pneumatic trail).

    **Table 1 / Table 2 / Section 6.2**: `meminerter` (the fluid device of Table 1),
    `tire` (Magic Formula, Table 2), `sigma` = 0.65 m (relaxation length), `a_m` = 0.2 m
    (half contact length), both from the text after eq 78.

    **Section 6.3**: `m_b` sprung mass, 600 / 780 / 960 kg for no / half / full load
    (:meth:`for_load`); `v` speed [m/s], 10 m/s for the pulse (eq 79); `pulse_amplitude`
    A = 0.08 m; `pulse_duration` = 5 s, the "t = 5 s" printed after eq 79, read as the length of
    the pulse simulation and of the PTP window.

    **Not stated by the paper** (defaults and reasons):

    - `J_br` = 250 kg·m², roll inertia of the sprung mass about its roll axis. With the
      500-1000 kg front share of a passenger car this is a radius of gyration of 0.5-0.65 m,
      the usual range (0.35-0.45 × track); it is also the value of the linearisation in
      docs/paper.md §5 (roll at 0.4 Hz). Kept the same for all loads.
    - `pulse_length` l = 5 m (eq 79; the most common value in the literature; 2.5 m and 1 m
      are also used). The gap between the two methods depends strongly on it (docs/paper.md §4).
    - `n0` = 0.1 m⁻¹, the ISO 8608 reference spatial frequency that eq 80 omits
      (``q̇ = −2π f0 q + 2π n0 √(G_q(n0) v) w``); `n00` = 0.011 m⁻¹, lower cut-off spatial
      frequency, ``f0 = n00 v`` (eq 80's "cut-off frequency"). `G_q(n0)` comes from the ISO
      class (see :func:`~memjax.models.shimmy.random_road`).
    - `independent_tracks` = True: left and right wheels run on independent realisations of
      the same road class (Table 5 has different left and right SWS, so the paper's tracks were
      not identical). For the pulse both wheels meet the same pulse at the same time
      (Table 4: left and right SWS agree to 0.1 %).
    - `random_duration` = 10 s, length of a random-road run and its RMS window.
    - Initial conditions `theta1_0` = `theta2_0` = 0.02 rad, `theta3_0` = 0, everything else
      (velocities, slip angles, vertical coordinates, absements) zero. Some initial shimmy is
      needed: the lateral force vanishes at α = θ = 0, and no equation drives θ from the
      vertical motion (eq 66 couples θ into z_w only), so from a zero state θ ≡ 0 for any road.
      Both wheels steered the same way is the disturbance a steering linkage transmits; the
      pitman arm starts centred so that the tie rods are strained and the shimmy mode (about
      10 Hz) is excited. 0.02 rad makes the θ PTP values of the order of Table 4's 0.05 rad.
    - `caster_sign` = +1: eq 66, ``Q_zw1 = −k_t l_d γ θ1``, ``Q_zw2 = +k_t l_d γ θ2``. Eqs 70-71
      print the opposite signs (``caster_sign = −1``). Eq 66 is chosen because it is the
      model's input, and the same substitution of eq 66 into eq 58 gives eqs 67-68 with the
      signs printed there; eqs 70-71 are the odd ones out.
    - `reciprocal_caster_torque` = False (as printed). If True, the steering moments get the
      reciprocal term of the caster coupling, ``Q_θ1 = −s k_t l_d γ (z_w1 − q1)``,
      ``Q_θ2 = +s k_t l_d γ (z_w2 − q2)`` (``s = caster_sign``), i.e. both terms derive from
      one potential ``s k_t l_d γ [θ1 (z_w1 − q1) − θ2 (z_w2 − q2)]``: the dynamic tire load
      acting at the kingpin offset. Not in the paper; it is the only way the road can drive θ,
      which Table 5 (θ RMS ∝ road roughness) suggests the paper's computation had.
    - `roll_gravity_as_printed` = False: eq 73 prints ``− m_b l_g θ_r``, the potential eq 64
      ``− ½ m g l_g ρ_r²``; the gravity moment of the sprung mass is ``− m_b g l_g θ_r``
      (dimensionally consistent, and the same mass ``m_b`` at ``l_g`` as in the kinetic term
      ``½ m_b (l_g ρ̇_r)²`` of eq 63; the wheels do not roll with the body). True reproduces
      eq 73 as printed (no g).
    - `textbook_front_load` = False: eq 77 as printed, ``F_f0 = ½ a/(a+b) (m_b + 4 m_w) g``;
      True uses ``b/(a+b)``, the textbook front share (``a`` is COG to *front* axle).
    - `tire_force_sign` = −1: the lateral force is ``F_Y = −MF(α)`` (opposing the slip), so
      that the moment ``−F_Y (Rγ + e)`` of eq 66 aligns a steered wheel, as a pneumatic trail
      does. Eq 74 printed literally gives ``F_Y = +MF(α)`` (``tire_force_sign = +1``), with
      which the tire moment steers the wheel further (docs/paper.md §3).
    - `tire_liftoff` = ``"smooth"``: the Magic Formula is evaluated at a C² smooth positive
      part of the load (:func:`~memjax.models.shimmy.smooth_positive_part`, width
      ``tire.liftoff_width``), so a lifted wheel (``F_z ≤ 0``) has exactly no lateral force
      and the force stays differentiable. ``"clip"`` uses ``max(F_z, 0)`` (the same without
      smoothing: a kink at ``F_z = 0``); ``"none"`` evaluates eq 75 at ``F_z`` as it is, as
      printed (a negative load then gives a lateral force of reversed sign). The paper has no
      unilateral contact and says nothing about ``F_z ≤ 0`` (docs/paper.md §3).
    - `g` = 9.81 m/s².
    - `c_p` = 0 N·s/m (as printed): a conventional damper in parallel with each suspension
      branch, between the lever point ``r z_wi`` and the body ``z_b ∓ L_f θ_r`` (the geometry
      of k4, eq 64), adding ``½ c_p Σ (r ż_wi − ż_b ∓ L_f θ̇_r)²`` to the dissipation of eq 65.
      Not in the paper. The printed suspension's only damper c4 sits in series with the
      ~20 kg mem-inerter, which at body frequencies (0.2-1.3 Hz) passes almost no force: the
      linearised body modes have damping ratios of 1e-4 (roll) to 1e-3 (bounce). A non-zero
      `c_p` is the documented variant that tests whether that explains the random-road RMS
      values well above Table 5's.
    - `stroke_limit` = 1.0: a run stops (the stroke constraint of
      :func:`~memjax.models.shimmy.integrated_system`) when a mem-inerter stroke leaves
      ``stroke_limit`` × its domain, ``−stroke_limit·w/2 < x < stroke_limit·w/2`` by default
      (both sides). 1.0 is the device's ends of stroke: at w/2 its inertance
      ``B(x) = (b0/2)(w − 2x)`` vanishes (eq 53), at −w/2 the whole channel of eq 56 is on the
      piston. A smaller value stops earlier; fixed-step
      sweeps use 0.9 (:func:`~memjax.models.shimmy.shimmy_member`), because in the last few per cent
      of the stroke the node time constant ``B(x)/c4`` falls below what an explicit step of
      0.5 ms resolves and the results there are not reproducible.

    **Ranges** (checked when the parameters are built from concrete values; each bound with
    its reason, :data:`RANGES`):

    - `v` in (0, 150] m/s: the slip-angle dynamics (eq 78) need a rolling wheel; 150 m/s
      (540 km/h) is above any road vehicle's speed.
    - `m_b` in [100, 3000] kg: the rest of the model (Table 3) is a passenger car's front
      axle, loaded with 600-960 kg (Section 6.3).
    - the lengths `a`, `b`, `L_f`, `R`, `l_a`, `l_b`, `l_c`, `l_e`, `l_g`, `e`, `sigma`, `a_m`
      in (0, 10] m and `l_d` in [−10, 10] m: a vehicle's dimensions; a length given in mm is
      caught.
    - `gamma` in [−0.5, 0.5] rad: caster enters eqs 66-71 as a small angle.
    - `theta1_0`, `theta2_0`, `theta3_0` in [−0.5, 0.5] rad: the linkage of eqs 63-66 is
      written for small angles, with no sin or cos (a value in degrees is caught).
    - `pulse_amplitude` in (0, 0.5] m: the linear tire spring k_t of eq 64 holds for road
      heights small against the wheel radius R = 0.4 m.
    - `pulse_duration`, `random_duration` in (0, 600] s: the states saved on the 1 ms grid of
      a run grow with the duration (29 float64 per ms); the paper's runs are 5 s and 10 s.
    - every other stiffness, damping, inertia and mass is finite and > 0 (`c_p` >= 0), and
      `stroke_limit` is in (0, 1].
    """

    # Table 3
    J1: Float[Array, ""] = eqx.field(converter=as_float_array, default=8.0)
    J2: Float[Array, ""] = eqx.field(converter=as_float_array, default=6.0)
    J3: Float[Array, ""] = eqx.field(converter=as_float_array, default=3.0)
    m_w: Float[Array, ""] = eqx.field(converter=as_float_array, default=45.0)
    a: Float[Array, ""] = eqx.field(converter=as_float_array, default=1.22)
    b: Float[Array, ""] = eqx.field(converter=as_float_array, default=1.473)
    L_f: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.37)
    k1: Float[Array, ""] = eqx.field(converter=as_float_array, default=2240e3)
    k2: Float[Array, ""] = eqx.field(converter=as_float_array, default=2240e3)
    k3: Float[Array, ""] = eqx.field(converter=as_float_array, default=60e3)
    k4: Float[Array, ""] = eqx.field(converter=as_float_array, default=22e3)
    k_t: Float[Array, ""] = eqx.field(converter=as_float_array, default=192e3)
    c1: Float[Array, ""] = eqx.field(converter=as_float_array, default=630.0)
    c2: Float[Array, ""] = eqx.field(converter=as_float_array, default=630.0)
    c3: Float[Array, ""] = eqx.field(converter=as_float_array, default=100.0)
    c4: Float[Array, ""] = eqx.field(converter=as_float_array, default=4500.0)
    c_e: Float[Array, ""] = eqx.field(converter=as_float_array, default=44.0)
    gamma: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.06)
    R: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.4)
    l_a: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.125)
    l_b: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.1)
    l_c: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.612)
    l_d: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.2)
    l_e: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.14)
    l_g: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.55)
    e: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.07)
    # Tables 1, 2 and the text of Section 6.2
    meminerter: FluidMemInerter = eqx.field(default_factory=FluidMemInerter)
    tire: MagicFormula = eqx.field(default_factory=MagicFormula)
    sigma: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.65)
    a_m: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.2)
    # Section 6.3
    m_b: Float[Array, ""] = eqx.field(converter=as_float_array, default=600.0)
    v: Float[Array, ""] = eqx.field(converter=as_float_array, default=10.0)
    pulse_amplitude: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.08)
    pulse_duration: Float[Array, ""] = eqx.field(converter=as_float_array, default=5.0)
    # Not stated by the paper (see the class docstring)
    J_br: Float[Array, ""] = eqx.field(converter=as_float_array, default=250.0)
    pulse_length: Float[Array, ""] = eqx.field(converter=as_float_array, default=5.0)
    n0: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.1)
    n00: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.011)
    random_duration: Float[Array, ""] = eqx.field(converter=as_float_array, default=10.0)
    theta1_0: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.02)
    theta2_0: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.02)
    theta3_0: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.0)
    caster_sign: Float[Array, ""] = eqx.field(converter=as_float_array, default=1.0)
    tire_force_sign: Float[Array, ""] = eqx.field(converter=as_float_array, default=-1.0)
    g: Float[Array, ""] = eqx.field(converter=as_float_array, default=9.81)
    stroke_limit: Float[Array, ""] = eqx.field(converter=as_float_array, default=1.0)
    c_p: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.0)
    independent_tracks: bool = eqx.field(static=True, default=True)
    reciprocal_caster_torque: bool = eqx.field(static=True, default=False)
    roll_gravity_as_printed: bool = eqx.field(static=True, default=False)
    textbook_front_load: bool = eqx.field(static=True, default=False)
    tire_liftoff: str = eqx.field(static=True, default="smooth")

    def __check_init__(self):
        owner = "ShimmyParams"
        for name in _POSITIVE:
            check_positive(owner, name, getattr(self, name))
        for name in _FINITE:
            check_finite(owner, name, getattr(self, name))
        check_nonnegative(owner, "c_p", self.c_p)
        for name, (low, high, unit, low_open, reason) in RANGES.items():
            check_in_range(owner, name, getattr(self, name), low, high, unit,
                           low_open=low_open, reason=reason)
        if is_concrete(self.l_c, self.l_d) and not np.all(np.asarray(self.l_c - self.l_d) > 0):
            raise ValueError(f"{owner}: l_c - l_d must be > 0 so that the lever ratio "
                             f"r = l_e/(l_c - l_d) is finite and positive "
                             f"(got l_c={float(self.l_c)}, l_d={float(self.l_d)})")
        if is_concrete(self.stroke_limit) and not np.all(
                (np.asarray(self.stroke_limit) > 0) & (np.asarray(self.stroke_limit) <= 1)):
            raise ValueError(f"{owner}: stroke_limit must satisfy 0 < stroke_limit <= 1 "
                             f"(a fraction of the usable stroke w/2; got "
                             f"{np.asarray(self.stroke_limit).tolist()!r})")
        if is_concrete(self.caster_sign) and not np.all(
                np.isin(np.asarray(self.caster_sign), (-1.0, 1.0))):
            raise ValueError(f"{owner}: caster_sign must be +1 (eq 66) or -1 (eqs 70-71) "
                             f"(got caster_sign={np.asarray(self.caster_sign).tolist()!r})")

        if is_concrete(self.tire_force_sign) and not np.all(
                np.isin(np.asarray(self.tire_force_sign), (-1.0, 1.0))):
            raise ValueError(f"{owner}: tire_force_sign must be -1 (F_Y = -MF, restoring) or +1 "
                             f"(eq 74 as printed) (got "
                             f"{np.asarray(self.tire_force_sign).tolist()!r})")
        if self.tire_liftoff not in TIRE_LIFTOFF:
            raise ValueError(f"{owner}: tire_liftoff must be one of {TIRE_LIFTOFF} "
                             f"(got {self.tire_liftoff!r})")

    @classmethod
    def for_load(cls, load: str = "none", **overrides) -> ShimmyParams:
        """Parameters of one load case of Section 6.3.

        **Arguments:**

        - `load`: ``"none"`` (m_b = 600 kg), ``"half"`` (780 kg) or ``"full"`` (960 kg).
        - `overrides`: any other field, e.g. ``v=20.0``.

        **Returns:**

        A :class:`ShimmyParams`.
        """
        if load not in SPRUNG_MASS:
            raise ValueError(f"load must be one of {sorted(SPRUNG_MASS)} (got {load!r})")
        if "m_b" in overrides:
            raise ValueError("for_load sets m_b from the load case; pass m_b to ShimmyParams")
        return cls(m_b=SPRUNG_MASS[load], **overrides)

    def with_speed(self, speed) -> ShimmyParams:
        """A copy with the vehicle speed ``v`` = `speed` [m/s], as an array (traced under
        ``jit``, so a new value does not recompile; ``jax.vmap`` over `speed` gives a batch)."""
        return eqx.tree_at(lambda p: p.v, self, jnp.asarray(speed, float))

    def with_load(self, sprung_mass) -> ShimmyParams:
        """A copy with the sprung mass ``m_b`` = `sprung_mass` [kg], as an array (600, 780
        and 960 kg are the paper's loads; :meth:`for_load` takes them by name)."""
        return eqx.tree_at(lambda p: p.m_b, self, jnp.asarray(sprung_mass, float))

    def with_trail(self, trail) -> ShimmyParams:
        """A copy with the pneumatic trail ``e`` = `trail` [m], as an array."""
        return eqx.tree_at(lambda p: p.e, self, jnp.asarray(trail, float))

    @property
    def load_fraction(self) -> Float[Array, ""]:
        """(m_b − 600)/(960 − 600): 0, 0.5, 1 for no, half, full load (Fig 13)."""
        return (self.m_b - SPRUNG_MASS["none"]) / (SPRUNG_MASS["full"] - SPRUNG_MASS["none"])

    @property
    def lever_ratio(self) -> Float[Array, ""]:
        """r = l_e/(l_c − l_d) (eqs 64, 70): the suspension element moves by r·z_w."""
        return self.l_e / (self.l_c - self.l_d)

    @property
    def roll_gravity(self) -> Float[Array, ""]:
        """Coefficient of the destabilising roll term of eq 73, ``m_b g l_g`` [N·m/rad]
        (``m_b l_g`` if `roll_gravity_as_printed`)."""
        g = 1.0 if self.roll_gravity_as_printed else self.g
        return self.m_b * g * self.l_g

    @property
    def roll_inertia(self) -> Float[Array, ""]:
        """``m_b l_g² + J_br`` (eqs 63, 73)."""
        return self.m_b * self.l_g**2 + self.J_br

    def initial_coordinates(self) -> tuple[Array, Array, Array]:
        """``(x0, v0, aux0)``: physical coordinates ``[θ1 θ2 θ3 z_b z_w1 z_w2 z_s1 z_s2 θ_r]``,
        their velocities and the slip angles ``[α1, α2]`` at t = 0 (see the class docstring)."""
        zero = jnp.zeros_like(self.theta1_0)
        x0 = jnp.stack([self.theta1_0, self.theta2_0, self.theta3_0] + [zero] * 6)
        return x0, jnp.zeros(9, x0.dtype), jnp.zeros(2, x0.dtype)
