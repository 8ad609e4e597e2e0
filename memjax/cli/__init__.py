"""The ``memjax`` command line: ``memjax reproduce``, ``memjax calibrate``, ``memjax stability``,
``memjax demo``.

Every user mistake ends with one line naming the parameter and what it must be, and exit
code 2, before anything is computed; nothing is shown as a Python traceback.
"""

from __future__ import annotations

import argparse
import sys

from . import _stability
from ._args import UsageError, output_folder, positive_int
from ._commands import calibrate, demo, reproduce

DESCRIPTION = (
    "memjax: differentiable simulation of mechanical systems with memory elements by the "
    "integrated Lagrangian method. 'memjax reproduce' writes the paper's Tables 4-5 and "
    "Figures 8 and 10 beside the paper's values; 'memjax calibrate' fits the unstated pulse "
    "parameters to Table 4; 'memjax stability' gives the shimmy model's modes, stability maps and "
    "critical speeds; 'memjax demo' runs the Figure 4 system by both methods.")


def _parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="memjax", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"memjax {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("reproduce", help="reproduce Tables 4 and 5 and Figures 8 and 10",
                       description="Reproduce the paper's Tables 4-5 (both methods) and Figs 8 "
                       "and 10 into an output folder (CSV, Markdown, PNG, summary.json).")
    p.add_argument("--out", default="reproduce_out", type=output_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--quick", action="store_true", help="2 s horizons: a smoke test only")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=reproduce)
    p = sub.add_parser("calibrate", help="fit the unstated pulse parameters to Table 4",
                       description="Fit the pulse length, J_br and the initial angles to "
                       "Table 4 by gradient descent (a fit, not a reproduction).")
    p.add_argument("--out", default="reproduce_out", type=output_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--steps", type=positive_int, default=60,
                   help="optimiser steps, an integer >= 1 (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=calibrate)
    p = sub.add_parser("demo", help="the Figure 4 system by both methods",
                       description="Simulate the Figure 4 system (mem-inerter, mass, spring, "
                       "damper) by both methods and print how far apart they are.")
    p.add_argument("--out", default=None, type=output_folder,
                   help="optional output folder for a PNG of the responses")
    p.set_defaults(func=demo)
    _stability.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line with `argv` (default ``sys.argv[1:]``); returns the exit code."""
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except UsageError as exc:
        print(f"memjax {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"memjax {args.command}: interrupted; files already written are complete",
              file=sys.stderr)
        return 130
    except OSError as exc:
        print(f"memjax {args.command}: error: {exc.strerror or exc}: "
              f"{exc.filename or ''}".rstrip(": "), file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
