"""The stability study of the shimmy model as files: modal tables (CSV, Markdown), the
stability maps with the critical-speed curve, the root locus against speed, and the
limit-cycle amplitudes (what ``memjax stability`` writes)."""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from memjax.models import shimmy
from memjax.studies.internal import Phases, save_figure, write_json, write_text
from memjax.studies.stability import mode_table, table_csv, table_markdown

from ._critical import critical_speed, critical_speed_brackets
from ._limit_cycle import compile_limit_cycle, limit_cycle_amplitudes
from ._shimmy import (
    SHIMMY_LABELS,
    STEERING,
    shimmy_modes,
    stability_map,
    steering_abscissa,
)

METHODS = ("integrated", "classical")


def modal_tables(base: shimmy.ShimmyParams | None = None, loads=tuple(shimmy.SPRUNG_MASS),
                 methods=METHODS) -> list[dict]:
    """Modal table rows at the paper's loads and both methods (columns ``load``, ``method``
    and those of :func:`mode_table`)."""
    base = shimmy.ShimmyParams() if base is None else base
    rows = []
    for load in loads:
        params = base.with_load(shimmy.SPRUNG_MASS[load])
        for method in methods:
            for row in mode_table(shimmy_modes(params, method), shimmy.COORDINATES,
                                  SHIMMY_LABELS):
                rows.append(dict(load=load, method=method, **row))
    return rows


def _figure():
    from matplotlib.figure import Figure  # no pyplot: no global backend state, Agg canvas

    return Figure(figsize=(6.4, 4.4), dpi=100)


