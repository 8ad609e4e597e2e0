"""The ``memjax`` command line: ``memjax reproduce``, ``memjax calibrate``, ``memjax demo``,
``memjax sweep``.

Every user mistake ends with one line naming the parameter and what it must be, and exit
code 2, before anything is computed; nothing is shown as a Python traceback.

Before JAX starts its backend, :func:`main` gives it one CPU device per core and switches on
its persistent compilation cache (:data:`EPILOG`, docs/command_line.md). Only the command
does this: ``import memjax`` changes neither.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import _sweep
from ._args import UsageError, output_folder, positive_int
from ._commands import calibrate, demo, reproduce

DESCRIPTION = (
    "memjax: differentiable simulation of mechanical systems with memory elements by the "
    "integrated Lagrangian method. 'memjax reproduce' writes the paper's Tables 4-5 and "
    "Figures 8 and 10 beside the paper's values; 'memjax calibrate' fits the unstated pulse "
    "parameters to Table 4; 'memjax demo' runs the Figure 4 system by both methods; 'memjax "
    "sweep' runs a sweep of the shimmy model described by a TOML file.")

#: Where the command caches compiled programs unless ``MEMJAX_CACHE_DIR`` says otherwise.
DEFAULT_CACHE_DIR = "~/.cache/memjax/jax"
DEVICE_FLAG = "xla_force_host_platform_device_count"
EPILOG = (
    "Environment: the command gives JAX one CPU device per core (it adds "
    f"--{DEVICE_FLAG}=<cores> to XLA_FLAGS unless XLA_FLAGS already sets {DEVICE_FLAG}; "
    "a sweep's chunks are split over those devices), and keeps compiled programs in JAX's "
    f"persistent compilation cache, by default in {DEFAULT_CACHE_DIR}, so that a second run "
    "loads them instead of compiling again. MEMJAX_CACHE_DIR=DIR puts the cache in DIR, "
    "MEMJAX_CACHE_DIR=off switches it off (an explicit JAX_COMPILATION_CACHE_DIR is kept "
    "when MEMJAX_CACHE_DIR is unset). JAX does not cache programs with host callbacks, "
    "which equinox's run-time checks are unless EQX_ON_ERROR=nan is set: without it a "
    "sweep's solver program is compiled by every run. See docs/command_line.md.")


def _cores() -> int:
    # The cores this process may run on (a job scheduler's limit), not the machine's count.
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def configure_jax(environ=os.environ) -> None:
    """Set up JAX for the command (see :data:`EPILOG`): one CPU device per core through
    ``XLA_FLAGS`` (read when JAX starts its backend, so this runs before any computation; it
    has no effect in a process that has already computed with JAX), and the persistent
    compilation cache in ``MEMJAX_CACHE_DIR`` (default :data:`DEFAULT_CACHE_DIR`; ``off``:
    none), caching every program whatever its compile time. JAX skips programs with host
    callbacks (equinox's run-time checks, unless ``EQX_ON_ERROR=nan``; docs/command_line.md).

    **Arguments:**

    - `environ`: the environment to read and update (default ``os.environ``).
    """
    flags = environ.get("XLA_FLAGS", "")
    if DEVICE_FLAG not in flags:
        environ["XLA_FLAGS"] = f"{flags} --{DEVICE_FLAG}={_cores()}".strip()
    cache = environ.get("MEMJAX_CACHE_DIR")
    if cache is None and environ.get("JAX_COMPILATION_CACHE_DIR"):
        cache = environ["JAX_COMPILATION_CACHE_DIR"]
    cache = DEFAULT_CACHE_DIR if cache is None or not cache.strip() else cache.strip()
    if cache.lower() == "off":
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", str(Path(cache).expanduser()))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)


def _parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = argparse.ArgumentParser(prog="memjax", description=DESCRIPTION, epilog=EPILOG)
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
    _sweep.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line with `argv` (default ``sys.argv[1:]``); returns the exit code."""
    configure_jax()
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
