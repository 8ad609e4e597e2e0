"""``memjax reproduce``: Tables 4-5 and Figures 8 and 10 of the paper (Section 6.3), both methods.

What is run (all with the documented defaults of :class:`~memjax.models.shimmy.ShimmyParams`):

- **Table 4** (pulse of eq 79, v = 10 m/s, PTP over the whole run): the three load cases, one
  ``jax.vmap`` call per method (the loads differ only in ``m_b``, which is data).
- **Table 5** (random road of eq 80, RMS over the whole run): the four cases of
  :data:`~memjax.models.shimmy.TABLE5_CASES`, plus the half load at class B, 30 m/s, which the
  paper shows only in Fig 13 (load rates 0, 0.5, 1); one ``jax.vmap`` call per method. The roads
  of all cases come from the same key (common random numbers: each case sees the same noise ε,
  so the class A road is exactly half the class B road at the same speed, and the comparisons of
  Figs 11-13 are not blurred by road-to-road scatter). The paper gives no seed.

Each case is compared over the time both methods reached: if one run stops (e.g. the
mem-inerter stroke limit), both statistics are taken over ``[0, t_stop − 10 ms]`` (the samples
of the failing step are left out) and the table says so; the run never crashes the job. Every
output file is written atomically (temporary file and ``os.replace``) as soon as its data
exist, so a later failure loses nothing already written.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import platform
import time
from collections.abc import Callable
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ...models.shimmy import (
    INDICATORS,
    TABLE4,
    TABLE5,
    TABLE5_CASES,
    ShimmyParams,
    indicator_values,
    liftoff_fraction,
    peak_stroke,
    pulse_road,
    random_road,
    relative_error,
    system_for,
    time_series,
)
from ...models.shimmy import simulate_shimmy as _simulate_shimmy
from .._atomic import atomic_write, write_json, write_text

#: The load cases of Table 4, in order.
LOADS = ("none", "half", "full")
#: Conditions of the random-road runs: the four cases of Table 5 and the half load of Fig 13.
RANDOM_CASES = {**{str(k): v for k, v in TABLE5_CASES.items()},
                "3h": {"road_class": "B", "v": 30.0, "load": "half"}}
#: Seed of the random roads (not given by the paper); all cases share it (see module docstring).
ROAD_SEED = 0
#: Save interval of all runs [s] (the statistics are taken over these samples).
SAVE_DT = 1e-3
#: Road seeds of the seed-median table of Table 5 (full run only): RMS errors over 10 s scatter
#: from road to road, so the trends of Figs 11-13 are judged on the median over these roads.
MEDIAN_SEEDS = tuple(range(8))
#: When a run stops early, the statistics of both methods end this long before the stop [s].
STOP_MARGIN = 0.01
#: Horizons of ``--quick`` [s]: a smoke test, not a result.
QUICK_PULSE_DURATION = 2.0
QUICK_RANDOM_DURATION = 2.0

UNITS = {"BA": "m/s²", "SWS_L": "m", "SWS_R": "m", "DTL_L": "kN", "DTL_R": "kN",
         "theta1": "rad", "theta2": "rad", "theta3": "rad", "BRAA": "rad/s²"}
LABELS = {"BA": "BA", "SWS_L": "SWS_L", "SWS_R": "SWS_R", "DTL_L": "DTL_L", "DTL_R": "DTL_R",
          "theta1": "θ1", "theta2": "θ2", "theta3": "θ3", "BRAA": "BRAA"}
METHODS = ("integrated", "classical")


# --------------------------------------------------------------------------------------------
# Runs


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """Both methods on one case (numpy values, one batch member).

    **Fields:**

    - `name`: case label (``"none"``, ``"half"``, ``"full"`` or ``"1"`` ... ``"4"``, ``"3h"``).
    - `statistic`: ``"ptp"`` or ``"rms"``.
    - `integrated`, `classical`, `error`: ``{indicator: float}``; the relative error is
      ``|classical − integrated| / |integrated|``.
    - `status`, `message`, `t_final`: per method.
    - `window_end`: end of the common window of the statistics [s]: ``t1``, or
      :data:`STOP_MARGIN` before the earlier stop if a run stopped.
    - `liftoff`: per method, fraction of samples in the window with ``F_z ≤ 0``,
      ``(left, right)``.
    - `peak_stroke`: per method, largest mem-inerter stroke in the window [m],
      ``(left, right)``.
    - `num_steps`: per method.
    - `series`: ``{method: {indicator: (T,) array}}`` and ``"t"``, or ``None``.
    """

    name: str
    statistic: str
    integrated: dict
    classical: dict
    error: dict
    status: dict
    message: dict
    t_final: dict
    window_end: float
    liftoff: dict
    peak_stroke: dict
    num_steps: dict
    series: dict | None = None

    @property
    def ok(self) -> bool:
        """Both methods reached the end of the run."""
        return all(code == 0 for code in self.status.values())


def _stack(trees):
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *trees)


@eqx.filter_jit
def _run_batch(params, roads, ts, t1, method):
    def one(p, road):
        return _simulate_shimmy(p, road, method=method, t1=t1, ts=ts)

    return jax.vmap(one)(params, roads)


@eqx.filter_jit
def _evaluate_batch(sol_i, sol_c, params, roads, statistic):
    def one(si, sc, p, road):
        end = jnp.minimum(si.t_final, sc.t_final)
        # A stopped run's last step may have crossed the stroke limit, and the samples inside
        # that step are interpolated from it: leave out the last STOP_MARGIN before the stop.
        end = jnp.where((si.status == 0) & (sc.status == 0), end, end - STOP_MARGIN)
        window = (jnp.zeros_like(end), end)
        out = {"window_end": end}
        for method, sol in (("integrated", si), ("classical", sc)):
            out[method] = indicator_values(sol, p, road, statistic, window)
            out[method + "_liftoff"] = liftoff_fraction(sol, p, road, window)
            out[method + "_stroke"] = peak_stroke(sol, p, window)
            out[method + "_series"] = time_series(sol, p, road)
        return out

    return jax.vmap(one)(sol_i, sol_c, params, roads)


def run_cases(names, params, roads, *, t1: float, statistic: str, save_dt: float = SAVE_DT,
              keep_series=(), on_method: Callable[[str], None] | None = None) -> dict:
    """Run cases that share shapes with both methods, one ``jax.vmap`` call per method.

    **Arguments:**

    - `names`: case labels.
    - `params`, `roads`: one :class:`ShimmyParams` and one road per case (same road type and
      shapes, same static fields).
    - `t1`: end time [s] (concrete).
    - `statistic`: ``"ptp"`` or ``"rms"``.
    - `save_dt`: save interval [s].
    - `keep_series`: names of the cases whose time series are kept (for figures).
    - `on_method`: called with the method name after each batched run (progress).

    **Returns:**

    ``{name: CaseResult}``.
    """
    for method in METHODS:
        system_for(method)  # build (and cache) the systems outside any trace
    ts = jnp.linspace(0.0, t1, int(round(t1 / save_dt)) + 1)
    batch_params, batch_roads = _stack(params), _stack(roads)
    sols = {}
    for method in METHODS:
        sols[method] = _run_batch(batch_params, batch_roads, ts, t1, method)
        jax.block_until_ready(sols[method].status)
        if on_method is not None:
            on_method(method)
    ev = jax.device_get(_evaluate_batch(sols["integrated"], sols["classical"], batch_params,
                                        batch_roads, statistic))
    codes = {m: np.asarray(jax.device_get(sols[m].status)) for m in METHODS}
    t_final = {m: np.asarray(jax.device_get(sols[m].t_final)) for m in METHODS}
    steps = {m: np.asarray(jax.device_get(sols[m].num_steps)) for m in METHODS}
    messages = sols["integrated"].messages
    results = {}
    for i, name in enumerate(names):
        vi = {k: float(ev["integrated"][k][i]) for k in INDICATORS}
        vc = {k: float(ev["classical"][k][i]) for k in INDICATORS}
        series = None
        if name in keep_series:
            series = {"t": np.asarray(ts)}
            for m in METHODS:
                series[m] = {k: np.asarray(ev[m + "_series"][k][i]) for k in INDICATORS}
        results[name] = CaseResult(
            name=name, statistic=statistic, integrated=vi, classical=vc,
            error={k: float(relative_error(vc[k], vi[k])) for k in INDICATORS},
            status={m: int(codes[m][i]) for m in METHODS},
            message={m: messages[int(codes[m][i])] for m in METHODS},
            t_final={m: float(t_final[m][i]) for m in METHODS},
            window_end=float(ev["window_end"][i]),
            liftoff={m: [float(x) for x in ev[m + "_liftoff"][i]] for m in METHODS},
            peak_stroke={m: [float(x) for x in ev[m + "_stroke"][i]] for m in METHODS},
            num_steps={m: int(steps[m][i]) for m in METHODS}, series=series)
    return results


def pulse_cases(*, duration: float | None = None, keep_series=("none",), on_method=None,
                **overrides) -> dict:
    """The three load cases of Table 4 under the pulse of eq 79, both methods.

    **Arguments:**

    - `duration`: run length and PTP window [s] (default ``pulse_duration``, 5 s).
    - `keep_series`, `on_method`: see :func:`run_cases`.
    - `overrides`: passed to :meth:`ShimmyParams.for_load` (e.g. ``pulse_length=2.0``).

    **Returns:**

    ``{load: CaseResult}``.
    """
    params = [ShimmyParams.for_load(load, **overrides) for load in LOADS]
    t1 = float(params[0].pulse_duration) if duration is None else float(duration)
    roads = [pulse_road(p) for p in params]
    return run_cases(LOADS, params, roads, t1=t1, statistic="ptp", keep_series=keep_series,
                     on_method=on_method)


def random_cases(cases=None, *, duration: float | None = None, seed: int = ROAD_SEED,
                 keep_series=("2",), on_method=None, **overrides) -> dict:
    """Random-road cases (Table 5 and the half load of Fig 13), both methods.

    **Arguments:**

    - `cases`: labels of :data:`RANDOM_CASES` (default all).
    - `duration`: run length and RMS window [s] (default ``random_duration``, 10 s).
    - `seed`: key of the road noise, shared by all cases.
    - `keep_series`, `on_method`: see :func:`run_cases`.
    - `overrides`: passed to :meth:`ShimmyParams.for_load`.

    **Returns:**

    ``{case: CaseResult}``.
    """
    names = tuple(RANDOM_CASES) if cases is None else tuple(cases)
    params, roads = [], []
    for name in names:
        c = RANDOM_CASES[name]
        p = ShimmyParams.for_load(c["load"], **{"v": c["v"], **overrides})
        params.append(p)
        roads.append(random_road(jax.random.key(seed), c["road_class"], params=p,
                                 duration=duration))
    t1 = roads[0].duration
    return run_cases(names, params, roads, t1=t1, statistic="rms", keep_series=keep_series,
                     on_method=on_method)


# --------------------------------------------------------------------------------------------
# Output


def _fmt(x: float, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.2f} %"


def _status_note(r: CaseResult) -> str:
    if r.ok:
        return "both runs reached the end"
    parts = [f"{m}: {r.message[m]} at t = {r.t_final[m]:.3f} s" for m in METHODS
             if r.status[m] != 0]
    return "; ".join(parts) + f" — statistics over the common window [0, {r.window_end:.3f}] s"


#: Columns of a table row; values in the row's unit, errors as fractions (0.05 = 5 %; the
#: Markdown tables print them in per cent).
HEADER = ("indicator", "unit", "integrated", "classical", "error (fraction)",
          "paper integrated", "paper classical", "paper error (fraction)")


def table_rows(r: CaseResult, paper: dict | None):
    """Rows ``HEADER`` of one case beside the paper's values (``None`` where it has none)."""
    for k in INDICATORS:
        pi, pc, pe = paper[k] if paper is not None else (None, None, None)
        yield (k, UNITS[k], r.integrated[k], r.classical[k], r.error[k], pi, pc, pe)


