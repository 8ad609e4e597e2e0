"""The shimmy model of paper Section 6.2 written out by hand, for the SciPy baseline.

Force-level equations (67)-(73) plus the two massless-node equations, by the integrated
method (mem-inerter force ``B(x) ẍ + Ḃ(x) ẋ``, eq 24), with memjax's readings of the
misprints (``memjax/models/shimmy/_params.py``): the caster signs of eq 66 (``caster_sign = +1``:
``Q_zw1 = −k_t l_d γ θ1``, ``Q_zw2 = +k_t l_d γ θ2``), the gravity moment ``m_b g l_g θ_r`` in
eq 73, the front load ``½ a/(a+b)(m_b + 4 m_w) g`` of eq 77 as printed, the Pacejka '89 peak
``D = p_D1 F_z² + p_D2 F_z`` with the lateral force opposing the slip and the smooth positive
part of the load, and the pulse of eq 79 on both wheels. Nothing here is derived by autodiff;
``benchmarks/run.py`` checks that these accelerations equal memjax's at a random state.

Node i (between mem-inerter i and its damper c4): ``x_i = r z_wi − z_si`` is the stroke,
``F_Mi = B(x_i) ẍ_i + Ḃ(x_i) ẋ_i`` with ``B = (b0/2)(w − 2x)`` (eq 53) and ``Ḃ = −b0 ẋ``;
``F_Mi = c4 (ż_si − ż_b ∓ L_f θ̇_r)`` (the node is massless), and the wheel equation (70)/(71)
receives ``r F_Mi``. The mass matrix is diagonal except for the blocks
``[[m_w + r² B, −r B], [−r B, B]]`` of (z_wi, z_si), whose determinant is ``m_w B``; they are
solved in closed form, so one right-hand side is a few hundred scalar operations.

The state of the ODE is ``y = (x[9], v[9], α[2])`` with the coordinates in memjax's order
``[θ1 θ2 θ3 z_b z_w1 z_w2 z_s1 z_s2 θ_r]``. Plain Python floats and the ``math`` module are
used inside the right-hand side: for 20 numbers that is several times faster than NumPy
array operations, so the baseline is as fast as pure Python gets.
"""

from __future__ import annotations

import math

import numpy as np

#: Scalar fields of ``memjax.models.shimmy.ShimmyParams`` (its mem-inerter, tire) used here.
_FIELDS = ("J1", "J3", "m_w", "a", "b", "L_f", "k1", "k2", "k3", "k4", "k_t", "c1", "c2", "c3",
           "c4", "c_e", "gamma", "R", "l_a", "l_b", "l_c", "l_d", "l_e", "l_g", "e", "sigma",
           "a_m", "m_b", "v", "g", "J_br", "pulse_amplitude", "pulse_length", "caster_sign")
_TIRE = ("pC1", "pD1", "pD2", "pE1", "pE2", "pBCD1", "pBCD2", "pBCD3", "camber", "liftoff_width")


def constants(params) -> dict:
    """Plain floats of every parameter the equations need, read from a ``ShimmyParams``.

    Only numbers are taken from memjax (so that both sides simulate the same vehicle); the
    derived constants (b0 of eq 57, the lever ratio, F_f0 of eq 77) are computed here.
    """
    if params.reciprocal_caster_torque or params.roll_gravity_as_printed or (
            params.textbook_front_load):
        raise ValueError("the hand-written model covers the default modelling switches only")
    c = {name: float(getattr(params, name)) for name in _FIELDS}
    c.update({name: float(getattr(params.tire, name)) for name in _TIRE})
    mi = params.meminerter
    D, d, r_h, P_h, rho = (float(mi.D), float(mi.d), float(mi.r_h), float(mi.P_h),
                           float(mi.rho))
    c["b0"] = math.pi * rho * (D**2 - d**2) ** 2 * math.sqrt(P_h**2 + (math.pi * D) ** 2) / (
        8.0 * P_h * r_h**2)  # eq 57
    c["w"] = float(mi.w)
    c["r"] = c["l_e"] / (c["l_c"] - c["l_d"])
    c["F_f0"] = 0.5 * c["a"] / (c["a"] + c["b"]) * (c["m_b"] + 4.0 * c["m_w"]) * c["g"]
    c["roll_inertia"] = c["m_b"] * c["l_g"] ** 2 + c["J_br"]
    return c


