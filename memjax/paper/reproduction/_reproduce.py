"""``memjax reproduce``: Tables 4-5 and Figures 8 and 10 of the paper (Section 6.3), both methods.

What is run (all with the documented defaults of :class:`~memjax.models.shimmy.ShimmyParams`):

- **Table 4** (pulse of eq 79, v = 10 m/s, PTP over the whole run): the three load cases, one
  compiled adaptive program per method (the loads differ only in ``m_b``, which is data).
- **Table 5** (random road of eq 80, RMS over the whole run): the four cases of
  :data:`~memjax.models.shimmy.TABLE5_CASES`, plus the half load at class B, 30 m/s, which the
  paper shows only in Fig 13 (load rates 0, 0.5, 1). The roads of all cases come from the same
  key (common random numbers: each case sees the same noise ε, so the class A road is exactly
  half the class B road at the same speed, and the comparisons of Figs 11-13 are not blurred by
  road-to-road scatter). The paper gives no seed. In a full run the same cases on the roads of
  the other seeds of :data:`MEDIAN_SEEDS` (for the seed median that the trend verdicts use) run
  in the same lockstep batch: one batch per method for all seeds.

The cases are run by :mod:`._cases`, reported by :mod:`._report` and judged by :mod:`._trends`;
this module puts them together. The two case sets are independent: the random-road cases are
traced, compiled and run from a second thread while the pulse cases are (the compilations,
most of the run, then take both cores; the tables are the same either way). Every output file
is written atomically (temporary file and ``os.replace``) as soon as its data exist, so a
later failure loses nothing already written.
"""

from __future__ import annotations

import dataclasses
import platform
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import jax
import numpy as np

