"""``memjax calibrate``: fit the parameters the paper does not state to its Table 4 (a fit).

The paper prints the pulse of eq 79 without its length l, gives no roll inertia J_br and no
initial shimmy disturbance (docs/paper.md §3). This module fits them, by gradients through the
simulation, to the **integrated-method column of Table 4** (the paper's reference values), all
three load cases at once:

- fitted: ``pulse_length`` l, ``J_br``, the initial shimmy angle ``θ0 = theta1_0 = theta2_0``
  (both wheels steered alike, as in the defaults) and the initial pitman-arm angle
  ``theta3_0``;
- loss: ``mean over loads and indicators of log(PTP_sim / PTP_paper)²`` (relative log errors,
  so that indicators of different units and sizes weigh alike);
- parameterisation in physical bounds: ``l = 1 + 7 σ(u)`` m, ``J_br = exp(log 25 + log(80) σ(u))``
  (25-2000 kg·m²), ``θ0 = 0.1 σ(u)`` rad, ``theta3_0 = 0.05 tanh(u)`` rad, ``σ`` the logistic
  function;
- optimiser: ``optax.adam`` with learning rate :data:`LEARNING_RATE` = 0.05 on the
  unconstrained variables (a step moves σ by at most about 0.0125, so l by ≲ 0.1 m per step),
  started from the best point of a forward scan over l (the PTP values oscillate with l, so a
  gradient method alone would stop in the nearest local minimum);
- simulation inside the loss: Tsit5 with :data:`FIT_STEPS` equal steps over the 5 s PTP window
  (the grid of ``diffrax.StepTo``; exact discrete gradients, the brief of ``memjax.simulate``
  explains why not ``ConstantStepSize``), the three loads in lockstep in one
  ``memjax.simulate_batch``. The PTP of each indicator of Table 4 (definitions in
  :func:`memjax.models.shimmy.time_series`) is ``max − min`` over the save times every 2 ms,
  folded in inside the loop (``memjax.Extrema`` of
  :func:`memjax.models.shimmy.indicator_signals`), so no history is stored and the gradient
  flows through the extremes only. This is the same discrete solution, and the same PTP, as
  ``jax.vmap`` of ``memjax.simulate`` on that grid (to rounding). The Runge-Kutta stages are
  unrolled also in reverse mode (``unroll=True``): the fit evaluates the gradient some seventy
  times, and the unrolled adjoint runs faster than the rolled one, whose only gain is a
  shorter compilation (docs/performance.md).

The result is a fit, never a reproduction: the fitted values are those that make this model's
integrated-method PTP values closest to the printed ones; the residual of every indicator is
reported beside them, and so are the errors between the two methods at the fitted values.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from ...engine import Extrema, simulate_batch
from ...models.shimmy import (
    INDICATORS,
    TABLE4,
    ShimmyParams,
    indicator_signals,
    initial_state,
    pulse_road,
    system_for,
)
from ...studies.internal import Phases, write_json, write_text
from ._cases import LABELS, LOADS, UNITS, pulse_cases, stack_cases

#: Adam learning rate on the unconstrained variables.
LEARNING_RATE = 0.05
#: Equal solver steps over the PTP window inside the loss (2 ms).
FIT_STEPS = 2500
#: Save interval inside the loss [s].
FIT_SAVE_DT = 2e-3
#: Pulse lengths of the forward scan that picks the starting point [m].
SCAN_LENGTHS = (1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0)
#: Names of the fitted quantities, in the order of the unconstrained vector.
FITTED = ("pulse_length", "J_br", "theta0", "theta3_0")
_L_LO, _L_HI = 1.0, 8.0
_J_LO, _J_HI = 25.0, 2000.0
_TH_HI, _TH3_HI = 0.1, 0.05


def to_physical(u) -> dict:
    """Unconstrained vector ``u`` (4,) → ``{name: value}`` within the bounds (module docs)."""
    s = jax.nn.sigmoid(u)
    return {"pulse_length": _L_LO + (_L_HI - _L_LO) * s[0],
            "J_br": jnp.exp(jnp.log(_J_LO) + jnp.log(_J_HI / _J_LO) * s[1]),
            "theta0": _TH_HI * s[2],
            "theta3_0": _TH3_HI * jnp.tanh(u[3])}


def to_unconstrained(pulse_length, J_br, theta0, theta3_0) -> jax.Array:
    """Inverse of :func:`to_physical`."""

    def logit(p):
        return math.log(p / (1.0 - p))

    return jnp.array([logit((pulse_length - _L_LO) / (_L_HI - _L_LO)),
                      logit(math.log(J_br / _J_LO) / math.log(_J_HI / _J_LO)),
                      logit(theta0 / _TH_HI), math.atanh(theta3_0 / _TH3_HI)])


def with_fitted(params: ShimmyParams, values: dict) -> ShimmyParams:
    """`params` with the fitted quantities set (θ0 on both wheels)."""
    return eqx.tree_at(
        lambda p: (p.pulse_length, p.J_br, p.theta1_0, p.theta2_0, p.theta3_0), params,
        tuple(jnp.broadcast_to(jnp.asarray(v, float), jnp.shape(p_old)) for v, p_old in zip(
            (values["pulse_length"], values["J_br"], values["theta0"], values["theta0"],
             values["theta3_0"]),
            (params.pulse_length, params.J_br, params.theta1_0, params.theta2_0,
             params.theta3_0), strict=True)))


def _targets(loads):
    return jnp.array([[TABLE4[load][k][0] for k in INDICATORS] for load in loads])


def _ptp_batch(params, duration, steps):
    """The PTP of every indicator (``(B, 9)``, in the order of ``INDICATORS``) and the status
    (``(B,)``) of a batch of pulse runs (eq 79) of the integrated method: one
    ``memjax.simulate_batch`` of `steps` equal Tsit5 steps, the extremes of the indicator
    signals folded in at the save times (module docstring)."""
    system = system_for("integrated")
    ts = np.linspace(0.0, duration, int(round(duration / FIT_SAVE_DT)) + 1)
    roads = jax.vmap(pulse_road)(params)
    states = jax.vmap(lambda p: initial_state(p, "integrated"))(params)
    sol = simulate_batch(system, states, (params, roads), t1=duration, ts=ts, steps=steps,
                         save_fn=indicator_signals, reduction=Extrema(), unroll=True)
    high, low = sol.saved
    return high - low, sol.status


def make_loss(loads=LOADS, *, duration: float = 5.0, steps: int = FIT_STEPS):
    """The calibration loss ``u -> (loss, (ptp, status))`` (see the module docstring).

    **Arguments:**

    - `loads`: load cases to fit (default all three).
    - `duration`: PTP window [s].
    - `steps`: equal solver steps over it.

    **Returns:**

    A function of the unconstrained vector (4,), for ``jax.value_and_grad(..., has_aux=True)``.
    """
    system_for("integrated")  # build (and cache) the system outside any trace
    base = stack_cases([ShimmyParams.for_load(load) for load in loads])
    targets = _targets(loads)

    def loss(u):
        ptp, status = _ptp_batch(with_fitted(base, to_physical(u)), duration, steps)
        return jnp.mean(jnp.log(ptp / targets) ** 2), (ptp, status)

    return loss


def _tqdm(total, enabled):
    from ...studies.internal import tqdm

    return tqdm(total=total, unit="step", desc="memjax calibrate", disable=not enabled)


def _physical_floats(u) -> dict:
    return {k: float(v) for k, v in to_physical(u).items()}


def calibrate(out="reproduce_out", steps: int = 60, progress: bool = True, *,
              loads=LOADS, learning_rate: float = LEARNING_RATE,
              optimiser: optax.GradientTransformation | None = None) -> dict:
    """Fit l, J_br, θ0 and θ3(0) to the integrated-method PTP values of Table 4.

    Writes ``calibration.json`` and ``calibration.md`` into `out` (rewritten every 10 steps
    and at the end, atomically).

    **Arguments:**

    - `out`: output folder (created).
    - `steps`: optimiser steps (60 by default).
    - `progress`: show a tqdm bar.
    - `loads`: load cases to fit.
    - `learning_rate`: of the default ``optax.adam``.
    - `optimiser`: any ``optax.GradientTransformation`` instead of Adam.

    **Returns:**

    What ``calibration.json`` holds.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    value_and_grad = eqx.filter_jit(jax.value_and_grad(make_loss(loads), has_aux=True))
    report = _header(loads, learning_rate, optimiser)

    def save():
        write_json(out / "calibration.json", report)
        write_text(out / "calibration.md", _markdown(report))

    def elapsed():
        return round(time.perf_counter() - start, 2)

    bar = _tqdm(len(SCAN_LENGTHS) + steps, progress)
    with ThreadPoolExecutor(max_workers=1) as pool:
        # The adaptive programs of the last stage take the fitted values as data: compiled
        # here, at the defaults, while the gradient compiles and the fit runs.
        warm_up = pool.submit(pulse_cases, keep_series=())
        try:
            best_u = _scan_start(value_and_grad, report, bar)
            report["elapsed_s"]["scan"] = elapsed()
            report["start"] = _physical_floats(best_u)
            opt = optax.adam(learning_rate) if optimiser is None else optimiser
            best = _fit(value_and_grad, opt, best_u, steps, report, bar, save)
        finally:
            bar.close()
        # Wait for it without raising: whatever failed there fails again, and is reported,
        # in the run at the fitted values.
        warm_up.exception()
    report["elapsed_s"]["fit"] = elapsed()
    if best is None:
        report["failed"] = "no step with all runs successful"
        save()
        return report
    fitted = _physical_floats(best["u"])
    report["result"] = {"best_step": best["step"], "loss": best["loss"], **fitted}
    report["residuals"] = {
        load: {k: {"fitted": float(best["ptp"][j, n]), "paper": TABLE4[load][k][0],
                   "log_residual": float(np.log(best["ptp"][j, n] / TABLE4[load][k][0]))}
               for n, k in enumerate(INDICATORS)} for j, load in enumerate(loads)}
    save()
    report["methods_at_fit"] = _methods_at_fit(fitted, progress)
    report["elapsed_s"]["total"] = elapsed()
    save()
    return report