def pulse(t: float, c: dict) -> float:
    """Road height of eq 79 under both wheels [m]."""
    duration = c["pulse_length"] / c["v"]
    if t <= 0.0 or t >= duration:
        return 0.0
    return 0.5 * c["pulse_amplitude"] * (1.0 - math.cos(2.0 * math.pi * t / duration))


def lateral_force(alpha: float, fz: float, c: dict) -> float:
    """Pacejka '89 lateral force [N] (eqs 74-75) at slip angle [rad] and load [N], opposing the
    slip, with the C² positive part of the load (width ``liftoff_width`` kN)."""
    u, width = fz / 1000.0, c["liftoff_width"]
    if u >= width:
        fzk = u
    else:
        tau = min(max(u / width, 0.0), 1.0)
        fzk = width * tau**3 * (6.0 + tau * (-8.0 + 3.0 * tau))
    cc = c["pC1"]
    dd = (c["pD1"] * fzk + c["pD2"]) * fzk
    ee = c["pE1"] * fzk + c["pE2"]
    # B = BCD/(C D) with sin(2 atan(F_z/p_BCD2)) = 2 u/(1 + u²) and F_z cancelled.
    bb = (2.0 * c["pBCD1"] * c["pBCD2"] * (1.0 - c["pBCD3"] * abs(c["camber"]))
          / (cc * (c["pBCD2"] ** 2 + fzk**2) * (c["pD1"] * fzk + c["pD2"])))
    ba = bb * math.degrees(alpha)
    return -dd * math.sin(cc * math.atan((1.0 - ee) * ba + ee * math.atan(ba)))


