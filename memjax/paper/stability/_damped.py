"""The parallel-damper variant of the shimmy model (``ShimmyParams.c_p``): the value that
brings the integrated method's random-road RMS values closest to Table 5, and Tables 4-5 with
it, both methods.

Why a variant. In the printed model the only suspension damper c4 is in series with the
mem-inerter; at body frequencies that branch passes almost no force, and the linearised body
roll and bounce have damping ratios of about 1e-4 and 1e-3 (see :func:`shimmy_modes`). A
road-driven linear response scales with the inverse of its damping, so such modes would give
RMS values well above a normally damped car's. ``c_p`` adds a conventional damper in parallel
with each suspension branch (default 0, as printed).

The fit is a one-parameter scan (the RMS values are monotone in ``c_p`` over the range), on
the same road realisation for all values, with the loss of ``memjax calibrate``: the mean over
cases and indicators of ``log(RMS_sim / RMS_paper)²``. It is a fit, not a reproduction.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax
import numpy as np

from memjax.models import shimmy
from memjax.studies.internal import Phases, write_json, write_text

from ..reproduction import RANDOM_CASES, run_method

#: The reproduction's random-road cases (Table 5's and "3h", the half load of Fig 13), keyed
#: as :data:`memjax.models.shimmy.TABLE5` is: Table 5's cases by number, ``"3h"`` by name.
CASES = {int(k) if k.isdigit() else k: c for k, c in RANDOM_CASES.items()}


def random_rms(c_p_values, *, cases=(1, 2, 3, 4), seed: int = 0, duration: float = 10.0,
               method: str = "integrated") -> dict:
    """RMS indicators of Table 5's cases for each ``c_p`` (one lockstep batch per case, by
    :func:`memjax.paper.reproduction.run_method`).

    **Arguments:**

    - `c_p_values`: parallel damper values [N·s/m].
    - `cases`: Table 5 cases (:data:`memjax.models.shimmy.TABLE5_CASES`).
    - `seed`: road key (the same road for every ``c_p``); `duration`: run length [s].
    - `method`: ``"integrated"`` or ``"classical"``.

    **Returns:**

    ``{"values": {case: {indicator: array over c_p}}, "status": {case: array},
    "t_final": {case: array}}``; a run stopped by the stroke constraint is evaluated over the
    window before its stop.
    """
    out = dict(values={}, status={}, t_final={})
    for case in cases:
        c = CASES[case]
        params = [shimmy.ShimmyParams.for_load(c["load"], v=c["v"], c_p=float(cp))
                  for cp in c_p_values]
        road = shimmy.random_road(jax.random.key(seed), c["road_class"], params=params[0],
                                  duration=duration)
        values, status, t_final = run_method(params, [road] * len(params), t1=road.duration,
                                             method=method, statistic="rms")
        out["values"][case], out["status"][case], out["t_final"][case] = values, status, t_final
    return out


def log_loss(rms: dict, indicators=None) -> np.ndarray:
    """Mean over cases and indicators of ``log(RMS / Table 5)²``, per ``c_p`` value."""
    terms = []
    for case, values in rms["values"].items():
        if case not in shimmy.TABLE5:
            continue
        for name, series in values.items():
            if indicators is None or name in indicators:
                terms.append(np.log(series / shimmy.TABLE5[case][name][0]) ** 2)
    return np.mean(terms, axis=0)


def pulse_ptp(c_p: float, *, method: str = "integrated") -> dict:
    """PTP indicators of Table 4's three loads with the parallel damper ``c_p``."""
    out = {}
    params = [shimmy.ShimmyParams.for_load(load, c_p=float(c_p)) for load in shimmy.SPRUNG_MASS]
    roads = [shimmy.pulse_road(p) for p in params]
    values, status, _ = run_method(params, roads, t1=float(params[0].pulse_duration),
                                   method=method, statistic="ptp")
    for i, load in enumerate(shimmy.SPRUNG_MASS):
        out[load] = {k: float(v[i]) for k, v in values.items()}
        out[load]["status"] = int(status[i])
    return out


def fit_parallel_damper(values=(3000.0, 4000.0, 5000.0, 6000.0, 8000.0), **kwargs) -> dict:
    """The ``c_p`` that minimises :func:`log_loss` over Table 5's four cases: the scan over
    `values`, refined by a parabola in ``log c_p`` through the best value and its neighbours.

    **Returns:**

    ``{"values", "loss", "c_p", "loss_at_c_p"}``.
    """
    values = np.asarray(values, float)
    loss = log_loss(random_rms(values, **kwargs))
    k = int(np.clip(np.argmin(loss), 1, len(values) - 2))
    x = np.log(values[k - 1:k + 2])
    a, b, _ = np.polyfit(x, loss[k - 1:k + 2], 2)
    best = float(np.exp(-b / (2 * a))) if a > 0 else float(values[np.argmin(loss)])
    final = float(log_loss(random_rms([best], **kwargs))[0])
    return dict(values=values.tolist(), loss=loss.tolist(), c_p=best, loss_at_c_p=final)


