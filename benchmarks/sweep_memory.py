"""Peak resident memory of a sweep against its number of members.

``memjax.studies.run_sweep`` reduces every run on the fly and evaluates fixed-size chunks, so its
memory should grow with ``chunk_size × horizon``, not with the number of members. This script
runs the same model at several sweep sizes, each in a fresh Python process (so that the peaks
do not mix), reads the peak resident set size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``),
prints the figures, writes them to ``benchmarks/sweep_memory.json`` and fails (exit code 1) if
the largest peak exceeds the smallest by more than ``--max-ratio`` (1.5).

Usage::

    python benchmarks/sweep_memory.py                      # fig4, 64 and 1024 members
    python benchmarks/sweep_memory.py --model fig4 --sizes 64 1024 4096 --chunk-size 64
    python benchmarks/sweep_memory.py --model shimmy       # 64 and 1024 members of 10 s

Models are pluggable: a model is a function ``build(n) -> (fn, spec)`` returning a member
function for ``run_sweep`` and a sweep spec (``Grid``/``Cases``) of exactly ``n`` members,
registered in :data:`MODELS` with ``@model("name")``; a builder may take a ``duration``
keyword (``--duration``, the simulated time of every member). ``shimmy`` is the random-road
shimmy model (``memjax.models.shimmy.shimmy_member``, 10 s by default).

The JSON file holds one entry per model (``{"fig4": {...}, "shimmy": {...}}``); a run replaces
its own model's entry and keeps the others.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

MODELS: dict[str, Callable] = {}


def model(name: str):
    """Register ``build(n) -> (fn, spec)`` under `name` (``--model name``)."""

    def register(build):
        MODELS[name] = build
        return build

    return register


@model("fig4")
def fig4(n: int):
    """The paper's Figure 4 system (mem-inerter + mass + spring + damper), free response over
    2 s with 400 fixed steps and 201 save times, over an n-member spread of spring rates and
    initial velocities (all inside the stroke limit)."""
    import functools

    import numpy as np

    from memjax.models.examples import figure4_member
    from memjax.studies import Cases

    fn = functools.partial(figure4_member, t1=2.0, steps=400, n_save=201)
    frac = (np.arange(n) + 0.5) / n
    cases = [{"k": 800.0 + 400.0 * f, "v0": 0.05 + 0.1 * ((7 * f) % 1.0)} for f in frac]
    return fn, Cases(cases)


@model("shimmy")
def shimmy(n: int, duration: float = 10.0):
    """The random-road shimmy model of paper Section 6.3 (integrated method, ``duration`` s of
    road per member, reduced on the fly to the RMS indicators of Table 5, peak stroke, lift-off
    fractions and status by ``memjax.models.shimmy.shimmy_member``) over n operating points: the
    3 loads × 3 speeds (10, 20, 30 m/s) × 2 road classes (A, B) of Table 5's kind, cycled, each
    on its own road (seed = member index). Some 30 m/s class B members stop on the mem-inerter
    stroke constraint (flagged, counted in ``n_failed``)."""
    import functools
    import itertools

    from memjax.models.shimmy import shimmy_member
    from memjax.studies import Cases

    fn = functools.partial(shimmy_member, duration=duration)
    points = itertools.cycle(itertools.product((0.0, 0.5, 1.0), (10.0, 20.0, 30.0), (0, 1)))
    cases = [{"load": load, "speed": speed, "road_class": road_class, "seed": seed}
             for seed, (load, speed, road_class) in zip(range(n), points)]
    return fn, Cases(cases)


def _peak_rss_mib() -> float:
    # ru_maxrss is in KiB on Linux (bytes on macOS).
    scale = 1.0 / 1024**2 if sys.platform == "darwin" else 1.0 / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


def child(name: str, n: int, chunk_size: int, duration: float | None = None) -> dict:
    import memjax  # noqa: F401  (float64)
    from memjax.studies import run_sweep

    baseline = _peak_rss_mib()
    fn, spec = MODELS[name](n, **({} if duration is None else {"duration": duration}))
    if spec.size != n:
        raise ValueError(f"model {name!r} built {spec.size} members, asked for {n}")
    start = time.perf_counter()
    ds = run_sweep(fn, spec, chunk_size=chunk_size, progress=False)
    wall = time.perf_counter() - start
    return {"members": n, "chunk_size": int(ds.attrs["chunk_size"]),
            "chunks": int(ds.attrs["n_chunks"]), "n_failed": int(ds.attrs["n_failed"]),
            "peak_rss_mib": round(_peak_rss_mib(), 1),
            "rss_after_imports_mib": round(baseline, 1), "wall_s": round(wall, 2)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", default="fig4", choices=sorted(MODELS))
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 1024])
    parser.add_argument("--chunk-size", type=int, default=64)
    parser.add_argument("--max-ratio", type=float, default=1.5)
    parser.add_argument("--duration", type=float, default=None,
                        help="simulated time per member [s] (models that take one)")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("sweep_memory.json"))
    parser.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)

    if args.child is not None:
        print(json.dumps(child(args.model, args.child, args.chunk_size, args.duration)))
        return 0

    runs = []
    extra = [] if args.duration is None else ["--duration", str(args.duration)]
    for n in args.sizes:
        proc = subprocess.run(
            [sys.executable, __file__, "--model", args.model, "--chunk-size",
             str(args.chunk_size), "--child", str(n)] + extra,
            capture_output=True, text=True, env=os.environ.copy())
        if proc.returncode != 0:
            sys.stderr.write(proc.stderr)
            raise SystemExit(f"the {n}-member run failed (exit code {proc.returncode})")
        run = json.loads(proc.stdout.strip().splitlines()[-1])
        runs.append(run)
        print(f"{args.model}: {n:6d} members in {run['chunks']:4d} chunks of "
              f"{run['chunk_size']}: peak RSS {run['peak_rss_mib']:8.1f} MiB "
              f"(after imports {run['rss_after_imports_mib']:.1f} MiB), "
              f"{run['wall_s']:.1f} s, {run['n_failed']} failed")
    peaks = [r["peak_rss_mib"] for r in runs]
    ratio = max(peaks) / min(peaks)
    ok = ratio <= args.max_ratio
    print(f"peak RSS ratio largest/smallest = {ratio:.3f} (limit {args.max_ratio}): "
          f"{'ok' if ok else 'FAILED'}")
    import jax

    report = {"model": args.model, "chunk_size": args.chunk_size, "runs": runs,
              "ratio": round(ratio, 4), "max_ratio": args.max_ratio, "ok": ok,
              "python": sys.version.split()[0], "platform": sys.platform,
              "machine": platform.machine(), "cpu_count": os.cpu_count(),
              "jax": jax.__version__, "device": jax.devices()[0].device_kind}
    if args.duration is not None:
        report["duration_s"] = args.duration
    reports = json.loads(args.out.read_text()) if args.out.exists() else {}
    if "model" in reports:  # the earlier one-model format
        reports = {reports["model"]: reports}
    reports[args.model] = report
    args.out.write_text(json.dumps(reports, indent=2) + "\n")
    print(f"written to {args.out}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
