"""Reporting the reproduction: tables (CSV and Markdown) beside the paper's values, figures,
and the JSON form of a case."""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ...models.shimmy import INDICATORS, TABLE5
from ...studies.internal import save_figure
from ._cases import LABELS, METHODS, RANDOM_CASES, UNITS, CaseResult


def _fmt(x: float, digits: int = 4) -> str:
    if x is None or not math.isfinite(x):
        return "n/a"
    return f"{x:.{digits}g}" if abs(x) >= 1e-3 or x == 0 else f"{x:.3e}"


def _pct(x: float) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.2f} %"


def stop_time(r: CaseResult) -> float | None:
    """When the earlier of the case's stopped runs stopped [s] (``None`` if both reached the
    end)."""
    stops = [r.t_final[m] for m in METHODS if r.status[m] != 0]
    return min(stops) if stops else None


def stopped_cases(results: dict) -> dict:
    """``{case: {"t_stop", "window_end", "runs": {method: message}}}`` of the cases where a run
    stopped (left the model's domain or failed): their values cover only the valid window
    ``[0, window_end]`` and are kept out of the headline error range."""
    return {name: {"t_stop": stop_time(r), "window_end": r.window_end,
                   "runs": {m: r.message[m] for m in METHODS if r.status[m] != 0}}
            for name, r in results.items() if not r.ok}


def _stopped_mark(r: CaseResult) -> str:
    return f"stopped at t = {stop_time(r):.3f} s"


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
               + ("status integrated", "status classical", "window end [s]", "complete",
                  "stopped at [s]"))
    for name, r in results.items():
        stop = stop_time(r)
        for row in table_rows(r, paper.get(name)):
            w.writerow((table, name, label(name)) + tuple("" if v is None else v for v in row)
                       + (r.message["integrated"], r.message["classical"], r.window_end,
                          "yes" if r.ok else "no", "" if stop is None else stop))
    return buf.getvalue()


def _markdown(title: str, results: dict, paper: dict, label: Callable[[str], str],
              statistic: str) -> str:
    lines = [f"## {title}", ""]
    for name, r in results.items():
        heading = f"### {label(name)}"
        if not r.ok:
            heading += f" — {_stopped_mark(r)}"
        lines += [heading, ""]
        if not r.ok:
            lines += [f"**{_stopped_mark(r).capitalize()}** ({_status_note(r)}). The values "
                      f"marked † are over that valid window only, not over the whole run, "
                      f"and are left out of the headline error range.", ""]
        lines += ["| Indicator | Unit | Integrated | Classical | Error | Paper integrated "
                  "| Paper classical | Paper error |",
                  "|---|---|---:|---:|---:|---:|---:|---:|"]
        mark = "" if r.ok else " †"
        for k, unit, vi, vc, e, pi, pc, pe in table_rows(r, paper.get(name)):
            lines.append(f"| {LABELS[k]} | {unit} | {_fmt(vi)}{mark} | {_fmt(vc)}{mark} | "
                         f"{_pct(e)}{mark} | "
                         f"{_fmt(pi) if pi is not None else '—'} | "
                         f"{_fmt(pc) if pc is not None else '—'} | "
                         f"{_pct(pe) if pe is not None else '—'} |")
        lift = ", ".join(f"{m} {100 * r.liftoff[m][0]:.1f} % / {100 * r.liftoff[m][1]:.1f} %"
                         for m in METHODS)
        stroke = ", ".join(f"{m} {1e3 * r.peak_stroke[m][0]:.1f} / {1e3 * r.peak_stroke[m][1]:.1f}"
                           for m in METHODS)
        lowest = "" if r.lowest_stroke is None else "; lowest " + ", ".join(
            f"{m} {1e3 * r.lowest_stroke[m][0]:.1f} / {1e3 * r.lowest_stroke[m][1]:.1f}"
            for m in METHODS)
        over = "the run" if r.ok else f"the valid window [0, {r.window_end:.3f}] s"
        lines += ["", f"{statistic.upper()} over {over}; status: {_status_note(r)}. "
                  f"Lift-off fraction (left / right): {lift}. Mem-inerter stroke in the window "
                  f"(left / right, mm; domain −50 < x < 50 mm): highest {stroke}{lowest}.", ""]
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
        title += "".join(f"\n{m} run stopped at t = {t_stop:.3f} s (dotted line): "
                         f"{case.message[m]}" for m, t_stop in stops.items())
        title += f"\nstatistics window [0, {case.window_end:.3f}] s; shaded after it"
    fig.suptitle(title)
    return save_figure(fig, path, dpi=110)


def _error_range(results: dict) -> list:
    """``[min, max]`` of the errors of the cases where both runs reached the end (a stopped
    case's values cover only its valid window: :func:`stopped_cases` lists those)."""
    errors = [e for r in results.values() if r.ok for e in r.error.values()
              if math.isfinite(e)]
    return [min(errors), max(errors)] if errors else [None, None]


def _case_json(r: CaseResult) -> dict:
    d = dataclasses.asdict(r)
    d.pop("series")
    return d


def _tqdm(total, enabled):
    """The runs' bar, without a rate or an estimate of the end: the runs complete in a few
    blocks (a method's batch at a time), each mostly compilation, so no rate would be honest."""
    from ...studies.internal import tqdm

    return tqdm(total=total, unit="run", desc="memjax reproduce", disable=not enabled,
                bar_format="{desc}: {n_fmt}/{total_fmt} runs |{bar}| {elapsed}{postfix}")
