"""Judging the reproduction: each trend claim of Section 6.3 checked on the errors."""

from __future__ import annotations

from ...models.shimmy import INDICATORS, TABLE4, TABLE5
from ._cases import LABELS, LOADS
from ._report import _pct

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