def _defaults() -> dict:
    defaults = ShimmyParams()
    return {"pulse_length": float(defaults.pulse_length), "J_br": float(defaults.J_br),
            "theta0": float(defaults.theta1_0), "theta3_0": float(defaults.theta3_0)}


def _header(loads, learning_rate, optimiser) -> dict:
    """The report before the fit: what is fitted, to what, how and from which defaults."""
    return {
        "what": "a least-squares fit of unstated parameters to the integrated-method column of "
                "Table 4; a fit, not a reproduction",
        "fitted": list(FITTED), "loads": list(loads),
        "loss": "mean over loads and indicators of log(PTP_sim / PTP_paper)^2",
        "bounds": {"pulse_length": [_L_LO, _L_HI], "J_br": [_J_LO, _J_HI],
                   "theta0": [0.0, _TH_HI], "theta3_0": [-_TH3_HI, _TH3_HI]},
        "optimiser": "custom" if optimiser is not None else
        f"optax.adam(learning_rate={learning_rate})",
        "simulation": f"Tsit5, {FIT_STEPS} equal steps over 5 s (memjax.simulate_batch, the "
                      f"three loads in lockstep), PTP of the samples every "
                      f"{FIT_SAVE_DT * 1e3:g} ms",
        "defaults": _defaults(),
        "scan": [], "history": [], "elapsed_s": {},
    }


