"""How far a learned law is from the truth: on the law itself, over the strokes a record
visited, and on a programme's predicted histories."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ._programme import Programme

#: Points of the stroke grid on which laws are compared.
GRID_POINTS = 401


def law_errors(learned, true, lo, hi) -> dict:
    """Errors of `learned` against `true` on [lo, hi] (the strokes the data visited), each
    relative to the true function's largest magnitude there (B of the fluid mem-inerter
    vanishes at w/2, so pointwise relative errors would be dominated by where it is small):
    ``{"B": max|B̂ − B| / max|B|, "delta": max|δ̂ − δ| / max|δ|}``."""
    x = jnp.linspace(lo, hi, GRID_POINTS)
    out = {}
    for name, fn in (("B", "inertance"), ("delta", "delta")):
        a, b = getattr(learned, fn)(x), getattr(true, fn)(x)
        out[name] = float(jnp.max(jnp.abs(a - b)) / jnp.max(jnp.abs(b)))
    return out


def prediction_errors(programme: Programme, learned, true) -> dict:
    """RMS error of `learned`'s simulated histories against `true`'s (noise-free), relative to
    the RMS of the true signal, the worst record: ``{"stroke": ..., "force": ...}``; NaN
    (a run that left the domain) gives inf."""
    a, b = np.asarray(programme.simulate(learned)), np.asarray(programme.simulate(true))
    err = np.sqrt(np.mean((a - b) ** 2, axis=-1)) / np.sqrt(np.mean(b**2, axis=-1))
    err = np.where(np.isnan(err), np.inf, err)
    return {"stroke": float(np.max(err[:, 0])), "force": float(np.max(err[:, 1]))}
