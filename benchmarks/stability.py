"""Cost of a 64 × 64 speed × load stability map of the shimmy model (memjax.studies.stability).

    python benchmarks/stability.py          # writes benchmarks/stability.json

One process, float64, CPU. The map is one program: a doubly vmapped linearisation
(``jax.jacfwd`` of the 20-state vector field about straight running) and eigen-decomposition of
the reduced 18 × 18 matrix at each of 4,096 (speed, sprung mass) points. Measured: tracing +
XLA compilation (ahead of time, ``lower(...).compile()``), then the run time of the compiled
program (best of 5, ``jax.block_until_ready``), and whether a second call with other grid values
reuses the compiled program.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import jax
import jax.numpy as jnp

import memjax
from memjax.models import shimmy
from memjax.paper import stability as st


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=64, help="grid points per axis")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__),
                                                      "stability.json"))
    args = parser.parse_args(argv)
    params = shimmy.ShimmyParams()
    speeds = jnp.linspace(2.0, 80.0, args.n)
    loads = jnp.linspace(600.0, 960.0, args.n)
    fn = jax.jit(lambda p, s, m: st.stability_map(p, s, m))
    t0 = time.perf_counter()
    compiled = fn.lower(params, speeds, loads).compile()
    compile_s = time.perf_counter() - t0
    runs = []
    for _ in range(5):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(params, speeds, loads))
        runs.append(time.perf_counter() - t0)
    # the public function itself: first call compiles, a second with new values must not
    t0 = time.perf_counter()
    jax.block_until_ready(st.stability_map(params, speeds, loads))
    first_call_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    m = jax.block_until_ready(st.stability_map(params, speeds + 0.5, loads + 1.0))
    second_call_s = time.perf_counter() - t0
    result = dict(
        grid=[args.n, args.n], points=args.n * args.n, compile_s=compile_s,
        run_s_best=min(runs), run_s_all=runs, public_first_call_s=first_call_s,
        public_second_call_s=second_call_s, points_per_s=args.n * args.n / min(runs),
        max_steering_abscissa=float(jnp.max(m.steering_abscissa)),
        machine=dict(platform=platform.platform(), processor=platform.processor(),
                     cpu_count=os.cpu_count(), jax=jax.__version__,
                     memjax=memjax.__version__, device=str(jax.devices()[0])),
        date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    )
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps({k: v for k, v in result.items() if k != "run_s_all"}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