def _csv(table: str, results: dict, paper: dict, label: Callable[[str], str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(("table", "case", "condition") + HEADER
               + ("status integrated", "status classical", "window end [s]"))
    for name, r in results.items():
        for row in table_rows(r, paper.get(name)):
            w.writerow((table, name, label(name)) + tuple("" if v is None else v for v in row)
                       + (r.message["integrated"], r.message["classical"], r.window_end))
    return buf.getvalue()


def _markdown(title: str, results: dict, paper: dict, label: Callable[[str], str],
              statistic: str) -> str:
    lines = [f"## {title}", ""]
    for name, r in results.items():
        lines += [f"### {label(name)}", "",
                  "| Indicator | Unit | Integrated | Classical | Error | Paper integrated "
                  "| Paper classical | Paper error |",
                  "|---|---|---:|---:|---:|---:|---:|---:|"]
        for k, unit, vi, vc, e, pi, pc, pe in table_rows(r, paper.get(name)):
            lines.append(f"| {LABELS[k]} | {unit} | {_fmt(vi)} | {_fmt(vc)} | {_pct(e)} | "
                         f"{_fmt(pi) if pi is not None else '—'} | "
                         f"{_fmt(pc) if pc is not None else '—'} | "
                         f"{_pct(pe) if pe is not None else '—'} |")
        lift = ", ".join(f"{m} {100 * r.liftoff[m][0]:.1f} % / {100 * r.liftoff[m][1]:.1f} %"
                         for m in METHODS)
        stroke = ", ".join(f"{m} {1e3 * r.peak_stroke[m][0]:.1f} / {1e3 * r.peak_stroke[m][1]:.1f}"
                           for m in METHODS)
        lines += ["", f"{statistic.upper()} over the run; status: {_status_note(r)}. "
                  f"Lift-off fraction (left / right): {lift}. Peak mem-inerter stroke "
                  f"(left / right, mm; limit w/2 = 50 mm): {stroke}.", ""]
    return "\n".join(lines)


def _load_label(load: str) -> str:
    from ...models.shimmy import SPRUNG_MASS

    return {"none": "No load", "half": "Half load", "full": "Full load"}[load] + (
        f" (m_b = {SPRUNG_MASS[load]:.0f} kg)")


def _case_label(case: str) -> str:
    c = RANDOM_CASES[case]
    load = {"none": "no load", "half": "half load", "full": "full load"}[c["load"]]
    extra = " — not in Table 5 (Fig 13's load rate 0.5)" if case not in {
        str(k) for k in TABLE5} else ""
    return f"Case ({case}): class {c['road_class']}, v = {c['v']:.0f} m/s, {load}{extra}"


def _figure(path: Path, case: CaseResult, title: str) -> Path:
    """The nine indicator signals of one case by both methods. A run that stopped is drawn up
    to the end of the statistics window (:data:`STOP_MARGIN` before its stop: the tables'
    window), a dotted line marks where it stopped, the title says why, and the part after the
    window is shaded; a run that reached the end is drawn whole."""
    from matplotlib.figure import Figure  # no pyplot: no global backend state, Agg canvas

    series = case.series

    fig = Figure(figsize=(13, 10), layout="constrained")
    axes = fig.subplots(3, 3, sharex=True)
    t = series["t"]
    styles = {"integrated": dict(color="tab:blue", lw=1.2, label="integrated Lagrangian"),
              "classical": dict(color="tab:red", lw=1.0, ls="--", label="Lagrangian (classical)")}
    stops = {m: case.t_final[m] for m in METHODS if case.status[m] != 0}
    for ax, k, tag in zip(axes.flat, INDICATORS, "abcdefghi", strict=True):
        for m in METHODS:
            shown = t <= case.window_end if m in stops else np.ones(t.shape, bool)
            ax.plot(t, np.where(shown, series[m][k], np.nan), **styles[m])
        for m, t_stop in stops.items():
            ax.axvline(t_stop, color=styles[m]["color"], lw=0.8, ls=":")
        if stops:
            ax.axvspan(case.window_end, t[-1], color="0.9", zorder=0)
        ax.set_title(f"({tag}) {LABELS[k]}")
        ax.set_ylabel(UNITS[k])
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    axes.flat[0].legend(loc="best", fontsize=8)
    if stops:
        title += "\n" + "; ".join(f"{m} run stopped at t = {t_stop:.3f} s ({case.message[m]}), "
                                   "dotted line" for m, t_stop in stops.items())
        title += f"; statistics window [0, {case.window_end:.3f}] s, shaded after it"
    fig.suptitle(title)

    def write(tmp):
        fig.savefig(tmp, format="png", dpi=110)

    atomic_write(Path(path), write)
    return Path(path)


def _error_range(results: dict) -> list:
    errors = [e for r in results.values() for e in r.error.values() if math.isfinite(e)]
    return [min(errors), max(errors)] if errors else [None, None]


def _case_json(r: CaseResult) -> dict:
    d = dataclasses.asdict(r)
    d.pop("series")
    return d


def _tqdm(total, enabled):
    from tqdm.auto import tqdm

    return tqdm(total=total, unit="run", desc="memjax reproduce", disable=not enabled)


_UP = ("BA", "SWS_L", "SWS_R", "DTL_L", "DTL_R", "BRAA")
#: The paper's trend claims: ``(claim, source, what, cases, {indicator: direction})``.
#: Directions: ``"up"`` (increasing along `cases`), ``"down"``, ``"up-down"`` (rises, then falls).
TREND_CLAIMS = (
    ("b", "pulse", "Fig 9 / Table 4: PTP error vs load (no, half, full), pulse", LOADS,
     {**{k: "up" for k in INDICATORS}, "DTL_L": "down", "DTL_R": "down"}),
    ("c", "random", "Fig 11: RMS error, class A → B (cases 1 → 3; 30 m/s, no load)", ("1", "3"),
     {k: "up" for k in INDICATORS}),
    ("d", "random", "Fig 12: RMS error, 20 → 30 m/s (cases 2 → 3; class B, no load)",
     ("2", "3"), {k: "up" for k in INDICATORS}),
    ("e", "random", "Fig 13: RMS error vs load 0, 0.5, 1 (cases 3 → 3h → 4; class B, 30 m/s)",
     ("3", "3h", "4"), {**{k: "up" for k in _UP}, "theta1": "down", "theta2": "up-down",
                        "theta3": "down"}),
)


def _holds(values, direction):
    v = [x for x in values if x is not None]
    if len(v) < 2 or (direction == "up-down" and len(v) < 3):
        return None
    if direction == "up":
        return all(a < b for a, b in zip(v, v[1:]))
    if direction == "down":
        return all(a > b for a, b in zip(v, v[1:]))
    return v[0] < v[1] > v[2]


def trend_verdicts(pulse_errors: dict, random_errors: dict) -> list:
    """Each trend claim of Section 6.3, per indicator, on the given errors.

    **Arguments:**

    - `pulse_errors`: ``{load: {indicator: error}}`` (Table 4 cases).
    - `random_errors`: ``{case: {indicator: error}}`` (Table 5 cases and ``"3h"``).

    **Returns:**

    A list of ``{claim, what, indicator, direction, cases, ours, holds, paper, paper_holds}``;
    ``paper`` has ``None`` where the paper prints no value (the half load of Fig 13).
    """
    rows = []
    for claim, source, what, cases, directions in TREND_CLAIMS:
        ours_by_case = pulse_errors if source == "pulse" else random_errors
        for k, direction in directions.items():
            ours = [ours_by_case[c][k] for c in cases]
            if source == "pulse":
                paper = [TABLE4[c][k][2] for c in cases]
            else:
                paper = [TABLE5[int(c)][k][2] if c.isdigit() else None for c in cases]
            rows.append({"claim": claim, "what": what, "indicator": k, "direction": direction,
                         "cases": list(cases), "ours": ours, "holds": _holds(ours, direction),
                         "paper": paper, "paper_holds": _holds(paper, direction)})
    return rows


def _trends_markdown(rows, random_source: str, ranges: dict) -> str:
    def pct(v):
        if v is None:
            return "—"
        return f"{100 * v:.1e}" if 0 < abs(100 * v) < 0.01 else f"{100 * v:.2f}"

    def seq(values):
        return " → ".join(pct(v) for v in values)

    def yes(h):
        return "—" if h is None else ("yes" if h else "**no**")

    lines = ["## The paper's claims on this run", "",
             "Claim (a), size of the errors (min-max over all indicators and cases):", "",
             "| excitation | ours | paper |", "|---|---:|---:|"]
    for name, (ours, paper) in ranges.items():
        lines.append(f"| {name} | {_pct(ours[0])} - {_pct(ours[1])} | "
                     f"{_pct(paper[0])} - {_pct(paper[1])} |")
    lines += ["", f"Trend claims (errors in %; random-road errors: {random_source}):", ""]
    for claim, _, what, _, _ in TREND_CLAIMS:
        lines += [f"### ({claim}) {what}", "",
                  "| indicator | claimed | ours | holds | paper | holds in paper |",
                  "|---|---|---|---|---|---|"]
        for r in rows:
            if r["claim"] == claim:
                lines.append(f"| {LABELS[r['indicator']]} | {r['direction']} | {seq(r['ours'])} "
                             f"| {yes(r['holds'])} | {seq(r['paper'])} | "
                             f"{yes(r['paper_holds'])} |")
        lines.append("")
    return "\n".join(lines)


def _median_markdown(median: dict, spread: dict, complete: dict, seeds) -> str:
    lines = [f"## Table 5 errors: median over {len(seeds)} road seeds "
             f"({seeds[0]}-{seeds[-1]}), min-max in brackets", "",
             "| case | " + " | ".join(LABELS[k] for k in INDICATORS) + " | runs complete |",
             "|---|" + "---:|" * len(INDICATORS) + "---:|"]
    for case in median:
        cells = [f"{100 * median[case][k]:.2f} ({100 * spread[case][k][0]:.1f}-"
                 f"{100 * spread[case][k][1]:.1f})" for k in INDICATORS]
        lines.append(f"| ({case}) | " + " | ".join(cells) + f" | {complete[case]}/{len(seeds)} |")
        if case.isdigit():
            lines.append("| paper | " + " | ".join(
                f"{100 * TABLE5[int(case)][k][2]:.2f}" for k in INDICATORS) + " | |")
    lines += ["", "A run is complete when both methods reached the end; otherwise the errors "
              "are over the common window before the earlier stop (see table5.md).", ""]
    return "\n".join(lines)


def reproduce(out="reproduce_out", quick: bool = False, progress: bool = True,
              *, seed: int = ROAD_SEED) -> dict:
    """Reproduce Tables 4-5 and Figures 8 and 10 (both methods) into the folder `out`.

    Writes, each as soon as it is computed: ``table4.csv``/``.md`` (pulse, PTP),
    ``fig8_pulse_no_load.png``, ``table5.csv``/``.md`` (random roads, RMS; with the half-load
    case of Fig 13), ``fig10_random_case2.png``, ``table5_median.md`` (the errors over the
    road seeds :data:`MEDIAN_SEEDS`; full run only), ``trends.md`` (each claim of Section 6.3
    checked on these numbers) and ``summary.json`` (settings, run status, lift-off fractions,
    peak strokes, error ranges, trend verdicts, timings; updated after every stage).

    **Arguments:**

    - `out`: output folder (created).
    - `quick`: 2 s horizons instead of 5 s (pulse) and 10 s (random): a smoke test only.
    - `progress`: show a tqdm bar over the runs (16, and 70 more for the seed median).
    - `seed`: key of the random roads (shared by all random cases).

    **Returns:**

    The summary (what ``summary.json`` holds).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    defaults = ShimmyParams()
    pulse_t = QUICK_PULSE_DURATION if quick else float(defaults.pulse_duration)
    random_t = QUICK_RANDOM_DURATION if quick else float(defaults.random_duration)
    summary = {
        "what": "memjax reproduction of the paper's Tables 4-5 (Section 6.3), both methods",
        "quick": quick,
        "settings": {
            "pulse_duration_s": pulse_t, "random_duration_s": random_t, "save_dt_s": SAVE_DT,
            "road_seed": seed, "random_cases": RANDOM_CASES,
            "parameters": {f.name: _param_value(getattr(defaults, f.name))
                           for f in dataclasses.fields(defaults)
                           if f.name not in ("meminerter", "tire")},
        },
        "environment": {"python": platform.python_version(), "jax": jax.__version__,
                        "backend": jax.default_backend()},
        "stages_completed": [], "elapsed_s": {}, "files": [],
    }
    start = time.perf_counter()
    summary_path = out / "summary.json"

    def record(stage, files):
        summary["stages_completed"].append(stage)
        summary["elapsed_s"][stage] = round(time.perf_counter() - start, 2)
        summary["files"] += [str(Path(f).name) for f in files]
        write_json(summary_path, summary)

    seeds = () if quick else tuple(x for x in MEDIAN_SEEDS if x != seed)
    bar = _tqdm(2 * len(LOADS) + 2 * len(RANDOM_CASES) * (1 + len(seeds)), progress)
    try:
        def step(n, stage):
            def update(method):
                bar.set_postfix_str(f"{stage} {method}")
                bar.update(n)
            return update

        bar.set_postfix_str("pulse (compiling)")
        pulse = pulse_cases(duration=pulse_t, on_method=step(len(LOADS), "pulse"))
        files = [write_text(out / "table4.csv", _csv("4", pulse, TABLE4, _load_label)),
                 write_text(out / "table4.md", _markdown(
                     f"Table 4: PTP under the pulse of eq 79 (v = 10 m/s, {pulse_t:g} s)",
                     pulse, TABLE4, _load_label, "ptp")),
                 _figure(out / "fig8_pulse_no_load.png", pulse["none"],
                         "Fig 8 style: pulse excitation, no load (memjax, default parameters)")]
        summary["table4"] = {k: _case_json(r) for k, r in pulse.items()}
        summary["table4_error_range"] = _error_range(pulse)
        summary["paper_table4_error_range"] = [0.0607, 0.2454]
        record("pulse", files)

        bar.set_postfix_str("random roads (compiling)")
        rnd = random_cases(duration=random_t, seed=seed,
                           on_method=step(len(RANDOM_CASES), "random"))
        paper5 = {str(k): v for k, v in TABLE5.items()}
        files = [write_text(out / "table5.csv", _csv("5", rnd, paper5, _case_label)),
                 write_text(out / "table5.md", _markdown(
                     f"Table 5: RMS under the random road of eq 80 ({random_t:g} s, "
                     f"seed {seed})", rnd, paper5, _case_label, "rms")),
                 _figure(out / "fig10_random_case2.png", rnd["2"],
                         "Fig 10 style: random road, case (2) class B, 20 m/s, no load "
                         "(memjax, default parameters)")]
        summary["table5"] = {k: _case_json(r) for k, r in rnd.items()}
        summary["table5_error_range"] = _error_range(
            {k: r for k, r in rnd.items() if k in paper5})
        summary["paper_table5_error_range"] = [0.0517, 0.1723]
        record("random", files)

        # Trend verdicts; in a full run on the median over several roads.
        per_seed = {seed: rnd}
        for other in seeds:
            bar.set_postfix_str(f"random roads, seed {other}")
            per_seed[other] = random_cases(duration=random_t, seed=other, keep_series=(),
                                           on_method=step(len(RANDOM_CASES), f"seed {other}"))
        used = sorted(per_seed)
        median = {c: {k: float(np.median([per_seed[x][c].error[k] for x in used]))
                      for k in INDICATORS} for c in RANDOM_CASES}
        spread = {c: {k: [min(per_seed[x][c].error[k] for x in used),
                          max(per_seed[x][c].error[k] for x in used)] for k in INDICATORS}
                  for c in RANDOM_CASES}
        complete = {c: sum(per_seed[x][c].ok for x in used) for c in RANDOM_CASES}
        files = []
        if len(used) > 1:
            files.append(write_text(out / "table5_median.md",
                                    _median_markdown(median, spread, complete, used)))
            summary["table5_median"] = {"seeds": used, "median": median, "min_max": spread,
                                        "complete": complete}
        source = (f"median over road seeds {used[0]}-{used[-1]}" if len(used) > 1
                  else f"road seed {seed}")
        rows = trend_verdicts({c: r.error for c, r in pulse.items()}, median)
        ranges = {"pulse (Table 4)": (summary["table4_error_range"],
                                      summary["paper_table4_error_range"]),
                  f"random (Table 5, {source})": (
                      _error_range({c: dataclasses.replace(rnd[c], error=median[c])
                                    for c in median if c.isdigit()}),
                      summary["paper_table5_error_range"])}
        files.append(write_text(out / "trends.md", _trends_markdown(rows, source,
                                                                     ranges)))
        summary["trends"] = {"random_errors": source, "rows": rows}
        record("trends", files)
    except BaseException as exc:
        summary["failed"] = f"{type(exc).__name__}: {exc}"
        write_json(summary_path, summary)
        raise
    finally:
        bar.close()
    summary["elapsed_s"]["total"] = round(time.perf_counter() - start, 2)
    write_json(summary_path, summary)
    return summary


def _param_value(v):
    if isinstance(v, bool):
        return v
    return np.asarray(v).tolist()
