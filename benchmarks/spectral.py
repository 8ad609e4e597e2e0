"""Cost per design point of the exact random-road ride objective against the time-domain one.

    python benchmarks/spectral.py          # writes benchmarks/spectral.json

One process, float64, CPU. The design problem is the shimmy sizing of
``tests/studies/test_shimmy_sizing.py`` (``notebooks/sizing.ipynb``): the weighted RMS body
acceleration over four conditions (half load; road classes A, A, B, B at 10, 20, 10, 20 m/s)
over 2 s from the runs' start (and the same over Table 5's 10 s), as a function of the
mem-inerter geometry ``(D, P_h, r_h)``.

- time domain: :func:`memjax.models.shimmy.ride_objective` (one road seed per condition, one
  lockstep batch of the four runs), its gradient in forward mode (``jax.jacfwd``: three
  parameters, as :func:`memjax.studies.size_meminerter` chooses);
- exact: :func:`memjax.paper.spectral.spectral_ride_objective` with the same horizon (the
  expectation over roads of the same RMS, of the linearised model), its gradient in reverse
  mode (``jax.grad``).

Three modes, both sides in each, in this one process:

- ``single``: one design point per call (Table 1's geometry);
- ``seeds8``: one design point per call, the time domain with Table 5's protocol of eight road
  seeds per condition (32 runs in one lockstep batch, weights 1/32; what the reproduction's
  random-road cases run), the exact objective as in ``single``;
- ``batched``: a 4 × 4 × 4 grid of geometries around Table 1's, all in one call by
  ``jax.vmap`` over the design (what :func:`memjax.studies.grid_search` and
  :func:`memjax.studies.run_sweep` compile for a chunk). For the time domain the vmap over
  designs of the four-condition lockstep batch is one lockstep batch of 4 × 64 runs.

Measured for each: compilation (first call minus a compiled call), then the best of several
compiled calls (``jax.block_until_ready``): 3 of a time-domain evaluation (0.1-2 s each), 200 of
an exact one (about a millisecond each, whose best of a few is at the mercy of one busy moment
of the machine). The ratios are of the best times per design point, in one run.

``seed_scatter`` measures the sampling error of one time-domain evaluation (its coefficient of
variation over disjoint seed sets). ``equal_precision`` is derived from the measured figures, not
timed: a time-domain estimate with relative standard error ``target`` needs ``(cv / target)²``
seed sets, so its cost per design point is that many evaluations; the exact objective has no
sampling error. It is reported apart from the per-evaluation ratios, which it does not replace.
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
import numpy as np

import memjax
from memjax.elements import FluidMemInerter
from memjax.models.shimmy import ride_objective, shimmy_batch
from memjax.paper.spectral import spectral_ride_objective

jax.config.update("jax_enable_x64", True)

SPEEDS = jnp.array([10.0, 20.0, 10.0, 20.0])
CLASSES = jnp.array([0, 0, 1, 1])
WEIGHTS = jnp.full(4, 0.25)
FREE = ("D", "P_h", "r_h")
#: The batched mode's grid (4 values each, 64 designs): around Table 1's D = 0.05, P_h = 0.014,
#: r_h = 0.006 m, inside the sizing bounds and with every geometry slack positive
#: (2 r_h < (D − d)/2 and 2 r_h < P_h for d = 0.02 m).
GRID = {"D": (0.048, 0.056), "P_h": (0.013, 0.018), "r_h": (0.0052, 0.0064)}


def design_grid(n: int = 4) -> jax.Array:
    axes = [np.linspace(*GRID[name], n) for name in FREE]
    mesh = np.meshgrid(*axes, indexing="ij")
    return jnp.asarray(np.stack([m.ravel() for m in mesh], axis=-1))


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


def _cases(duration, batched, seeds=1):
    n = len(SPEEDS)
    time_domain = _as_function(ride_objective(
        {"load": 0.5, "speed": jnp.repeat(SPEEDS, seeds),
         "road_class": jnp.repeat(CLASSES, seeds), "seed": jnp.arange(n * seeds)},
        jnp.repeat(WEIGHTS, seeds) / seeds, duration=duration))
    exact = _as_function(spectral_ride_objective(
        {"load": 0.5, "speed": SPEEDS, "road_class": CLASSES}, WEIGHTS, horizon=duration))
    wrap = jax.vmap if batched else (lambda f: f)
    return dict(
        time_value=(jax.jit(wrap(time_domain)), "time"),
        time_gradient=(jax.jit(wrap(jax.jacfwd(time_domain))), "time"),
        exact_value=(jax.jit(wrap(exact)), "exact"),
        exact_gradient=(jax.jit(wrap(jax.grad(exact))), "exact"),
    )


def _one_mode(x, duration, batched, repeats, seeds=1, label=None) -> dict:
    points = x.shape[0] if batched else 1
    label = label or ("batched" if batched else "single")
    result, values = {"design_points": points, "seeds_per_condition": seeds}, {}
    for name, (fn, side) in _cases(duration, batched, seeds).items():
        result[name], out = _time(fn, x, repeats[side])
        result[name]["per_point_s"] = result[name]["best_s"] / points
        result[name]["evaluations_per_s"] = points / result[name]["best_s"]
        values[name] = np.asarray(out).tolist()
        print(duration, label, name,
              {k: v for k, v in result[name].items() if k != "all_s"}, flush=True)
    result["values"] = values
    for kind in ("value", "gradient"):
        result[f"speedup_{kind}"] = (result[f"time_{kind}"]["per_point_s"]
                                     / result[f"exact_{kind}"]["per_point_s"])
    if batched:
        # Sampling error of the time domain's one seed per condition: its J against the
        # expectation at each design (the same four road seeds at every design).
        ratio = np.asarray(values["time_value"]) / np.asarray(values["exact_value"])
        ok = np.isfinite(ratio)
        result["time_over_exact_value"] = dict(
            finite=int(ok.sum()), min=float(ratio[ok].min()), max=float(ratio[ok].max()),
            mean=float(ratio[ok].mean()))
    return result


def seed_scatter(duration, sets) -> dict:
    """The time-domain J at Table 1's geometry on `sets` disjoint sets of four road seeds (one
    per condition, as in the timed objective, which uses seeds 0-3): its spread is the sampling
    error of one evaluation, which the exact objective does not have."""
    n = len(SPEEDS)
    out = shimmy_batch({"load": jnp.full(n * sets, 0.5), "speed": jnp.tile(SPEEDS, sets),
                        "road_class": jnp.tile(CLASSES, sets),
                        "seed": jnp.arange(n * sets)}, duration=duration)
    ok = (np.asarray(out["status"]).reshape(sets, n) == 0).all(axis=1)
    j = np.asarray(out["BA"]).reshape(sets, n) @ np.asarray(WEIGHTS)
    j = j[ok]
    return dict(sets=sets, complete=int(ok.sum()), mean=float(j.mean()),
                std=float(j.std(ddof=1)), cv=float(j.std(ddof=1) / j.mean()),
                min=float(j.min()), max=float(j.max()))


def equal_precision(modes: dict, target: float = 0.01) -> dict:
    """Speed-up of the exact objective over a time-domain estimate of relative standard error
    `target`: the per-evaluation ratios times the seed sets that estimate needs,
    ``(cv / target)²`` (derived from ``seed_scatter``; see the module docstring)."""
    sets = (modes["seed_scatter"]["cv"] / target) ** 2
    out = dict(target_relative_se=target, seed_sets_needed=sets)
    for mode in ("single", "batched"):
        if mode in modes:
            out[mode] = {k: modes[mode][k] * sets for k in ("speedup_value", "speedup_gradient")}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[2.0, 10.0],
                        help="horizons [s]: the sizing problem's 2 s and Table 5's 10 s")
    parser.add_argument("--modes", nargs="+", choices=("single", "seeds8", "batched"),
                        default=["single", "seeds8", "batched"])
    parser.add_argument("--grid", type=int, default=4,
                        help="values per free parameter of the batched mode (grid**3 designs)")
    parser.add_argument("--seed-sets", type=int, default=64,
                        help="seed sets of the sampling-error estimate (0: skip it)")
    parser.add_argument("--repeats-time", type=int, default=3)
    parser.add_argument("--repeats-exact", type=int, default=200)
    parser.add_argument("--repeats-batched-time", type=int, default=2)
    parser.add_argument("--repeats-batched-exact", type=int, default=30)
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__),
                                                      "spectral.json"))
    args = parser.parse_args(argv)
    start = time.perf_counter()
    one = jnp.array([[FluidMemInerter().D, FluidMemInerter().P_h, FluidMemInerter().r_h]])
    grid = design_grid(args.grid)
    result = dict(problem=dict(conditions="half load; (A,10), (A,20), (B,10), (B,20) m/s",
                               free=list(FREE), batched_grid=dict(GRID, n=args.grid)),
                  horizons={})
    for duration in args.durations:
        modes = {}
        if "batched" in args.modes:
            modes["batched"] = _one_mode(grid, duration, True,
                                         dict(time=args.repeats_batched_time,
                                              exact=args.repeats_batched_exact))
        if "single" in args.modes:
            modes["single"] = _one_mode(one[0], duration, False,
                                        dict(time=args.repeats_time, exact=args.repeats_exact))
        if "seeds8" in args.modes:
            modes["seeds8"] = _one_mode(one[0], duration, False,
                                        dict(time=args.repeats_time, exact=args.repeats_exact),
                                        seeds=8, label="seeds8")
        if args.seed_sets:
            modes["seed_scatter"] = seed_scatter(duration, args.seed_sets)
            print(duration, "seed_scatter", modes["seed_scatter"], flush=True)
            modes["equal_precision"] = equal_precision(modes)
        result["horizons"][str(duration)] = modes
    result["machine"] = dict(platform=platform.platform(), processor=platform.processor(),
                             cpu_count=os.cpu_count(), load_average=os.getloadavg(),
                             jax=jax.__version__, memjax=memjax.__version__,
                             device=str(jax.devices()[0]), devices=len(jax.devices()))
    result["wall_s"] = time.perf_counter() - start
    result["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    print(json.dumps({h: {m: {k: r[k] for k in ("speedup_value", "speedup_gradient")}
                          for m, r in modes.items() if m in ("single", "seeds8", "batched")}
                      for h, modes in result["horizons"].items()}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
