"""Cost per design point of the exact random-road ride objective against the time-domain one.

    python benchmarks/spectral.py          # writes benchmarks/spectral.json

One process, float64, CPU. The design problem is the shimmy sizing of
``tests/studies/test_shimmy_sizing.py`` (``notebooks/sizing.ipynb``): the weighted RMS body
acceleration over four conditions (half load; road classes A, A, B, B at 10, 20, 10, 20 m/s)
over 2 s from the runs' start (and the same over Table 5's 10 s), as a function of the
mem-inerter geometry ``(D, P_h, r_h)``.

- time domain: :func:`memjax.models.shimmy.ride_objective` (one road seed per condition, one
  lockstep batch of four 2-s runs), its gradient in forward mode (``jax.jacfwd``: three
  parameters, as :func:`memjax.studies.size_meminerter` chooses);
- exact: :func:`memjax.studies.spectral.spectral_ride_objective` with the same horizon (the
  expectation over roads of the same RMS, of the linearised model), its gradient in reverse
  mode (``jax.grad``).

Measured for each: compilation (first call minus a compiled call), then the best of several
compiled calls (``jax.block_until_ready``); the ratios are of the best times, in one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import equinox as eqx
import jax
import jax.numpy as jnp

import memjax
from memjax.elements import FluidMemInerter
from memjax.models.shimmy import ride_objective
from memjax.studies.spectral import spectral_ride_objective

jax.config.update("jax_enable_x64", True)

SPEEDS = jnp.array([10.0, 20.0, 10.0, 20.0])
CLASSES = jnp.array([0, 0, 1, 1])
WEIGHTS = jnp.full(4, 0.25)
FREE = ("D", "P_h", "r_h")


def _as_function(objective):
    def j(x):
        device = eqx.tree_at(lambda d: (d.D, d.P_h, d.r_h), FluidMemInerter(), tuple(x))
        return objective(device)[0]

    return j


def _time(fn, x, repeats):
    t0 = time.perf_counter()
    out = jax.block_until_ready(fn(x))
    first = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(x))
        runs.append(time.perf_counter() - t0)
    return dict(first_call_s=first, best_s=min(runs), all_s=runs,
                compile_s=first - min(runs)), out


def _one_horizon(x, duration, args) -> dict:
    time_domain = _as_function(ride_objective(
        {"load": 0.5, "speed": SPEEDS, "road_class": CLASSES, "seed": jnp.arange(4)},
        WEIGHTS, duration=duration))
    exact = _as_function(spectral_ride_objective(
        {"load": 0.5, "speed": SPEEDS, "road_class": CLASSES}, WEIGHTS, horizon=duration))
    cases = dict(
        time_value=(jax.jit(time_domain), args.repeats_time),
        time_gradient=(jax.jit(jax.jacfwd(time_domain)), args.repeats_time),
        exact_value=(jax.jit(exact), args.repeats_exact),
        exact_gradient=(jax.jit(jax.grad(exact)), args.repeats_exact),
    )
    result, values = {}, {}
    for name, (fn, repeats) in cases.items():
        result[name], out = _time(fn, x, repeats)
        values[name] = [float(v) for v in jnp.atleast_1d(out)]
        result[name]["evaluations_per_s"] = 1.0 / result[name]["best_s"]
        print(duration, name, {k: v for k, v in result[name].items() if k != "all_s"},
              values[name])
    result["values"] = values
    result["speedup_value"] = result["time_value"]["best_s"] / result["exact_value"]["best_s"]
    result["speedup_gradient"] = (result["time_gradient"]["best_s"]
                                  / result["exact_gradient"]["best_s"])
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[2.0, 10.0],
                        help="horizons [s]: the sizing problem's 2 s and Table 5's 10 s")
    parser.add_argument("--repeats-time", type=int, default=3)
    parser.add_argument("--repeats-exact", type=int, default=50)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__),
                                                      "spectral.json"))
    args = parser.parse_args(argv)
    x = jnp.array([FluidMemInerter().D, FluidMemInerter().P_h, FluidMemInerter().r_h])
    result = dict(problem=dict(conditions="half load; (A,10), (A,20), (B,10), (B,20) m/s",
                               free=list(FREE)), horizons={})
    for duration in args.durations:
        result["horizons"][str(duration)] = _one_horizon(x, duration, args)
    result["machine"] = dict(platform=platform.platform(), processor=platform.processor(),
                             cpu_count=os.cpu_count(), jax=jax.__version__,
                             memjax=memjax.__version__, device=str(jax.devices()[0]),
                             devices=len(jax.devices()))
    result["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps({h: {k: r[k] for k in ("speedup_value", "speedup_gradient")}
                      for h, r in result["horizons"].items()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
