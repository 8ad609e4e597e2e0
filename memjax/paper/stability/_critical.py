"""The critical (Hopf) speed of the shimmy model: where a steering mode's complex pair crosses
the imaginary axis, found by a differentiable root-finder."""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from memjax.models import shimmy

from ._shimmy import steering_abscissa


def _growth(speed, params):
    return steering_abscissa(params.with_speed(speed))


def critical_speed(params: shimmy.ShimmyParams, lower, upper, *, rtol: float = 1e-13,
                   atol: float = 1e-11, max_steps: int = 200):
    """The speed ``v_c`` in ``[lower, upper]`` at which the largest real part of the steering
    modes is zero (a Hopf point of straight running).

    Found by bisection (optimistix), which needs only a sign change over the bracket. Its
    derivative with respect to any field of `params` comes from the implicit function theorem
    (``optx.ImplicitAdjoint``): ``dv_c/dp = −(∂g/∂p)/(∂g/∂v)`` with ``g`` the steering
    abscissa, so ``jax.grad`` through this function does not differentiate the bisection.

    **Arguments:**

    - `params`: :class:`memjax.models.shimmy.ShimmyParams` (its `v` is ignored).
    - `lower`, `upper`: bracket [m/s]; the steering abscissa must change sign over it
      (:func:`critical_speed_brackets` finds brackets on a grid).
    - `rtol`, `atol`, `max_steps`: of the bisection.

    **Returns:**

    ``v_c`` [m/s]; NaN if the bracket holds no sign change (under ``vmap``: per member).
    """
    # The bracket as arrays before the compiled call: a Python float would be a static
    # argument of the compiled program, compiled anew for every bracket.
    return _critical_speed(params, jnp.asarray(lower, float), jnp.asarray(upper, float), rtol,
                           atol, max_steps)


@eqx.filter_jit
def _critical_speed(params, lower, upper, rtol, atol, max_steps):
    sol = optx.root_find(_growth, optx.Bisection(rtol=rtol, atol=atol), 0.5 * (lower + upper),
                         params, options=dict(lower=lower, upper=upper),
                         max_steps=max_steps, throw=False)
    g_lo, g_hi = _growth(lower, params), _growth(upper, params)
    bracketed = (g_lo * g_hi <= 0) & (sol.result == optx.RESULTS.successful)
    return jnp.where(bracketed, sol.value, jnp.nan)


def critical_speed_brackets(params: shimmy.ShimmyParams, speeds) -> list[tuple[float, float,
                                                                                 str]]:
    """Brackets of the sign changes of the steering abscissa on a grid of speeds (concrete).

    **Returns:**

    ``[(v_lo, v_hi, "loss")...]``: ``"loss"`` where straight running becomes unstable with
    increasing speed, ``"regain"`` where it becomes stable again.
    """
    speeds = np.asarray(speeds, float)
    # One call per speed of the modal tables' compiled program (no new compilation).
    g = np.array([float(steering_abscissa(params.with_speed(v))) for v in speeds])
    out = []
    for i in range(len(speeds) - 1):
        if g[i] < 0 <= g[i + 1]:
            out.append((float(speeds[i]), float(speeds[i + 1]), "loss"))
        elif g[i] >= 0 > g[i + 1]:
            out.append((float(speeds[i]), float(speeds[i + 1]), "regain"))
    return out
