"""Independent reference values for the fractional-order tests: the Mittag-Leffler function."""

import math

import numpy as np
import scipy.integrate as si


def ml_series(alpha, x, terms=80):
    """``E_α(−x) = Σ (−x)^k / Γ(αk + 1)`` (power series; accurate for x < 1, no cancellation)."""
    return sum((-x) ** k / math.gamma(alpha * k + 1) for k in range(terms)
               if alpha * k + 1 < 170)


def ml_integral(alpha, t):
    """``E_α(−t^α) = (sin απ/π) ∫_0^∞ r^(α−1) e^(−rt) / (r^(2α) + 2 r^α cos απ + 1) dr``
    (Gorenflo and Mainardi's complete-monotonicity representation), by adaptive quadrature."""
    def f(r):
        return r ** (alpha - 1) * np.exp(-r * t) / (r ** (2 * alpha)
                                                    + 2 * r**alpha * math.cos(alpha * math.pi) + 1)

    parts = [si.quad(f, a, b, limit=400, epsabs=0.0, epsrel=1e-13)[0]
             for a, b in ((0.0, 1.0), (1.0, np.inf))]
    return math.sin(alpha * math.pi) / math.pi * sum(parts)


def mittag_leffler(alpha, t, lam=1.0):
    """``E_α(−λ t^α)`` at the times `t` (series for λt^α < 1, the integral otherwise)."""
    out = []
    for tj in np.atleast_1d(t):
        x = lam * tj**alpha
        out.append(ml_series(alpha, x) if x < 1.0 else
                   ml_integral(alpha, tj * lam ** (1 / alpha)))
    return np.array(out)
