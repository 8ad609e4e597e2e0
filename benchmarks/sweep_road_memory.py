"""Peak memory of a shimmy sweep chunk against its horizon: the bytes per member and road
sample that ``memjax sweep``'s memory estimate (256 bytes, ``--estimate``) must bound.

Runs ``run_sweep(partial(shimmy_member, duration=T), Grid(seed=0..B-1), chunk_size=B)`` for two
horizons, each in a fresh Python process, reads the peak resident set size
(``ru_maxrss``) and writes the growth per member and road sample to
``benchmarks/sweep_road_memory.json``.

Usage::

    python benchmarks/sweep_road_memory.py                 # B = 8, T = 2 s and 60 s
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
from pathlib import Path

CHILD = """
import functools, resource, sys, time
import numpy as np
from memjax.models.shimmy import shimmy_member
from memjax.studies import Grid, run_sweep
duration, batch = float(sys.argv[1]), int(sys.argv[2])
start = time.perf_counter()
run_sweep(functools.partial(shimmy_member, duration=duration), Grid(seed=np.arange(batch)),
          chunk_size=batch, progress=False)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024, time.perf_counter() - start)
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--durations", type=float, nargs=2, default=(2.0, 60.0))
    parser.add_argument("--estimate", type=float, default=256.0,
                        help="the bytes per member and road sample that memjax sweep's memory "
                        "estimate assumes (exit 1 if the measured growth exceeds it)")
    args = parser.parse_args()
    runs = []
    for duration in args.durations:
        out = subprocess.run([sys.executable, "-c", CHILD, str(duration), str(args.batch)],
                             capture_output=True, text=True, check=True)
        peak, wall = out.stdout.split()
        runs.append({"duration_s": duration, "peak_rss_bytes": int(peak), "wall_s": float(wall)})
    samples = [round(r["duration_s"] / 1e-3) + 1 for r in runs]
    growth = (runs[1]["peak_rss_bytes"] - runs[0]["peak_rss_bytes"]) / (
        args.batch * (samples[1] - samples[0]))
    result = {"machine": platform.processor() or platform.machine(), "batch": args.batch,
              "runs": runs, "bytes_per_member_and_road_sample": growth,
              "estimate_bytes_per_member_and_road_sample": args.estimate,
              "estimate_over_measured": args.estimate / growth}
    path = Path(__file__).with_suffix(".json")
    path.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))
    return 0 if growth <= args.estimate else 1


if __name__ == "__main__":
    sys.exit(main())
