"""Everything of ``memjax spectral`` as files: transfer functions and PSDs of the shimmy model
on the road of eq 80, Table 5 in exact linear form, the parallel-damper scan and (optionally)
the fit of unstated values to Table 5."""

from __future__ import annotations

import os
import time

import numpy as np

from memjax.models import shimmy
from memjax.studies.internal import Phases, save_figure, write_json, write_text
from memjax.studies.spectral import frequency_response, output_psd

from ._shimmy import shimmy_road_state_space, shimmy_state_space
from ._table5 import exact_table5, fit_table5, gap_split, parallel_damper_scan

#: Outputs drawn in the transfer-function and PSD plots.
PLOTTED = ("BA", "SWS_L", "DTL_L", "BRAA")
UNITS = shimmy.INDICATOR_UNITS


def _plots(out, params, road_class, freq):
    from matplotlib.figure import Figure  # no pyplot: no global backend state

    omega = 2 * np.pi * freq
    ss = shimmy_state_space(params)
    h = np.asarray(frequency_response(ss, omega))[:, :, 0]  # from q_L
    fig = Figure(figsize=(9, 6), layout="constrained")
    ax_mag, ax_phase = fig.subplots(2, 1, sharex=True)
    for name in PLOTTED:
        i = ss.output_names.index(name)
        ax_mag.loglog(freq, np.abs(h[:, i]), label=f"{name} [{UNITS[name]}/m]")
        ax_phase.semilogx(freq, np.degrees(np.unwrap(np.angle(h[:, i]))), label=name)
    ax_mag.set_ylabel("|H| per m of q_L")
    ax_phase.set_ylabel("phase [deg]")
    ax_phase.set_xlabel("frequency [Hz]")
    ax_mag.legend(fontsize=8)
    ax_mag.set_title(f"Linearised shimmy model from the left road height, v = "
                     f"{float(params.v):g} m/s, m_b = {float(params.m_b):g} kg")
    save_figure(fig, os.path.join(out, "transfer_functions.png"), dpi=110)

    road = shimmy_road_state_space(params, road_class)
    # One-sided PSD per Hz of unit white noise through the filter: 4π × two-sided per rad/s.
    psd = np.asarray(output_psd(road, omega, 1 / (2 * np.pi))) * 4 * np.pi
    fig = Figure(figsize=(9, 4), layout="constrained")
    ax = fig.subplots()
    for name in PLOTTED:
        i = road.output_names.index(name)
        ax.loglog(freq, psd[:, i], label=f"{name} [({UNITS[name]})²/Hz]")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("one-sided PSD")
    ax.set_title(f"Indicator PSDs on an ISO 8608 class {road_class} road (eq 80)")
    ax.legend(fontsize=8)
    save_figure(fig, os.path.join(out, "psd.png"), dpi=110)


def table5_markdown(table: dict, monte_carlo: dict | None = None) -> str:
    """Markdown of :func:`exact_table5` (with Monte Carlo RMS beside it if given)."""
    lines = []
    for name, row in table.items():
        lines += [f"#### Case ({name}): class {row['case']['road_class']}, v = "
                  f"{row['case']['v']:g} m/s, {row['case']['load']} load — {row['status']}", "",
                  "| Indicator | Unit | Exact stationary | Exact 10 s | "
                  + ("Monte Carlo | " if monte_carlo else "") + "Paper |",
                  "|---|---|---:|---:|" + ("---:|" if monte_carlo else "") + "---:|"]
        for k in shimmy.INDICATORS:
            mc = (f" {monte_carlo[name][k]:.4g} |" if monte_carlo and name in monte_carlo
                  else (" — |" if monte_carlo else ""))
            paper = f"{row['paper'][k]:.4g}" if row["paper"] else "—"
            lines.append(f"| {k} | {UNITS[k]} | {row['stationary'][k]:.4g} | "
                         f"{row['horizon'][k]:.4g} |{mc} {paper} |")
        lines.append("")
    return "\n".join(lines)