def _scan_start(value_and_grad, report, bar):
    """The starting point: the best of a forward scan over l at the default J_br and initial
    angles (each entry in ``report["scan"]``)."""
    bar.set_postfix_str("compiling the gradient")
    d = report["defaults"]
    best_u, best_loss = None, math.inf
    for length in SCAN_LENGTHS:
        u = to_unconstrained(length, d["J_br"], d["theta0"], d["theta3_0"])
        (value, _), _ = value_and_grad(u)
        value = float(value)
        report["scan"].append({"pulse_length": length, "loss": value})
        if value < best_loss:
            best_u, best_loss = u, value
        bar.set_postfix_str(f"scan l={length:g} m: loss {value:.3f}")
        bar.update(1)
    return best_u


def _fit(value_and_grad, opt, u, steps, report, bar, save):
    """`steps` optimiser steps from `u`, each entry in ``report["history"]`` (saved every 10
    steps): the best step with all runs successful, or None."""
    state = opt.init(u)
    best = None
    for i in range(steps + 1):
        (value, (ptp, status)), grad = value_and_grad(u)
        value = float(value)
        report["history"].append({"step": i, "loss": value, **_physical_floats(u),
                                  "status": np.asarray(status).tolist(),
                                  "grad_norm": float(jnp.linalg.norm(grad))})
        if (value < (math.inf if best is None else best["loss"])
                and not np.any(np.asarray(status))):
            best = {"loss": value, "u": u, "ptp": np.asarray(ptp), "step": i}
        if i == steps:
            break
        updates, state = opt.update(grad, state, u)
        u = optax.apply_updates(u, updates)
        bar.set_postfix_str(f"loss {value:.4f}")
        bar.update(1)
        if i % 10 == 0:
            save()
    return best