def damped_reproduction(c_p: float, *, seed: int = 0, duration: float = 10.0) -> dict:
    """Tables 4 and 5 (and case 3h) with both methods at the parallel damper ``c_p``.

    **Returns:**

    ``{"table4": {load: {method: {indicator: PTP}}}, "table5": {case: {method: {...}}},
    "status": ...}``; errors are ``|classical − integrated| / |integrated|``.
    """
    out = dict(c_p=float(c_p), table4={}, table5={}, status5={}, t_final5={})
    for method in ("integrated", "classical"):
        for load, vals in pulse_ptp(c_p, method=method).items():
            out["table4"].setdefault(load, {})[method] = vals
        r = random_rms([c_p], cases=tuple(CASES), seed=seed, duration=duration, method=method)
        for case, vals in r["values"].items():
            out["table5"].setdefault(case, {})[method] = {k: float(v[0]) for k, v in
                                                          vals.items()}
            out["status5"].setdefault(case, {})[method] = int(r["status"][case][0])
            out["t_final5"].setdefault(case, {})[method] = float(r["t_final"][case][0])
    return out


def random_rms_seeds(c_p: float, seeds=tuple(range(8)), *, cases=tuple(CASES),
                     duration: float = 10.0, method: str = "integrated") -> dict:
    """RMS indicators at one ``c_p`` over several road seeds (one lockstep batch per case).

    **Returns:**

    ``{"values": {case: {indicator: array over seeds}}, "status": {case: array}}``.
    """
    out = dict(values={}, status={})
    for case in cases:
        c = CASES[case]
        p = shimmy.ShimmyParams.for_load(c["load"], v=c["v"], c_p=float(c_p))
        roads = [shimmy.random_road(jax.random.key(seed), c["road_class"], params=p,
                                    duration=duration) for seed in seeds]
        values, status, _ = run_method([p] * len(roads), roads, t1=roads[0].duration,
                                       method=method, statistic="rms")
        out["values"][case], out["status"][case] = values, status
    return out


_ORDER = ("BA", "SWS_L", "SWS_R", "DTL_L", "DTL_R", "theta1", "theta2", "theta3", "BRAA")


def case_label(case) -> str:
    """A random-road case in words, e.g. ``"class A, 30 m/s, no load"`` (:data:`CASES`)."""
    c = CASES[case]
    load = "no load" if c["load"] == "none" else f"{c['load']} load"
    return f"class {c['road_class']}, {c['v']:g} m/s, {load}"


def _error(integrated, classical):
    return abs(classical - integrated) / abs(integrated)


def damped_markdown(rep: dict, printed: dict | None = None) -> str:
    """Tables 4 and 5 of :func:`damped_reproduction` beside the paper's (and, for Table 5, the
    printed model's integrated RMS from `printed`, a :func:`random_rms` result at ``c_p = 0``)."""
    lines = [f"### Table 4 (pulse, PTP) with c_p = {rep['c_p']:.0f} N·s/m", ""]
    for load, t in rep["table4"].items():
        paper = shimmy.TABLE4[load]
        lines += [f"#### {load} load (status {t['integrated']['status']}/"
                  f"{t['classical']['status']})", "",
                  "| Indicator | Integrated | Classical | Error | Paper integrated | Paper "
                  "error |", "|---|---:|---:|---:|---:|---:|"]
        for k in _ORDER:
            i, c = t["integrated"][k], t["classical"][k]
            lines.append(f"| {k} | {i:.4g} | {c:.4g} | {100 * _error(i, c):.2f} % | "
                         f"{paper[k][0]:.4g} | {100 * paper[k][2]:.2f} % |")
        lines.append("")
    lines += [f"### Table 5 (random, RMS) with c_p = {rep['c_p']:.0f} N·s/m", ""]
    for case, t in rep["table5"].items():
        paper = shimmy.TABLE5.get(case)
        st = rep["status5"][case]
        lines += [f"#### case ({case}) {case_label(case)}; status {st['integrated']}/"
                  f"{st['classical']}", "",
                  "| Indicator | Integrated | Classical | Error | Printed model integrated | "
                  "Paper integrated | Paper error |", "|---|---:|---:|---:|---:|---:|---:|"]
        for k in _ORDER:
            i, c = t["integrated"][k], t["classical"][k]
            p0 = (f"{float(printed['values'][case][k][0]):.4g}"
                  if printed and case in printed["values"] else "—")
            pi = f"{paper[k][0]:.4g}" if paper else "—"
            pe = f"{100 * paper[k][2]:.2f} %" if paper else "—"
            lines.append(f"| {k} | {i:.4g} | {c:.4g} | {100 * _error(i, c):.2f} % | {p0} | "
                         f"{pi} | {pe} |")
        lines.append("")
    return "\n".join(lines)


def damped_report(out: str, *, values=(4000.0, 5000.0, 6000.0, 8000.0), seed: int = 0,
                  progress: bool = False) -> dict:
    """Fit ``c_p`` (:func:`fit_parallel_damper`), rerun Tables 4-5 with it
    (:func:`damped_reproduction`) and write ``damped_variant.json``/``.md`` into `out`
    (atomically); `progress` announces each of the three phases on stderr.

    **Returns:**

    The report (what the JSON holds).
    """
    os.makedirs(out, exist_ok=True)
    phases = Phases("memjax stability --damped-variant", 3, progress)
    with phases(f"fit of c_p to Table 5 ({len(values)} values)"):
        fit = fit_parallel_damper(values, seed=seed)
    with phases(f"Tables 4-5 with c_p = {fit['c_p']:.0f} N·s/m"):
        rep = damped_reproduction(fit["c_p"], seed=seed)
    with phases("Table 5 of the printed model (c_p = 0)"):
        printed = random_rms([0.0], seed=seed)
    rep["fit"] = fit
    write_json(Path(out) / "damped_variant.json", rep)
    write_text(Path(out) / "damped_variant.md", damped_markdown(rep, printed))
    return rep