def spectral_report(out, *, params: shimmy.ShimmyParams | None = None, road_class="B",
                    c_p_values=(0.0, 1000.0, 2000.0, 4000.0, 6000.0, 8000.0),
                    fit: bool = False, monte_carlo_seeds: int = 0,
                    max_frequency: float = 50.0, progress: bool = False) -> dict:
    """Write ``transfer_functions.png``, ``psd.png``, ``table5_exact.json``/``.md`` (and with
    `fit` the fit of :func:`fit_table5` into the same JSON) into `out`, each atomically.

    **Arguments:**

    - `out`: output folder (created if missing).
    - `params`: the operating point of the plots (default ``ShimmyParams(v=20)``).
    - `road_class`: ISO class of the PSD plot.
    - `c_p_values`: parallel dampers [N·s/m] of the scan.
    - `fit`: also fit the unstated values to Table 5 (a few minutes of compilation).
    - `monte_carlo_seeds`: if > 0, also run the nonlinear model (integrated method) on that
      many road seeds per case (:func:`memjax.paper.stability.random_rms_seeds`) and put
      its RMS (``√`` of the mean over seeds of each run's mean square, the estimator of the
      same expectation) and :func:`gap_split` beside the exact values.
    - `max_frequency`: upper end of the plots [Hz].
    - `progress`: announce each phase and its duration on stderr (``Phases``).

    **Returns:**

    What the JSON holds; its ``files`` lists every file written, in the order written.
    """
    os.makedirs(out, exist_ok=True)
    params = shimmy.ShimmyParams(v=20.0) if params is None else params
    freq = np.logspace(-1, np.log10(max_frequency), 400)
    values = np.asarray(c_p_values, float)
    phases = Phases("memjax spectral", 3 + (monte_carlo_seeds > 0) + bool(fit), progress)
    with phases("transfer functions and PSDs"):
        _plots(out, params, road_class, freq)
    with phases("exact Table 5 (4 cases)"):
        table = exact_table5()
    with phases(f"parallel-damper scan ({len(values)} values x 4 cases)"):
        parallel_damper_scan(values)  # compile
        start = time.perf_counter()
        scan = parallel_damper_scan(values + 1e-3)
        per_value_ms = 1e3 * (time.perf_counter() - start) / len(values)
    report = dict(table5=table, c_p_scan=dict(
        c_p=values.tolist(), ms_per_value_all_cases=per_value_ms,
        rms={str(c): {k: v[:, j].tolist() for j, k in enumerate(shimmy.INDICATORS)}
             for c, v in scan.items()}))
    monte_carlo = None
    if monte_carlo_seeds > 0:
        from memjax.paper.stability import random_rms_seeds

        with phases(f"Monte Carlo, nonlinear model ({monte_carlo_seeds} seeds x 4 cases)"):
            mc = random_rms_seeds(0.0, tuple(range(monte_carlo_seeds)), cases=tuple(table))
        monte_carlo = {c: {k: float(np.sqrt(np.mean(np.asarray(v) ** 2)))
                           for k, v in mc["values"][c].items()} for c in table}
        report["monte_carlo"] = dict(
            seeds=monte_carlo_seeds, rms=monte_carlo,
            complete_runs={str(c): int(np.sum(np.asarray(mc["status"][c]) == 0))
                           for c in table})
        report["gap_split"] = gap_split(table, monte_carlo)
    if fit:
        with phases("fit of the unstated values to Table 5"):
            report["fit"] = fit_table5()
    report["files"] = ["transfer_functions.png", "psd.png", "table5_exact.md",
                       "table5_exact.json"]
    write_text(os.path.join(out, "table5_exact.md"), table5_markdown(table, monte_carlo))
    write_json(os.path.join(out, "table5_exact.json"), report)
    return report