def rhs_parts(t: float, x, v, alpha, c: dict):
    """Accelerations ``ẍ`` (9) and slip-angle rates ``α̇`` (2) at one state."""
    th1, th2, th3, zb, zw1, zw2, zs1, zs2, thr = x
    dth1, dth2, dth3, dzb, dzw1, dzw2, dzs1, dzs2, dthr = v
    r, lf, kt, k4, c4 = c["r"], c["L_f"], c["k_t"], c["k4"], c["c4"]
    la, lb, k1, k2, c1, c2 = c["l_a"], c["l_b"], c["k1"], c["k2"], c["c1"], c["c2"]
    q = pulse(t, c)
    fy1 = lateral_force(alpha[0], c["F_f0"] - kt * (zw1 - q), c)
    fy2 = lateral_force(alpha[1], c["F_f0"] - kt * (zw2 - q), c)
    arm = c["R"] * c["gamma"] + c["e"]
    caster = c["caster_sign"] * kt * c["l_d"] * c["gamma"]

    # (67)-(69): steering system, diagonal inertia.
    a1 = -((c["c_e"] + c1 * la**2) * dth1 + k1 * la**2 * th1 - c1 * la * lb * dth3
           - k1 * la * lb * th3 + fy1 * arm) / c["J1"]
    a2 = -((c["c_e"] + c2 * la**2) * dth2 + k2 * la**2 * th2 - c2 * la * lb * dth3
           - k2 * la * lb * th3 + fy2 * arm) / c["J1"]
    a3 = -((c1 * lb**2 + c2 * lb**2 + c["c3"]) * dth3 + (k1 * lb**2 + k2 * lb**2 + c["k3"]) * th3
           - c1 * la * lb * dth1 - c2 * la * lb * dth2 - k1 * la * lb * th1
           - k2 * la * lb * th2) / c["J3"]

    # Suspension forces (eqs 64-65): springs at the lever point, dampers at the nodes.
    spr1 = k4 * (r * zw1 - zb - lf * thr)
    spr2 = k4 * (r * zw2 - zb + lf * thr)
    damp1 = c4 * (dzs1 - dzb - lf * dthr)
    damp2 = c4 * (dzs2 - dzb + lf * dthr)
    # (72), (73) with the gravity moment m_b g l_g θ_r.
    ab = (damp1 + damp2 + spr1 + spr2) / c["m_b"]
    ar = (lf * (damp1 - damp2 + spr1 - spr2) + c["m_b"] * c["g"] * c["l_g"] * thr
          ) / c["roll_inertia"]

    # (70), (71) with the node equations: per side, the block [[m_w + r²B, −rB], [−rB, B]].
    acc = [a1, a2, a3, ab, 0.0, 0.0, 0.0, 0.0, ar]
    for i, (zw, zs, dzw, dzs, spr, damp, qz) in enumerate(
            ((zw1, zs1, dzw1, dzs1, spr1, damp1, -caster * th1),
             (zw2, zs2, dzw2, dzs2, spr2, damp2, caster * th2))):
        stroke, rate = r * zw - zs, r * dzw - dzs
        inertance = 0.5 * c["b0"] * (c["w"] - 2.0 * stroke)  # eq 53
        bdot_rate = -c["b0"] * rate * rate  # Ḃ ẋ, the term the classical method halves
        f_w = -(r * bdot_rate + kt * (zw - q) + r * spr) + qz
        f_s = bdot_rate - damp
        a_w = (f_w + r * f_s) / c["m_w"]
        acc[4 + i] = a_w
        acc[6 + i] = r * a_w + f_s / inertance
    sigma = c["sigma"]
    alpha_rate = [-(c["v"] / sigma) * (alpha[0] + th1) + (c["a_m"] / sigma) * dth1,
                  -(c["v"] / sigma) * (alpha[1] + th2) + (c["a_m"] / sigma) * dth2]  # eq 78
    return acc, alpha_rate


def make_rhs(c: dict):
    """``f(t, y) -> ẏ`` for ``scipy.integrate.solve_ivp`` with ``y = (x, v, α)``."""

    def rhs(t, y):
        yl = y.tolist()
        acc, alpha_rate = rhs_parts(t, yl[0:9], yl[9:18], yl[18:20], c)
        return np.array(yl[9:18] + acc + alpha_rate)

    return rhs


def initial_state(c_params) -> np.ndarray:
    """``y0 = (x0, v0, α0)`` from ``ShimmyParams.initial_coordinates`` (θ1, θ2, θ3 at rest)."""
    x0 = np.zeros(9)
    x0[0], x0[1], x0[2] = (float(c_params.theta1_0), float(c_params.theta2_0),
                           float(c_params.theta3_0))
    return np.concatenate([x0, np.zeros(9), np.zeros(2)])


def ptp_indicators(t, y, c: dict) -> dict:
    """PTP of the indicators of ``memjax.models.shimmy.INDICATORS`` from a sampled solution
    ``y`` of shape ``(20, T)`` at times ``t`` (the definitions of its time_series)."""
    x, v, alpha = y[0:9], y[9:18], y[18:20]
    acc = np.array([rhs_parts(ti, x[:, k], v[:, k], alpha[:, k], c)[0]
                    for k, ti in enumerate(t)]).T
    r, lf = c["r"], c["L_f"]
    q = np.array([pulse(ti, c) for ti in t])
    series = {
        "BA": acc[3],
        "SWS_L": r * x[4] - x[3] - lf * x[8],
        "SWS_R": r * x[5] - x[3] + lf * x[8],
        "DTL_L": -c["k_t"] * (x[4] - q) / 1000.0,
        "DTL_R": -c["k_t"] * (x[5] - q) / 1000.0,
        "theta1": x[0], "theta2": x[1], "theta3": x[2],
        "BRAA": acc[8],
    }
    return {name: float(np.ptp(s)) for name, s in series.items()}