def plot_map(m, ylabel: str, yscale: float, path: str, title: str) -> None:
    """Steering abscissa over speed × parameter, with its zero contour (critical speeds)."""
    fig = _figure()
    ax = fig.add_subplot()
    s, y = np.asarray(m.speeds), np.asarray(m.values) * yscale
    a = np.asarray(m.steering_abscissa).T
    lim = float(np.max(np.abs(a)))
    cs = ax.contourf(s, y, a, levels=np.linspace(-lim, lim, 25), cmap="RdBu_r")
    if a.min() < 0 < a.max():
        ax.contour(s, y, a, levels=[0.0], colors="k", linewidths=2)
    fig.colorbar(cs, ax=ax, label="largest Re λ of the steering modes [1/s]")
    ax.set_xlabel("speed v [m/s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def plot_root_locus(params, speeds, path: str) -> None:
    """Eigenvalues of the steering modes (upper half plane) as the speed varies."""
    fig = _figure()
    ax = fig.add_subplot()
    pts = []
    for v in speeds:
        modes = shimmy_modes(params.with_speed(v))
        lam = np.asarray(modes.eigenvalues)
        steer = np.asarray(modes.shares)[list(STEERING)].sum(0) > 0.5
        keep = steer & (lam.imag > 0) & (lam.imag < 2 * np.pi * 20)
        pts += [(v, z) for z in lam[keep]]
    v = np.array([p[0] for p in pts])
    z = np.array([p[1] for p in pts])
    sc = ax.scatter(z.real, z.imag / (2 * np.pi), c=v, s=8, cmap="viridis")
    ax.axvline(0.0, color="k", lw=1)
    fig.colorbar(sc, ax=ax, label="speed v [m/s]")
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ / 2π [Hz]")
    ax.set_title(f"root locus of the steering modes, m_b = {float(params.m_b):.0f} kg",
                 fontsize=9)
    fig.tight_layout()
    save_figure(fig, path)


def plot_limit_cycle(result, vc, path: str, load: str, sprung_mass: float) -> None:
    """Limit-cycle amplitude of θ1 over speed above the critical speed `vc` [m/s], at the
    load case `load` (sprung mass `sprung_mass` [kg]); runs that had not settled are marked."""
    fig = _figure()
    ax = fig.add_subplot()
    speed, amp = np.asarray(result["speed"]), np.degrees(np.asarray(result["amplitude"]))
    settled = np.asarray(result["settled"], bool)
    ax.plot(speed, amp, "o-", label="simulated amplitude (half the peak-to-peak of θ1 over "
            "the last window)")
    if not settled.all():
        ax.plot(speed[~settled], amp[~settled], "x", color="C3", ms=9,
                label="not settled (amplitude still changing by ≥ 2 %)")
    ax.axvline(vc, color="k", lw=1, ls="--", label=f"critical speed v_c = {vc:.2f} m/s")
    ax.set_xlabel("speed v [m/s]")
    ax.set_ylabel("limit-cycle amplitude of θ1 [deg]")
    ax.set_title(f"shimmy limit cycle above the critical speed, {load} load "
                 f"(m_b = {sprung_mass:.0f} kg)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)


def stability_report(out: str, *, base: shimmy.ShimmyParams | None = None,
                     v_min: float = 2.0, v_max: float = 80.0, n_speeds: int = 64,
                     n_values: int = 64, limit_cycle: bool = True,
                     progress: bool = False) -> dict:
    """Write the stability study of the shimmy model into `out`.

    Files: ``modal_table.csv``/``.md`` (three loads × both methods), ``stability_map_load.png``
    (speed × sprung mass), ``stability_map_trail.png`` (speed × pneumatic trail, full load),
    ``root_locus.png`` (full load), ``limit_cycle.png`` and ``stability.json`` (critical
    speeds per load and the limit-cycle amplitudes).

    **Arguments:**

    - `out`: output folder (created).
    - `base`: base parameters (default :class:`memjax.models.shimmy.ShimmyParams`); its `m_b` is
      replaced by the paper's loads.
    - `v_min`, `v_max`, `n_speeds`: speed grid [m/s]; `n_values`: points on the second axis.
    - `limit_cycle`: also run the long simulations above the full-load critical speed.
    - `progress`: announce each phase and its duration on stderr (:class:`Phases`).

    **Returns:**

    The summary written to ``stability.json``: ``v_range``, ``critical_speeds`` (per load, the
    crossings ``{"kind": "loss"/"regain", "speed"}``), ``stable_at_v_min`` (per load: whether
    straight running is stable at the lowest speed, which with the crossings says where it is
    stable), ``sprung_mass_kg`` (per load), ``least_damped``, ``limit_cycle`` (if run) and
    ``files`` (the names of the files written into `out`, in order). Every file is written
    atomically.

    Phases 1-4 (modal tables, maps, root locus) run one after the other and use one core;
    beside them, from a second thread, the limit cycle's program is compiled and the
    critical speeds found (the same programs on the same device as one after the other, so
    the files are the same). The critical-speed and limit-cycle phases then report the time
    the study waited for them.
    """
    os.makedirs(out, exist_ok=True)
    base = shimmy.ShimmyParams() if base is None else base
    files = []

    def path(name):
        files.append(name)
        return os.path.join(out, name)

    phases = Phases("memjax stability", 6 if limit_cycle else 5, progress)
    full = base.with_load(shimmy.SPRUNG_MASS["full"])
    runs = len(_ABOVE_VC) + len(_BELOW_VC)
    speeds = np.linspace(v_min, v_max, n_speeds)
    with ThreadPoolExecutor(max_workers=1) as pool:
        # Beside phases 1-4, which use one core: the limit cycle's compilation (its program
        # depends on the number of runs, not on the critical speed that sets their speeds; if
        # the full load has no critical speed, it goes unused), then the critical speeds.
        warm_up = pool.submit(compile_limit_cycle, full, runs, t1=_LIMIT_T1,
                              window=_LIMIT_WINDOW) if limit_cycle else None
        critical = pool.submit(_critical_speeds, base, speeds, v_min)
        with phases("modal tables (3 loads x 2 methods)"):
            rows = modal_tables(base)
            write_text(path("modal_table.csv"), table_csv(rows))
            write_text(path("modal_table.md"), table_markdown(rows, extra=("load", "method")))
        loads = np.linspace(shimmy.SPRUNG_MASS["none"], shimmy.SPRUNG_MASS["full"], n_values)
        with phases(f"stability map, speed x load ({n_speeds} x {n_values})"):
            m = stability_map(base, speeds, loads)
            plot_map(m, "sprung mass m_b [kg]", 1.0, path("stability_map_load.png"),
                     "speed × load (black: critical speed)")
        with phases(f"stability map, speed x trail ({n_speeds} x {n_values})"):
            trails = np.linspace(0.02, 0.12, n_values)
            mt = stability_map(full, speeds, trails, setter=shimmy.ShimmyParams.with_trail)
            plot_map(mt, "pneumatic trail e [mm]", 1e3, path("stability_map_trail.png"),
                     "speed × trail, full load (black: critical speed)")
        with phases("root locus (60 speeds)"):
            plot_root_locus(full, np.linspace(v_min, v_max, 60), path("root_locus.png"))
        with phases("critical speeds (3 loads)"):
            summary = dict(v_range=[v_min, v_max], **critical.result(),
                           sprung_mass_kg=dict(shimmy.SPRUNG_MASS), least_damped={})
            abscissa, damping = np.asarray(m.steering_abscissa), np.asarray(m.steering_damping)
            for load, mass in shimmy.SPRUNG_MASS.items():
                column = int(np.argmin(np.abs(loads - mass)))
                summary["least_damped"][load] = dict(
                    max_steering_abscissa=float(np.max(abscissa[:, column])),
                    min_steering_damping=float(np.min(damping[:, column])),
                    at_speed=float(speeds[int(np.argmax(abscissa[:, column]))]))
        loss = [c["speed"] for c in summary["critical_speeds"]["full"] if c["kind"] == "loss"]
        if limit_cycle:
            name = (f"limit cycle ({runs} runs of {_LIMIT_T1:.0f} s, full load)" if loss
                    else "limit cycle: none (no critical speed at full load)")
            with phases(name):
                # A failed compilation fails again, and is raised, in the runs themselves.
                warm_up.exception()
                if loss:
                    summary["limit_cycle"] = _limit_cycle(full, loss[0], path)
    summary["files"] = files
    write_json(path("stability.json"), summary)
    return summary


def _critical_speeds(base, speeds, v_min) -> dict:
    """``stability.json``'s ``critical_speeds`` (per load, the crossings of the speed grid
    refined by :func:`critical_speed`) and ``stable_at_v_min``."""
    out = dict(critical_speeds={}, stable_at_v_min={})
    for load, mass in shimmy.SPRUNG_MASS.items():
        p = base.with_load(mass)
        out["critical_speeds"][load] = [
            dict(kind=kind, speed=float(critical_speed(p, lo, hi)))
            for lo, hi, kind in critical_speed_brackets(p, speeds)]
        out["stable_at_v_min"][load] = bool(steering_abscissa(p.with_speed(v_min)) < 0)
    return out


#: Offsets from the critical speed [m/s] of the limit-cycle runs above it and of the check
#: below it (no large cycle there).
_ABOVE_VC = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
_BELOW_VC = (0.25, 0.5, 1.0, 2.0)
#: Length of each limit-cycle run and the window its amplitude is read from [s].
_LIMIT_T1 = 200.0
_LIMIT_WINDOW = 10.0


def _limit_cycle(full, vc, path) -> dict:
    """Limit-cycle amplitudes above the full-load critical speed `vc`, and the check below it
    (``stability.json``'s ``limit_cycle``); plots ``limit_cycle.png``."""
    offsets = np.array(_ABOVE_VC)
    below = vc - np.array(_BELOW_VC)
    # One call for both sets (one program, its runs over both cores): above v_c started near
    # the cycle (0.03 rad), so that the slow runs close to v_c settle; below it from 0.1 rad.
    both = limit_cycle_amplitudes(
        full, np.concatenate([vc + offsets, below]), t1=_LIMIT_T1, window=_LIMIT_WINDOW,
        theta0=np.concatenate([np.full(len(offsets), 0.03), np.full(len(below), 0.1)]))
    n = len(offsets)
    res = {k: v if k == "ts" else v[:n] for k, v in both.items()}
    big = {k: v if k == "ts" else v[n:] for k, v in both.items()}
    exponent = np.polyfit(np.log(offsets[:3]), np.log(res["amplitude"][:3]), 1)[0]
    plot_limit_cycle(res, vc, path("limit_cycle.png"), "full", float(full.m_b))
    return dict(
        critical_speed=vc, speeds=(vc + offsets).tolist(),
        amplitude_rad=res["amplitude"].tolist(), settled=res["settled"].tolist(),
        amplitude_exponent=float(exponent),
        below_from_0p1_rad=dict(speeds=below.tolist(),
                                amplitude_after_200s=big["amplitude"].tolist()),
        # supercritical: a ∝ (v − v_c)^½ from zero, and no large cycle below v_c
        supercritical=bool(0.3 < exponent < 0.7 and np.all(big["amplitude"] < 1e-3)),
    )
