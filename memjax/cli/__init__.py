"""The ``memjax`` command line: ``memjax reproduce``, ``memjax calibrate``, ``memjax sweep``,
``memjax stability``, ``memjax spectral``, ``memjax demo``.

Every user mistake ends with one line naming the parameter and what it must be, and exit
code 2, before anything is computed or created (output folders are made only once every
argument has been checked); nothing is shown as a Python traceback.

The CPU layout (one single-threaded XLA CPU device per core) is set by ``import memjax``
itself (``memjax._devices``), for the command and for every other user alike; before JAX
starts its backend, :func:`main` also switches on JAX's persistent compilation cache
(:data:`EPILOG`, docs/command_line.md). Only the command does the latter: ``import memjax``
leaves the cache as it is.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import _spectral, _stability, _sweep
from ._args import UsageError, bounded_int, planned_folder
from ._commands import calibrate, demo, reproduce

DESCRIPTION = (
    "memjax: differentiable simulation of mechanical systems with memory elements by the "
    "integrated Lagrangian method. 'memjax reproduce' writes the paper's Tables 4-5 and "
    "Figures 8 and 10 beside the paper's values; 'memjax calibrate' fits the unstated pulse "
    "parameters to Table 4; 'memjax sweep' runs a sweep of the shimmy model described by a "
    "TOML file; 'memjax stability' gives the shimmy model's modes, stability maps and "
    "critical speeds; 'memjax spectral' gives its transfer functions, PSDs and exact linear "
    "Table 5 on the random road; 'memjax demo' runs the Figure 4 system by both methods.")

#: Largest ``memjax calibrate --steps``: each step is one gradient of every Table 4 run.
CALIBRATE_MAX_STEPS = 10_000

#: Where the command caches compiled programs unless ``MEMJAX_CACHE_DIR`` says otherwise.
DEFAULT_CACHE_DIR = "~/.cache/memjax/jax"
EPILOG = (
    "Environment: importing memjax gives JAX one CPU device per core (unless XLA_FLAGS set "
    "xla_force_host_platform_device_count, or MEMJAX_CPU_LAYOUT=off) and switches off XLA's "
    "concurrency-optimised CPU scheduler (unless XLA_FLAGS set it, or "
    "MEMJAX_XLA_WORKAROUNDS=off), and the command keeps "
    "compiled programs in JAX's persistent compilation cache, by default in "
    f"{DEFAULT_CACHE_DIR}, so that a second run loads them instead of compiling again. "
    "MEMJAX_CACHE_DIR=DIR puts the cache in DIR, MEMJAX_CACHE_DIR=off switches it off (an "
    "explicit JAX_COMPILATION_CACHE_DIR is kept when MEMJAX_CACHE_DIR is unset). JAX does not "
    "cache programs with host callbacks: the adaptive solves of 'memjax reproduce' contain "
    "equinox's run-time checks, which are host callbacks unless EQX_ON_ERROR=nan is set. "
    "See docs/command_line.md.")


def configure_jax(environ=os.environ) -> None:
    """Set up JAX's persistent compilation cache for the command (see :data:`EPILOG`): in
    ``MEMJAX_CACHE_DIR`` (default :data:`DEFAULT_CACHE_DIR`; ``off``: none), caching every
    program whatever its compile time. JAX skips programs with host callbacks (equinox's
    run-time checks inside diffrax's adaptive solves, unless ``EQX_ON_ERROR=nan``;
    docs/command_line.md); the lockstep programs of the sweeps have none. The CPU devices are
    set up by ``import memjax`` (``memjax._devices``).

    **Arguments:**

    - `environ`: the environment to read (default ``os.environ``).
    """
    cache = environ.get("MEMJAX_CACHE_DIR")
    if cache is None and environ.get("JAX_COMPILATION_CACHE_DIR"):
        cache = environ["JAX_COMPILATION_CACHE_DIR"]
    cache = DEFAULT_CACHE_DIR if cache is None or not cache.strip() else cache.strip()
    if cache.lower() == "off":
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", str(Path(cache).expanduser()))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


class _ParseError(Exception):
    """A mistake found by argparse: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    """An ``argparse`` parser whose errors are one line, argparse's own error line without the
    usage before it (that is ``--help``), returned by :func:`main` as exit code 2 rather than
    raised as ``SystemExit``."""

    def error(self, message):
        raise _ParseError(f"{self.prog}: error: {message}")


def _parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = _Parser(prog="memjax", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument("--version", action="version", version=f"memjax {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    p = sub.add_parser("reproduce", help="reproduce Tables 4 and 5 and Figures 8 and 10",
                       description="Reproduce the paper's Tables 4-5 (both methods) and Figs 8 "
                       "and 10 into an output folder (CSV, Markdown, PNG, summary.json).")
    p.add_argument("--out", default="reproduce_out", type=planned_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=reproduce)
    p = sub.add_parser("calibrate", help="fit the unstated pulse parameters to Table 4",
                       description="Fit the pulse length, J_br and the initial angles to "
                       "Table 4 by gradient descent (a fit, not a reproduction).")
    p.add_argument("--out", default="reproduce_out", type=planned_folder,
                   help="output folder, created if missing (default: %(default)s)")
    p.add_argument("--steps", type=bounded_int(1, CALIBRATE_MAX_STEPS), default=60,
                   help=f"optimiser steps, an integer in 1..{CALIBRATE_MAX_STEPS} (each step "
                   "is one gradient of every Table 4 run, so the upper bound is already "
                   "hours of computing) (default: %(default)s)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=calibrate)
    p = sub.add_parser("demo", help="the Figure 4 system by both methods",
                       description="Simulate the Figure 4 system (mem-inerter, mass, spring, "
                       "damper) by both methods and print how far apart they are.")
    p.add_argument("--out", default=None, type=planned_folder,
                   help="optional output folder for a PNG of the responses, created if "
                   "missing")
    p.set_defaults(func=demo)
    _stability.add_parser(sub)
    _spectral.add_parser(sub)
    _sweep.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line with `argv` (default ``sys.argv[1:]``); returns the exit code."""
    configure_jax()
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except _ParseError as exc:
        print(exc, file=sys.stderr)
        return 2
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
