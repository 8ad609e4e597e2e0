"""``memjax spectral``: transfer functions, PSDs and the exact linear Table 5 of the shimmy model
on the random road of eq 80 (memjax.paper.spectral)."""

from __future__ import annotations

import sys

from ._args import bounded_float, bounded_int, make_folder, planned_folder
from ._stability import wrote_line


def add_parser(subparsers):
    """Add the ``spectral`` subcommand to an ``argparse`` subparsers object."""
    p = subparsers.add_parser(
        "spectral", help="transfer functions, PSDs and the exact linear Table 5 of the shimmy "
        "model",
        description="Linearise the shimmy model (paper Section 6) about straight running, put "
        "the ISO 8608 road of eq 80 in front of it as an exact shaping filter, and write its "
        "transfer functions and indicator PSDs at one operating point, Table 5's four cases "
        "in exact linear form (stationary and over 10 s from rest, from a Lyapunov equation: "
        "no road samples), and a parallel-damper scan (PNG, Markdown, table5_exact.json); "
        "optionally a fit of the unstated values to Table 5 and the nonlinear model's Monte "
        "Carlo RMS beside the exact values. Method and limits: docs/random_vibration.md.")
    p.add_argument("--out", default="spectral_out", type=planned_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--speed", type=bounded_float(0.0, 150.0, "m/s"), default=20.0,
                   help="speed of the plots [m/s], 0 < v <= 150 (default: %(default)s)")
    p.add_argument("--load", default="none", help="none, half or full (default: %(default)s)")
    p.add_argument("--road-class", default="B", help="ISO 8608 class A-H of the PSD plot "
                   "(default: %(default)s)")
    p.add_argument("--c-p", type=float, default=0.0, help="parallel suspension damper of the "
                   "plots [N·s/m], >= 0 (default: %(default)s)")
    p.add_argument("--fit", action="store_true", help="also fit c_p, the road's G_q factor, "
                   "k_t and the initial shimmy to Table 5 (minutes)")
    p.add_argument("--monte-carlo", type=bounded_int(0, 64), default=0, metavar="SEEDS",
                   help="also run the nonlinear model on SEEDS road seeds per case, 0-64 "
                   "(default: %(default)s; minutes)")
    p.add_argument("--no-progress", action="store_true",
                   help="do not announce the phases on stderr")
    p.set_defaults(func=run)
    return p


def _check(args) -> str | None:
    from ..models import shimmy

    if args.load not in shimmy.SPRUNG_MASS:
        return f"--load must be one of {', '.join(shimmy.SPRUNG_MASS)} (got {args.load!r})"
    if args.road_class not in shimmy.ISO8608_GQ:
        return f"--road-class must be one of {', '.join(shimmy.ISO8608_GQ)} (got " \
               f"{args.road_class!r})"
    if not 0.0 <= args.c_p < float("inf"):
        return f"--c-p must be finite and >= 0 N·s/m (got {args.c_p})"
    return None


def run(args) -> int:
    """Run the report; bad input gives one line on stderr and exit code 2."""
    problem = _check(args)
    if problem is not None:
        print(f"memjax spectral: {problem}", file=sys.stderr)
        return 2
    from ..models import shimmy
    from ..paper.spectral import spectral_report

    make_folder(args.out)

    params = shimmy.ShimmyParams.for_load(args.load, v=args.speed, c_p=args.c_p)
    rep = spectral_report(args.out, params=params, road_class=args.road_class, fit=args.fit,
                          monte_carlo_seeds=args.monte_carlo, progress=not args.no_progress)
    for case, row in rep["table5"].items():
        print(f"case {case}: {row['status']}; 10-s BA RMS {row['horizon']['BA']:.4g} m/s² "
              f"(paper {row['paper']['BA']:.4g})")
    print(f"c_p scan: {rep['c_p_scan']['ms_per_value_all_cases']:.2f} ms per value (four cases)")
    if args.fit:
        f = rep["fit"]
        print(f"fit to Table 5: {f['values']} (mean log² residual {f['loss']:.4f})")
    print(wrote_line(args.out, rep["files"]))
    return 0
