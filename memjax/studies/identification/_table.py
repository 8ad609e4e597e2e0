"""The recovery table: geometry and laws fitted to synthetic histories of known devices at
several noise levels, with their errors against the ground truth."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from ...elements import FluidMemInerter
from ...models.rig import TanhMemInerter, measure
from ._errors import law_errors, prediction_errors
from ._geometry import IDENTIFIABLE, fit_geometry, intervals
from ._law import fit_law
from ._programme import TRAINING_RECORDS, VALIDATION_RECORDS, Programme

#: Noise levels of the table (relative to each signal's RMS).
NOISE_LEVELS = (0.0, 0.01, 0.05)
#: The laws of the table, with the knots of their splines: the fluid mem-inerter of Table 1
#: (its strokes in the training records reach about ±0.042 m; the knots stop short of w/2 =
#: 0.05 m, where its B vanishes) and a saturating law no memjax element has (strokes to about
#: ±0.057 m).
LAWS = {
    "fluid": (FluidMemInerter(), np.linspace(-0.048, 0.048, 13)),
    "tanh": (TanhMemInerter(), np.linspace(-0.064, 0.064, 17)),
}
#: Starting geometry of the geometry fits: (r_h, w) 25 % and 15 % off the truth.
GEOMETRY_START = (0.0075, 0.085)


def recovery_table(*, noise_levels=NOISE_LEVELS, seed: int = 0, programme=None,
                   validation=None) -> list[dict]:
    """Fit each law of :data:`LAWS` (spline) and the fluid geometry (:data:`IDENTIFIABLE`) to
    the training programme's histories with noise, one realisation per level (key `seed`).

    **Returns:**

    Rows ``{"target", "noise", ...}``: for a law its :func:`law_errors` over the strokes the
    clean records visited, its out-of-sample :func:`prediction_errors` on the validation
    programme, the fit's steps and whether it converged; for the geometry the estimate,
    its 95 % interval and relative error per parameter.
    """
    programme = Programme(TRAINING_RECORDS) if programme is None else programme
    validation = Programme(VALIDATION_RECORDS) if validation is None else validation
    rows = []
    key = jax.random.key(seed)
    for name, (true, knots) in LAWS.items():
        clean = programme.simulate(true)
        lo, hi = float(jnp.min(clean[:, 0])), float(jnp.max(clean[:, 0]))
        for noise in noise_levels:
            measured = measure(clean, noise, key)
            learned, fit = fit_law(programme, measured, knots)
            rows.append({"target": f"law: {name}", "noise": noise,
                         "stroke_range": (lo, hi), **{f"law_{k}": v for k, v in
                                                      law_errors(learned, true, lo, hi).items()},
                         **{f"predict_{k}": v for k, v in
                            prediction_errors(validation, learned, true).items()},
                         "steps": int(fit.steps), "converged": bool(fit.converged),
                         "learned": learned})
    true = FluidMemInerter()
    clean = programme.simulate(true)
    for noise in noise_levels:
        fit = fit_geometry(programme, measure(clean, noise, key), start=GEOMETRY_START)
        low, high = intervals(fit)
        est = np.exp(np.asarray(fit.theta))
        row = {"target": "geometry: " + ", ".join(IDENTIFIABLE), "noise": noise,
               "steps": int(fit.steps), "converged": bool(fit.converged)}
        for i, n in enumerate(IDENTIFIABLE):
            t = float(getattr(true, n))
            row[n] = {"estimate": float(est[i]), "low": float(low[i]), "high": float(high[i]),
                      "error": abs(float(est[i]) - t) / t}
        rows.append(row)
    return rows