def _methods_at_fit(fitted: dict, progress: bool) -> dict:
    """Both methods at the fitted values, with the settings of ``memjax reproduce`` (adaptive
    steps, 1 ms samples): the integrated values check the fit, the errors compare with the
    paper's."""
    with Phases("memjax calibrate", 1, progress)("both methods at the fitted values "
                                                  "(adaptive runs)"):
        at_fit = pulse_cases(keep_series=(), pulse_length=fitted["pulse_length"],
                             J_br=fitted["J_br"], theta1_0=fitted["theta0"],
                             theta2_0=fitted["theta0"], theta3_0=fitted["theta3_0"])
    return {load: {"status": r.message, "integrated": r.integrated, "classical": r.classical,
                   "error": r.error, "paper_error": {k: TABLE4[load][k][2] for k in INDICATORS}}
            for load, r in at_fit.items()}


def _markdown(report: dict) -> str:
    lines = ["# Calibration of the unstated shimmy parameters to Table 4 (a fit)", "",
             "This is a **fit**, not a reproduction: the parameters the paper does not state are "
             "chosen so that this model's integrated-method PTP values come closest to the "
             "printed ones. The residuals below say how close that is.", "",
             f"- Fitted: {', '.join(report['fitted'])} (θ0 = theta1_0 = theta2_0); load cases: "
             f"{', '.join(report['loads'])}.",
             f"- Loss: {report['loss']}.",
             f"- Optimiser: {report['optimiser']}, started from the best pulse length of a "
             f"forward scan; simulation: {report['simulation']}.",
             "- Bounds: " + "; ".join(f"{k} ∈ [{a:g}, {b:g}]"
                                      for k, (a, b) in report["bounds"].items()) + ".", ""]
    if report["scan"]:
        lines += ["## Starting scan over l (J_br, θ0, θ3(0) at their defaults)", "",
                  "| l [m] | loss |", "|---:|---:|"]
        lines += [f"| {s['pulse_length']:g} | {s['loss']:.4f} |" for s in report["scan"]]
        lines.append("")
    if report["history"]:
        h = report["history"]
        lines += ["## Loss history", "",
                  "| step | loss | l [m] | J_br [kg·m²] | θ0 [rad] | θ3(0) [rad] |",
                  "|---:|---:|---:|---:|---:|---:|"]
        shown = [e for e in h if e["step"] % 5 == 0 or e is h[-1]]
        lines += [f"| {e['step']} | {e['loss']:.4f} | {e['pulse_length']:.4f} | "
                  f"{e['J_br']:.1f} | {e['theta0']:.5f} | {e['theta3_0']:.5f} |" for e in shown]
        lines.append("")
    if "result" in report:
        r = report["result"]
        d = report["defaults"]
        lines += ["## Fitted values", "", "| quantity | default | fitted |", "|---|---:|---:|",
                  f"| pulse length l [m] | {d['pulse_length']:g} | {r['pulse_length']:.4f} |",
                  f"| J_br [kg·m²] | {d['J_br']:g} | {r['J_br']:.2f} |",
                  f"| θ0 = θ1(0) = θ2(0) [rad] | {d['theta0']:g} | {r['theta0']:.5f} |",
                  f"| θ3(0) [rad] | {d['theta3_0']:g} | {r['theta3_0']:.5f} |", "",
                  f"Best loss {r['loss']:.4f} at step {r['best_step']} (RMS log residual "
                  f"{math.sqrt(r['loss']):.3f}, i.e. a typical factor "
                  f"{math.exp(math.sqrt(r['loss'])):.2f} off).", "",
                  "## Residual of every indicator (integrated method, fitted vs paper)", ""]
        for load, res in report["residuals"].items():
            lines += [f"### {load} load", "",
                      "| indicator | unit | fitted | paper | fitted/paper |",
                      "|---|---|---:|---:|---:|"]
            lines += [f"| {LABELS[k]} | {UNITS[k]} | {v['fitted']:.4g} | {v['paper']:.4g} | "
                      f"{math.exp(v['log_residual']):.3f} |" for k, v in res.items()]
            lines.append("")
    if "methods_at_fit" in report:
        lines += ["## Errors between the methods at the fitted values (vs the paper's)", "",
                  "Adaptive steps and 1 ms samples as in `memjax reproduce`.", ""]
        for load, res in report["methods_at_fit"].items():
            lines += [f"### {load} load (status: {res['status']['integrated']} / "
                      f"{res['status']['classical']})", "",
                      "| indicator | integrated | classical | error | paper error |",
                      "|---|---:|---:|---:|---:|"]
            lines += [f"| {LABELS[k]} | {res['integrated'][k]:.4g} | {res['classical'][k]:.4g} | "
                      f"{100 * res['error'][k]:.2f} % | {100 * res['paper_error'][k]:.2f} % |"
                      for k in INDICATORS]
            lines.append("")
    return "\n".join(lines)
