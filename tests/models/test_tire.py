"""The tire of the shimmy model (paper eqs 74-77) against Pacejka '89 written out in NumPy."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import memjax  # noqa: F401  (enables float64)
from memjax.models.shimmy import (
    MagicFormula,
    ShimmyParams,
    smooth_positive_part,
    static_front_load,
    vertical_loads,
)

# Table 2, written out again so that the test does not trust the library's defaults.
PC1, PD1, PD2, PE1, PE2 = 1.65, -34.0, 1250.0, -0.021, 0.7739
PBCD1, PBCD2, PBCD3 = 3036.0, 12.8, 0.005


def pac89(alpha_deg, fz_kn, camber=0.0):
    """Pacejka '89 lateral force [N], as in the Adams/Tire and Chrono ChPac89Tire documentation:
    BCD = a3 sin(2 atan(Fz/a4)) (1 − a5 |γ|), B = BCD/(C D)."""
    c = PC1
    d = PD1 * fz_kn**2 + PD2 * fz_kn
    e = PE1 * fz_kn + PE2
    bcd = PBCD1 * np.sin(2 * np.arctan(fz_kn / PBCD2)) * (1 - PBCD3 * abs(camber))
    b = bcd / (c * d)
    phi = b * (1 - e) * alpha_deg + e * np.arctan(b * alpha_deg)
    return d * np.sin(c * np.arctan(phi))


TIRE = MagicFormula()


def test_table2_defaults():
    assert [float(getattr(TIRE, n)) for n in ("pC1", "pD1", "pD2", "pE1", "pE2", "pBCD1",
                                               "pBCD2", "pBCD3")] == [PC1, PD1, PD2, PE1, PE2,
                                                                      PBCD1, PBCD2, PBCD3]


def test_shape_equals_pacejka89():
    """MF with B from the cancelled form equals BCD/(C·D): to 1e-12 relative (rounding only)."""
    alpha = np.linspace(-15.0, 15.0, 61)
    for fz in (0.3, 1.7333, 2.6, 5.0, 9.0):
        ref = pac89(alpha, fz)
        got = np.asarray(TIRE.shape(alpha, fz))
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-9)
    # a camber angle enters BCD only
    np.testing.assert_allclose(np.asarray(MagicFormula(camber=2.0).shape(alpha, 2.0)),
                               pac89(alpha, 2.0, camber=2.0), rtol=1e-12, atol=1e-9)


def test_lateral_force_units_and_sign():
    """SI in, N out; the force opposes the slip, so the moment −F_Y(Rγ+e) of eq 66 at the
    steady slip α = −θ of eq 78 restores the wheel."""
    alpha = np.deg2rad(np.array([-4.0, -1.0, 0.5, 3.0]))
    fz = 1733.0
    np.testing.assert_allclose(np.asarray(TIRE.lateral_force(alpha, fz)),
                               -pac89(np.rad2deg(alpha), fz / 1000.0), rtol=1e-12)
    assert float(TIRE.lateral_force(0.0, fz)) == 0.0
    theta = 0.01
    fy = float(TIRE.lateral_force(-theta, fz))
    p = ShimmyParams()
    assert fy > 0 and -fy * float(p.R * p.gamma + p.e) < 0


def test_liftoff_smooth_and_finite():
    """F_Y = 0 for F_z <= 0, Pacejka above the transition width, no NaN anywhere, finite
    gradients in both arguments, including at F_z = 0 and at the edges of the transition."""
    width = float(TIRE.liftoff_width) * 1000.0  # N
    fz = np.concatenate([[-5000.0, -1.0, 0.0, 1e-9, 1.0, width / 2, width, width + 1e-9],
                         np.linspace(-200.0, 200.0, 81)])
    alpha = np.full_like(fz, np.deg2rad(3.0))
    fy = np.asarray(TIRE.lateral_force(alpha, fz))
    assert np.all(np.isfinite(fy))
    assert np.all(fy[fz <= 0] == 0.0)
    above = fz >= width
    np.testing.assert_allclose(fy[above], -pac89(3.0, fz[above] / 1000.0), rtol=1e-12)
    # F_Y → 0 as F_z → 0+: never more than the zero-load friction bound p_D2/1000 · F_z
    # (peak factor D = p_D2 F_z in kN), and cubically (smooth positive part) below the width.
    small = fz[(fz > 0) & (fz < width)]
    assert np.all(np.abs(fy[(fz > 0) & (fz < width)]) <= PD2 / 1000.0 * small)
    ratio = float(TIRE.lateral_force(0.05, 0.01) / TIRE.lateral_force(0.05, 0.02))
    np.testing.assert_allclose(ratio, 1 / 8, rtol=1e-3)
    grad = jax.vmap(jax.grad(TIRE.lateral_force, argnums=(0, 1)))(jnp.asarray(alpha),
                                                                 jnp.asarray(fz))
    assert all(np.all(np.isfinite(np.asarray(g))) for g in grad)
    # the B limit at F_z → 0 is finite: 2 p_BCD1 / (p_BCD2 C p_D2)
    b0 = float(TIRE.coefficients(0.0)[0])
    np.testing.assert_allclose(b0, 2 * PBCD1 / (PBCD2 * PC1 * PD2), rtol=1e-14)


def test_smooth_positive_part_is_c2():
    """Value, first and second derivative continuous at 0 and at the width (finite differences
    of the jax derivatives across each junction, to 1e-6 of their scale), monotone, 0 <= s <= u."""
    w = 0.02
    f = lambda u: smooth_positive_part(u, w)  # noqa: E731
    d1, d2 = jax.grad(f), jax.grad(jax.grad(f))
    for u0, slope in ((0.0, 0.0), (w, 1.0)):
        for h in (1e-9,):
            assert abs(float(f(u0 + h)) - float(f(u0 - h))) < 3 * h
            assert abs(float(d1(u0 + h)) - slope) < 1e-6 and abs(float(d1(u0 - h)) - slope) < 1e-6
            assert abs(float(d2(u0 + h))) < 1e-4 and abs(float(d2(u0 - h))) < 1e-4
    u = jnp.linspace(-0.01, 0.05, 2001)
    s = np.asarray(jax.vmap(f)(u))
    assert np.all(np.diff(s) >= 0) and np.all(s >= 0) and np.all(s <= np.maximum(u, 0) + 1e-18)


def test_vertical_loads_eqs_76_77():
    """F_f0 = ½ a/(a+b)(m_b + 4 m_w) g as printed (1733.23 N unladen), or b/(a+b) on request."""
    p = ShimmyParams()
    ff0 = 0.5 * 1.22 / (1.22 + 1.473) * (600 + 4 * 45) * 9.81
    np.testing.assert_allclose(float(static_front_load(p)), ff0, rtol=1e-14)
    pt = ShimmyParams(textbook_front_load=True)
    np.testing.assert_allclose(float(static_front_load(pt)), ff0 * 1.473 / 1.22, rtol=1e-14)
    fz = np.asarray(vertical_loads(p, jnp.array([0.01, -0.002]), jnp.array([0.0, 0.003])))
    np.testing.assert_allclose(fz, ff0 - 192e3 * np.array([0.01, -0.005]), rtol=1e-14)


def test_validation():
    with pytest.raises(ValueError, match="liftoff_width"):
        MagicFormula(liftoff_width=0.0)
    with pytest.raises(ValueError, match="k_t"):
        ShimmyParams(k_t=-1.0)
    with pytest.raises(ValueError, match="caster_sign"):
        ShimmyParams(caster_sign=0.5)
    with pytest.raises(ValueError, match="l_c - l_d"):
        ShimmyParams(l_d=0.7)
    with pytest.raises(ValueError, match="load"):
        ShimmyParams.for_load("heavy")
    assert float(ShimmyParams.for_load("full").m_b) == 960.0
    assert float(ShimmyParams.for_load("half").load_fraction) == 0.5

    # Validation is skipped for tracers, so that grad/vmap through the parameters work.
    def ff0_of(mass):
        return static_front_load(ShimmyParams(m_b=mass))

    np.testing.assert_allclose(float(jax.grad(ff0_of)(600.0)), 0.5 * 1.22 / 2.693 * 9.81,
                               rtol=1e-14)


def test_tire_readings_are_parameters():
    """Both readings of eq 74's sign and the three of F_z <= 0 (ShimmyParams.tire_force_sign,
    tire_liftoff), against the Magic Formula's own shape MF(α, F_z)."""
    alpha, fz = 0.01, 2000.0
    mf = float(TIRE.shape(alpha * 180.0 / np.pi, fz / 1000.0))
    assert mf > 0
    assert float(TIRE.lateral_force(alpha, fz, -1.0)) == pytest.approx(-mf, rel=1e-12)
    assert float(TIRE.lateral_force(alpha, fz, +1.0)) == pytest.approx(mf, rel=1e-12)
    # a lifted wheel: no force when clipped or smoothed; eq 75 at a negative load as printed
    # reverses the force (D = (p_D1 F_z + p_D2) F_z < 0)
    assert float(TIRE.lateral_force(alpha, -500.0, liftoff="clip")) == 0.0
    assert float(TIRE.lateral_force(alpha, -500.0, liftoff="smooth")) == 0.0
    raw = float(TIRE.lateral_force(alpha, -500.0, liftoff="none"))
    assert raw == pytest.approx(-float(TIRE.shape(alpha * 180.0 / np.pi, -0.5)), rel=1e-12)
    assert raw > 0  # the opposite sign of the loaded wheel's −MF
    with pytest.raises(ValueError, match="tire_force_sign must be -1"):
        ShimmyParams(tire_force_sign=0.5)
    with pytest.raises(ValueError, match="tire_liftoff must be one of"):
        ShimmyParams(tire_liftoff="hard")
    with pytest.raises(ValueError, match="liftoff must be one of"):
        TIRE.lateral_force(alpha, fz, liftoff="hard")
