"""Table 5 of the paper in exact linear form, and a fit of the values the paper leaves out.

For each case of Table 5 (:data:`memjax.models.shimmy.TABLE5_CASES`) the RMS of the nine
indicators of the shimmy model linearised about straight running (every mem-inerter frozen at
``B(0)``, its equilibrium stroke) on the road of eq 80:

- stationary (with a status: case 4, 30 m/s at full load, is above the critical speed of the
  steering modes, so no stationary response exists), and
- time-averaged over the 10 s of the time-domain runs from their start (the road at rest, the
  initial shimmy ``params.initial_coordinates()``), which is what the Monte Carlo RMS of
  ``memjax reproduce`` estimates. Both Lagrangian methods give the same linear model.

The gap between the paper's values and memjax's nonlinear Monte Carlo splits, per indicator,
into ``log(linear / paper)`` (what the linear model already misses: damping, the road's
normalisation, the unstated values) and ``log(Monte Carlo / linear)`` (what the nonlinearity
adds: the stroke-dependent inertance, the drift of the damper nodes to the end of stroke,
tire lift-off, the shimmy limit cycle above the critical speed).

The fit (:func:`fit_table5`) adjusts unstated values together to Table 5's integrated column:
the parallel damper ``c_p``, a factor on the road's ``G_q`` (its normalisation), the tire
vertical stiffness ``k_t`` and the initial shimmy angle, by BFGS on the mean of
``log(RMS / paper)²`` with the exact gradient. It is a fit, with its residual, not a
reproduction.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from memjax.models import shimmy
from memjax.studies.spectral import STATUS_MESSAGES, horizon_covariance, stationary_covariance

from ._shimmy import shimmy_initial_state, shimmy_road_state_space

#: The unstated values :func:`fit_table5` adjusts, with their starting values: parallel damper
#: [N·s/m], factor on G_q [-], tire vertical stiffness [N/m], initial shimmy angle [rad].
FIT_START = {"c_p": 1000.0, "gq_factor": 1.0, "k_t": 192e3, "theta0": 0.02}


def _with_fit(base: shimmy.ShimmyParams, values: dict) -> shimmy.ShimmyParams:
    p = base
    for name in ("c_p", "k_t"):
        if name in values:
            p = eqx.tree_at(lambda q, n=name: getattr(q, n), p, jnp.asarray(values[name]))
    if "theta0" in values:
        th = jnp.asarray(values["theta0"])
        p = eqx.tree_at(lambda q: (q.theta1_0, q.theta2_0), p, (th, th))
    return p


def _case_arrays(cases) -> tuple[jax.Array, jax.Array, jax.Array]:
    """``(v, m_b, G_q)`` of the cases, as arrays to vmap over."""
    cases = list(cases)
    return (jnp.array([c["v"] for c in cases], float),
            jnp.array([shimmy.SPRUNG_MASS[c["load"]] for c in cases], float),
            jnp.stack([shimmy.road_class_gq(c["road_class"]) for c in cases]))


def _at(params, v, m_b):
    return eqx.tree_at(lambda q: (q.v, q.m_b), params, (v, m_b))


def _both(params, v, m_b, gq, horizon):
    """Stationary ``(rms, status)`` and the horizon's RMS at one operating point, from one
    state space."""
    p = _at(params, v, m_b)
    ss = shimmy_road_state_space(p, gq=gq)
    st = stationary_covariance(ss)
    hz = horizon_covariance(ss, 1.0, horizon, initial_state=shimmy_initial_state(p, ss))
    return st.rms, st.status, hz.rms


def _horizon_rms(params, v, m_b, gq, horizon):
    p = _at(params, v, m_b)
    ss = shimmy_road_state_space(p, gq=gq)
    return horizon_covariance(ss, 1.0, horizon, initial_state=shimmy_initial_state(p, ss)).rms


@eqx.filter_jit
def _exact(params, v, m_b, gq, horizon):
    return jax.vmap(_both, in_axes=(None, 0, 0, 0, None))(params, v, m_b, gq, horizon)


def exact_table5(base: shimmy.ShimmyParams | None = None, *, cases=None,
                 horizon: float = 10.0) -> dict:
    """Table 5 in exact linear form (module docstring).

    **Arguments:**

    - `base`: parameters (default ``ShimmyParams()``); speed and load come from the cases.
    - `cases`: ``{case: {"road_class", "v", "load"}}`` (default Table 5's four).
    - `horizon`: the time-domain runs' length [s].

    **Returns:**

    ``{case: {"stationary": {indicator: RMS}, "status": message, "horizon": {indicator: RMS},
    "paper": {indicator: paper's integrated RMS}}}``.
    """
    base = shimmy.ShimmyParams() if base is None else base
    cases = shimmy.TABLE5_CASES if cases is None else cases
    st_all, status_all, hz_all = _exact(base, *_case_arrays(cases.values()), horizon)
    table = {}
    for i, (name, case) in enumerate(cases.items()):
        paper = shimmy.TABLE5.get(name)
        table[name] = dict(
            case=dict(case), status=STATUS_MESSAGES[int(status_all[i])],
            stationary={k: float(st_all[i, j]) for j, k in enumerate(shimmy.INDICATORS)},
            horizon={k: float(hz_all[i, j]) for j, k in enumerate(shimmy.INDICATORS)},
            paper=({k: paper[k][0] for k in shimmy.INDICATORS} if paper else None))
    return table


def parallel_damper_scan(c_p_values, base: shimmy.ShimmyParams | None = None, *, cases=None,
                         horizon: float = 10.0):
    """The 10-s exact RMS of every indicator for each parallel damper ``c_p``: one compiled,
    vmapped program. Returns ``{case: (len(c_p_values), 9) array}`` (indicators in the order
    of :data:`memjax.models.shimmy.INDICATORS`)."""
    base = shimmy.ShimmyParams() if base is None else base
    cases = shimmy.TABLE5_CASES if cases is None else cases
    values = jnp.asarray(c_p_values, float)
    out = np.asarray(_scan(base, values, *_case_arrays(cases.values()), horizon))
    return {name: out[:, i] for i, name in enumerate(cases)}


@eqx.filter_jit
def _scan(base, values, v, m_b, gq, horizon):
    def one(c_p):
        p = eqx.tree_at(lambda q: q.c_p, base, c_p)
        return jax.vmap(_horizon_rms, in_axes=(None, 0, 0, 0, None))(p, v, m_b, gq, horizon)

    return jax.vmap(one)(values)


def gap_split(table: dict, monte_carlo: dict) -> dict:
    """Per case and indicator, the gap ``log(MC / paper)`` split into ``log(linear / paper)``
    and ``log(MC / linear)`` (linear: the 10-s exact RMS of `table`; `monte_carlo`:
    ``{case: {indicator: RMS}}``), as factors ``exp(·)``."""
    out = {}
    for name, row in table.items():
        if row["paper"] is None or name not in monte_carlo:
            continue
        out[name] = {k: dict(linear=row["horizon"][k] / row["paper"][k],
                             nonlinear=monte_carlo[name][k] / row["horizon"][k],
                             total=monte_carlo[name][k] / row["paper"][k])
                     for k in shimmy.INDICATORS}
    return out


def fit_table5(base: shimmy.ShimmyParams | None = None, *, cases=(1, 2, 3),
               free=tuple(FIT_START), horizon: float = 10.0, start=None) -> dict:
    """Fit unstated values to Table 5's integrated RMS (module docstring).

    **Arguments:**

    - `base`: parameters (default ``ShimmyParams()``).
    - `cases`: Table 5 cases to fit (default 1-3, below the critical speed; case 4 runs in a
      limit cycle the linear model cannot represent).
    - `free`: names from :data:`FIT_START`.
    - `horizon`: [s].
    - `start`: starting values (default :data:`FIT_START`).

    **Returns:**

    ``{"values": fitted values, "start", "loss" (mean log² residual at the fit), "loss_start",
    "ratios": {case: {indicator: fitted RMS / paper}}, "iterations", "success", "message"}``.
    """
    base = shimmy.ShimmyParams() if base is None else base
    unknown = sorted(set(free) - set(FIT_START))
    if unknown or not free:
        raise ValueError(f"free must name some of {list(FIT_START)} (got {list(free)})")
    start = {**FIT_START, **(start or {})}
    v, m_b, gq = _case_arrays(shimmy.TABLE5_CASES[c] for c in cases)
    target = jnp.log(jnp.array([[shimmy.TABLE5[c][k][0] for k in shimmy.INDICATORS]
                                for c in cases]))

    def rms_of(u):
        values = {**start, **{k: jnp.exp(u[i]) for i, k in enumerate(free)}}
        p = _with_fit(base, values)
        return jax.vmap(_horizon_rms, in_axes=(None, 0, 0, 0, None))(
            p, v, m_b, gq * values["gq_factor"], horizon)

    @jax.jit
    def loss_and_grad(u):
        return jax.value_and_grad(lambda u_: jnp.mean((jnp.log(rms_of(u_)) - target) ** 2))(u)

    u0 = np.log([start[k] for k in free])

    def fun(u):
        value, grad = loss_and_grad(jnp.asarray(u))
        return float(value), np.asarray(grad)

    res = scipy.optimize.minimize(fun, u0, jac=True, method="BFGS",
                                  options=dict(gtol=1e-8, maxiter=200))
    fitted = {k: float(np.exp(res.x[i])) for i, k in enumerate(free)}
    ratios = np.asarray(rms_of(jnp.asarray(res.x))) / np.exp(np.asarray(target))
    return dict(values=fitted, start={k: start[k] for k in free}, loss=float(res.fun),
                loss_start=fun(u0)[0], iterations=int(res.nit), success=bool(res.success),
                message=str(res.message), cases=list(cases),
                ratios={c: {k: float(ratios[i, j]) for j, k in enumerate(shimmy.INDICATORS)}
                        for i, c in enumerate(cases)})