from ...models.shimmy import INDICATORS, TABLE4, TABLE5, ShimmyParams, printed_error_range
from ...studies.internal import write_json, write_text
from ._cases import (
    LABELS,
    LOADS,
    MEDIAN_SEEDS,
    QUICK_PULSE_DURATION,
    QUICK_RANDOM_DURATION,
    RANDOM_CASES,
    ROAD_SEED,
    SAVE_DT,
    pulse_cases,
    random_cases_by_seed,
)
from ._report import (
    _case_json,
    _case_label,
    _csv,
    _error_range,
    _figure,
    _load_label,
    _markdown,
    _tqdm,
    stopped_cases,
)
from ._trends import _trends_markdown, trend_verdicts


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

    A case where a run stopped (a mem-inerter stroke left its domain, −w/2 < x < w/2) is marked
    as stopped in its tables (``table5.md``: "stopped at t = … s" and † on its values, which
    cover only the valid window; the CSV's ``complete``/``stopped at [s]`` columns), listed
    under ``table4_stopped``/``table5_stopped`` of the summary, and left out of the headline
    ``table4_error_range``/``table5_error_range`` (over the cases that ran to the end).

    **Arguments:**

    - `out`: output folder (created).
    - `quick`: 2 s horizons instead of 5 s (pulse) and 10 s (random), Table 5's seed only: a
      smoke test for the test suite. It compiles the same programs as the full run and so
      saves little (docs/reproduction.md), which is why ``memjax reproduce`` does not offer it.
    - `progress`: show a tqdm bar over the runs (16, and 70 more for the seed median).
    - `seed`: key of the random roads (shared by all random cases).

    **Returns:**

    The summary (what ``summary.json`` holds).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan, summary = _plan(quick, seed)
    stages = _Stages(out / "summary.json", summary)
    bar = _tqdm(2 * len(LOADS) + 2 * len(RANDOM_CASES) * len(plan.seeds), progress)
    try:
        bar.set_postfix_str("pulse and random roads (compiling)")
        with ThreadPoolExecutor(max_workers=1) as pool:
            # The road of `seed` (Table 5) and those of the seed median, all in one batch,
            # traced and compiled while the pulse cases are.
            random_runs = pool.submit(
                random_cases_by_seed, plan.seeds, duration=plan.random_t,
                keep_series=[(seed, "2")],
                on_method=_step(bar, len(RANDOM_CASES) * len(plan.seeds), "random"))
            pulse = pulse_cases(duration=plan.pulse_t,
                                on_method=_step(bar, len(LOADS), "pulse"))
            stages.record("pulse", _write_pulse(out, pulse, plan))
            per_seed = random_runs.result()
        stages.record("random", _write_random(out, per_seed[seed], plan))
        stages.record("trends", _write_trends(out, pulse, per_seed, plan))
    except BaseException as exc:
        stages.fail(exc)
        raise
    finally:
        bar.close()
    return stages.finish()


@dataclasses.dataclass(frozen=True)
class _Plan:
    """What a run of :func:`reproduce` does: its horizons and its road seeds (Table 5's
    first, then the seed median's)."""

    seed: int
    pulse_t: float
    random_t: float
    seeds: tuple


def _plan(quick: bool, seed: int) -> tuple[_Plan, dict]:
    """The plan and the summary it starts from (settings and environment)."""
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
    median = () if quick else tuple(x for x in MEDIAN_SEEDS if x != seed)
    return _Plan(seed=seed, pulse_t=pulse_t, random_t=random_t, seeds=(seed, *median)), summary


class _Stages:
    """The summary file, rewritten atomically after every stage with its files and time."""

    def __init__(self, path: Path, summary: dict):
        self.path, self.summary, self.start = path, summary, time.perf_counter()

    def record(self, stage: str, written: tuple[list, dict]) -> None:
        files, entries = written
        self.summary.update(entries)
        self.summary["stages_completed"].append(stage)
        self.summary["elapsed_s"][stage] = round(time.perf_counter() - self.start, 2)
        self.summary["files"] += [str(Path(f).name) for f in files]
        write_json(self.path, self.summary)

    def fail(self, exc: BaseException) -> None:
        self.summary["failed"] = f"{type(exc).__name__}: {exc}"
        write_json(self.path, self.summary)

    def finish(self) -> dict:
        self.summary["elapsed_s"]["total"] = round(time.perf_counter() - self.start, 2)
        write_json(self.path, self.summary)
        return self.summary


def _step(bar, n: int, stage: str):
    """The progress callback of one stage's batched runs (one call per method)."""
    def update(method):
        bar.set_postfix_str(f"{stage} {method}")
        bar.update(n)
    return update


def _write_pulse(out: Path, pulse: dict, plan: _Plan):
    """Table 4 and Fig 8: the files and the summary's entries."""
    files = [write_text(out / "table4.csv", _csv("4", pulse, TABLE4, _load_label)),
             write_text(out / "table4.md", _markdown(
                 f"Table 4: PTP under the pulse of eq 79 (v = 10 m/s, {plan.pulse_t:g} s)",
                 pulse, TABLE4, _load_label, "ptp")),
             _figure(out / "fig8_pulse_no_load.png", pulse["none"],
                     "Fig 8 style: pulse excitation, no load (memjax, default parameters)")]
    return files, {"table4": {k: _case_json(r) for k, r in pulse.items()},
                   "table4_error_range": _error_range(pulse),
                   "table4_stopped": stopped_cases(pulse),
                   "paper_table4_error_range": printed_error_range(TABLE4)}


def _write_random(out: Path, rnd: dict, plan: _Plan):
    """Table 5 (on Table 5's road seed) and Fig 10: the files and the summary's entries."""
    paper5 = {str(k): v for k, v in TABLE5.items()}
    files = [write_text(out / "table5.csv", _csv("5", rnd, paper5, _case_label)),
             write_text(out / "table5.md", _markdown(
                 f"Table 5: RMS under the random road of eq 80 ({plan.random_t:g} s, "
                 f"seed {plan.seed})", rnd, paper5, _case_label, "rms")),
             _figure(out / "fig10_random_case2.png", rnd["2"],
                     "Fig 10 style: random road, case (2) class B, 20 m/s, no load "
                     "(memjax, default parameters)")]
    table5 = {k: r for k, r in rnd.items() if k in paper5}
    return files, {"table5": {k: _case_json(r) for k, r in rnd.items()},
                   "table5_error_range": _error_range(table5),
                   "table5_stopped": stopped_cases(table5),
                   "table5_complete_cases": sum(r.ok for r in table5.values()),
                   "paper_table5_error_range": printed_error_range(TABLE5)}


def _write_trends(out: Path, pulse: dict, per_seed: dict, plan: _Plan):
    """The seed median of Table 5's errors (full run) and the trend verdicts of Section 6.3,
    judged on that median (on Table 5's road alone in a quick run)."""
    used = sorted(per_seed)
    median = {c: {k: float(np.median([per_seed[x][c].error[k] for x in used]))
                  for k in INDICATORS} for c in RANDOM_CASES}
    spread = {c: {k: [min(per_seed[x][c].error[k] for x in used),
                      max(per_seed[x][c].error[k] for x in used)] for k in INDICATORS}
              for c in RANDOM_CASES}
    complete = {c: sum(per_seed[x][c].ok for x in used) for c in RANDOM_CASES}
    files, entries = [], {}
    if len(used) > 1:
        files.append(write_text(out / "table5_median.md",
                                _median_markdown(median, spread, complete, used)))
        entries["table5_median"] = {"seeds": used, "median": median, "min_max": spread,
                                    "complete": complete}
    source = (f"median over road seeds {used[0]}-{used[-1]}" if len(used) > 1
              else f"road seed {plan.seed}")
    rows = trend_verdicts({c: r.error for c, r in pulse.items()}, median)
    # The medians mix runs that reached the end with runs stopped early (over their valid
    # windows): the label says how many of each case's runs are complete.
    medians = [e for c in median if c.isdigit() for e in median[c].values() if np.isfinite(e)]
    counts = ", ".join(f"({c}) {complete[c]}/{len(used)}" for c in median if c.isdigit())
    ranges = {"pulse (Table 4, cases that ran to the end)": (
                  _error_range(pulse), printed_error_range(TABLE4)),
              f"random (Table 5, {source}; runs complete: {counts}, the others over "
              f"their valid windows)": (
                  [min(medians), max(medians)] if medians else [None, None],
                  printed_error_range(TABLE5))}
    files.append(write_text(out / "trends.md", _trends_markdown(rows, source, ranges)))
    entries["trends"] = {"random_errors": source, "rows": rows}
    return files, entries


def _param_value(v):
    if isinstance(v, bool):
        return v
    return np.asarray(v).tolist()
