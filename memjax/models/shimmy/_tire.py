"""Tire of the shimmy model: Pacejka '89 lateral force (paper eqs 74-75) and vertical loads
(eqs 76-77).

Units follow Pacejka '89, the convention of the coefficients of Table 2 (the Adams/Tire example
set, also in Project Chrono's ``ChPac89Tire``): inside the Magic Formula the vertical load is in
kN, the slip angle in degrees and the force in N. The public functions take SI inputs (N, rad)
and return N, so the model never mixes units.

Two points the paper leaves open are settled here (docs/paper.md §3):

- The printed ``D = p_D1 F_z² + p_D2`` lacks a factor: Pac89 has ``D = p_D1 F_z² + p_D2 F_z``
  (with Table 2, ``D/F_z`` ≈ 1.19 at the static front load, a friction coefficient; the printed
  form would give a peak force of 1.1 kN at *any* load, and 1.25 kN at zero load).
- Sign: with eq 78 a steered wheel (θ > 0) settles at the slip angle α = −θ, and eq 66 applies
  the moment ``−F_Y (Rγ + e)``. The lateral force opposes the slip,
  ``F_Y = −MF(α)`` with ``MF`` odd and increasing, so that this moment aligns the wheel
  (restoring), as a pneumatic trail does.

Lift-off. The vertical tire spring stays linear as in eq 64 (``F_z`` may become negative on a
rough road; the paper has no unilateral contact, and the vertical dynamics are kept exactly as
printed). Only the lateral force sees the contact: the Magic Formula is evaluated at the smooth
positive part ``F_z⁺`` of the load (:func:`smooth_positive_part`), and ``B = BCD/(C·D)`` is
computed with the common factor ``F_z`` cancelled analytically, so ``F_Y → 0`` continuously and
differentiably as ``F_z → 0`` and ``F_Y = 0`` for ``F_z ≤ 0``, never 0/0.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ...engine.internal import as_float_array, check_nonnegative, check_positive

_DEG_PER_RAD = 180.0 / jnp.pi
#: The readings of the load that the Magic Formula sees (``ShimmyParams.tire_liftoff``).
TIRE_LIFTOFF = ("smooth", "clip", "none")


def smooth_positive_part(u: Float[ArrayLike, "*s"], width: Float[ArrayLike, ""]) -> Float[
        Array, "*s"]:
    """A C² positive part: ``0`` for ``u ≤ 0``, ``u`` for ``u ≥ width``, and in between
    ``width · (6 τ³ − 8 τ⁴ + 3 τ⁵)``, ``τ = u/width``.

    The quintic matches value, slope and curvature at both ends, is monotone and lies between
    ``0`` and ``u``. Unlike a softplus it is *exact* outside ``[0, width]``: with a full tire
    load the Magic Formula is Pacejka's to rounding, and a lifted wheel has exactly zero force.

    **Arguments:**

    - `u`: the value (here the tire load in kN).
    - `width`: transition width (> 0), same units as `u`.

    **Returns:**

    The smoothed ``max(u, 0)``, with the shape of `u`.
    """
    u = as_float_array(u)
    tau = jnp.clip(u / width, 0.0, 1.0)
    blend = width * tau**3 * (6.0 + tau * (-8.0 + 3.0 * tau))
    return jnp.where(u >= width, u, blend)


class MagicFormula(eqx.Module):
    """Pacejka '89 lateral force ``F_Y(α, F_z)`` (paper eqs 74-75, ``S_H = S_V = 0``).

    ``C = p_C1``, ``D = p_D1 F_z² + p_D2 F_z``, ``E = p_E1 F_z + p_E2``,
    ``BCD = p_BCD1 sin(2 arctan(F_z/p_BCD2)) (1 − p_BCD3 |φ|)``, ``B = BCD/(C·D)`` and
    ``MF = D sin(C arctan(B(1 − E)α + E arctan(Bα)))`` with ``F_z`` in kN, ``α`` in degrees.
    Defaults are Table 2.

    Since ``sin(2 arctan u) = 2u/(1 + u²)``, ``B = 2 p_BCD1 p_BCD2 (1 − p_BCD3|φ|) /
    (C (p_BCD2² + F_z²)(p_D1 F_z + p_D2))`` exactly: finite at ``F_z = 0`` (its limit is the
    cornering stiffness per unit peak force of a lightly loaded tire), so the formula needs no
    special case at lift-off.

    **Fields:**

    - `pC1`, `pD1` [N/kN²], `pD2` [N/kN], `pE1` [1/kN], `pE2`, `pBCD1` [N/deg], `pBCD2` [kN],
      `pBCD3` [1/deg]: Table 2.
    - `camber`: camber angle φ [deg]; 0 in the paper (Section 6.2).
    - `liftoff_width`: width of the smooth positive part of ``F_z`` [kN], > 0. Default 0.02 kN
      (20 N, about 1 % of the static front wheel load of 1.7-2.6 kN): the force is Pacejka's
      exactly above it, and the transition is short compared with the dynamic load
      (±0.4 kN RMS on a class-B road, Table 5).
    """

    pC1: Float[Array, ""] = eqx.field(converter=as_float_array, default=1.65)
    pD1: Float[Array, ""] = eqx.field(converter=as_float_array, default=-34.0)
    pD2: Float[Array, ""] = eqx.field(converter=as_float_array, default=1250.0)
    pE1: Float[Array, ""] = eqx.field(converter=as_float_array, default=-0.021)
    pE2: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.7739)
    pBCD1: Float[Array, ""] = eqx.field(converter=as_float_array, default=3036.0)
    pBCD2: Float[Array, ""] = eqx.field(converter=as_float_array, default=12.8)
    pBCD3: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.005)
    camber: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.0)
    liftoff_width: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.02)

    def __check_init__(self):
        for name in ("pC1", "pD2", "pBCD1", "pBCD2", "liftoff_width"):
            check_positive("MagicFormula", name, getattr(self, name))
        check_nonnegative("MagicFormula", "1 - pBCD3*|camber|",
                          1.0 - self.pBCD3 * jnp.abs(self.camber))

    def coefficients(self, fz_kn: Float[ArrayLike, "*s"]) -> tuple[Array, Array, Array, Array]:
        """``(B, C, D, E)`` of eq 75 at the load ``fz_kn`` [kN] (taken as is, no lift-off
        smoothing): B in 1/deg, D in N."""
        fz = as_float_array(fz_kn)
        c = self.pC1 * jnp.ones_like(fz)
        d = (self.pD1 * fz + self.pD2) * fz
        e = self.pE1 * fz + self.pE2
        camber_factor = 1.0 - self.pBCD3 * jnp.abs(self.camber)
        b = (2.0 * self.pBCD1 * self.pBCD2 * camber_factor
             / (c * (self.pBCD2**2 + fz**2) * (self.pD1 * fz + self.pD2)))
        return b, c, d, e

    def shape(self, alpha_deg: Float[ArrayLike, "*s"], fz_kn: Float[ArrayLike, "*s"]) -> Float[
            Array, "*s"]:
        """Pacejka's ``MF(α, F_z) = D sin(C arctan(B(1−E)α + E arctan(Bα)))`` (eq 74) [N] for α
        in degrees and ``F_z`` in kN, without lift-off smoothing or sign flip."""
        b, c, d, e = self.coefficients(fz_kn)
        ba = b * as_float_array(alpha_deg)
        return d * jnp.sin(c * jnp.arctan((1.0 - e) * ba + e * jnp.arctan(ba)))

    def lateral_force(self, alpha: Float[ArrayLike, "*s"], fz: Float[ArrayLike, "*s"],
                      sign: Float[ArrayLike, ""] = -1.0, liftoff: str = "smooth") -> Float[
            Array, "*s"]:
        """Lateral tire force ``F_Y`` [N] entering eq 66.

        **Arguments:**

        - `alpha`: slip angle α [rad] (state of eq 78).
        - `fz`: vertical load ``F_z`` [N] (eq 76); may be ≤ 0 (lifted wheel).
        - `sign`: −1 (default: the force opposes the slip) or +1 (eq 74 as printed); see
          ``ShimmyParams.tire_force_sign``.
        - `liftoff`: the load the formula sees, one of :data:`TIRE_LIFTOFF`: ``"smooth"``
          (default, the smooth positive part ``F_z⁺``), ``"clip"`` (``max(F_z, 0)``) or
          ``"none"`` (``F_z`` as it is); see ``ShimmyParams.tire_liftoff``.

        **Returns:**

        ``F_Y = sign · MF(α·180/π, F_z⁺/1000)`` [N]; zero for ``F_z ≤ 0`` unless `liftoff` is
        ``"none"``.
        """
        fz_kn = as_float_array(fz) / 1000.0
        if liftoff == "smooth":
            fz_kn = smooth_positive_part(fz_kn, self.liftoff_width)
        elif liftoff == "clip":
            fz_kn = jnp.maximum(fz_kn, 0.0)
        elif liftoff != "none":
            raise ValueError(f"liftoff must be one of {TIRE_LIFTOFF} (got {liftoff!r})")
        return sign * self.shape(as_float_array(alpha) * _DEG_PER_RAD, fz_kn)


def static_front_load(params) -> Float[Array, ""]:
    """Static vertical load on each front wheel ``F_f0 = ½ a/(a+b) (m_b + 4 m_w) g`` [N]
    (paper eq 77, as printed), or ``½ b/(a+b) (m_b + 4 m_w) g`` if
    ``params.textbook_front_load`` (``a`` is the distance from the COG to the *front* axle, so
    the textbook front share is ``b/(a+b)``; the paper prints ``a/(a+b)``).

    **Arguments:**

    - `params`: a :class:`~memjax.models.shimmy.ShimmyParams`.

    **Returns:**

    ``F_f0`` [N]; 1733 N for the unladen vehicle with the printed ratio.
    """
    p = params
    share = (p.b if p.textbook_front_load else p.a) / (p.a + p.b)
    return 0.5 * share * (p.m_b + 4.0 * p.m_w) * p.g


def vertical_loads(params, zw: Float[ArrayLike, "*s 2"], q: Float[ArrayLike, "*s 2"]) -> Float[
        Array, "*s 2"]:
    """Vertical tire loads ``F_zi = F_f0 − k_t (z_wi − q_i)`` [N] (paper eq 76).

    The tire is a linear spring (eq 64): the load is negative when the wheel is above the road
    by more than the static deflection ``F_f0/k_t`` (lift-off); see :class:`MagicFormula` for
    what the lateral force does then.

    **Arguments:**

    - `params`: a :class:`~memjax.models.shimmy.ShimmyParams`.
    - `zw`: wheel displacements ``(z_w1, z_w2)`` [m].
    - `q`: road heights under the wheels ``(q_1, q_2)`` [m].

    **Returns:**

    ``(F_z1, F_z2)`` [N].
    """
    return static_front_load(params) - params.k_t * (as_float_array(zw) - as_float_array(q))
