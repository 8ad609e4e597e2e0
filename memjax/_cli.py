"""Command line: ``memjax reproduce`` (the paper's Tables 4-5), ``memjax demo`` (Figure 4)."""

from __future__ import annotations

import argparse
import sys


def _demo(args) -> int:
    from ._demo import figure4_demo

    figure4_demo(out=args.out)
    return 0


def _reproduce(args) -> int:
    from .shimmy._reproduce import reproduce

    reproduce(out=args.out, quick=args.quick, progress=not args.no_progress)
    return 0


def _calibrate(args) -> int:
    from .shimmy._calibrate import calibrate

    calibrate(out=args.out, steps=args.steps, progress=not args.no_progress)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="memjax", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("reproduce", help="reproduce Tables 4 and 5 and Figures 8 and 10")
    p.add_argument("--out", default="reproduce_out", help="output folder (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="short horizons, for a smoke test")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_reproduce)
    p = sub.add_parser("calibrate", help="fit the unstated parameters to Table 4 (a fit)")
    p.add_argument("--out", default="reproduce_out", help="output folder (default: %(default)s)")
    p.add_argument("--steps", type=int, default=60, help="optimiser steps (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=_calibrate)
    p = sub.add_parser("demo", help="Figure 4 system with both methods")
    p.add_argument("--out", default=None, help="optional folder for a PNG of the responses")
    p.set_defaults(func=_demo)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
