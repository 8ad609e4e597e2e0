"""What users run, timed as they run it: the README's sweep, the command line, the layouts.

    python benchmarks/studies.py            # the full set (about 22 minutes on 2 cores)
    python benchmarks/studies.py --quick    # a smoke version (small sweep, reproduce(quick=True))

Writes ``studies.json`` beside this script (``--out`` to change). Every figure is a whole
process or a public function, measured in one run of this script, one after the other:

- ``sweep``: the README's 3 × 3 × 2 × 8 random-road sweep (144 members, 10 s each) through
  ``memjax.studies.run_sweep(shimmy_member, ...)``, in a fresh process without ``XLA_FLAGS``
  (memjax's own CPU layout): ``sweep_wall_s`` is the process's whole sweep, compilation
  included; ``sweep_members_per_s`` the same sweep run a second time in that process (warm);
  ``sweep_over_batch`` that throughput against ``memjax.models.shimmy.shimmy_batch`` (one
  ``memjax.simulate_batch`` per chunk) on the same members in the same process.
- ``default_layout_ratio``: warm sweep throughput of a fresh process with no ``XLA_FLAGS``
  against one with the same layout written into ``XLA_FLAGS`` by hand; and, for
  reference, against one with memjax's layout switched off (``MEMJAX_CPU_LAYOUT=off``: one
  XLA CPU device).
- ``reproduce_wall_s``, ``reproduce_warm_wall_s``: ``memjax reproduce`` as a process, with an
  empty compilation cache and then again with the cache the first run left;
  ``calibrate_wall_s``: ``memjax calibrate --steps 60``; ``stability_wall_s``: ``memjax
  stability`` (its defaults: 64 × 64 maps and the limit cycle). The three cold figures are
  the medians of :data:`ROUNDS` rounds (``runs`` has every run), each round running every
  command once with empty caches, so that a slow spell of the shared machine (it moves a
  figure by up to a third) affects all commands alike. ``reproduce_quick_wall_s``:
  ``memjax.paper.reproduction.reproduce(quick=True)`` (2 s horizons, one road seed) in a fresh
  process with an empty cache, and ``quick_over_full`` its ratio to the full run (the measure
  by which the command's ``--quick`` was removed). ``targets`` holds
  the wall times the project aims at on the 2-core machine (reproduce ≤ 30 s cold, calibrate
  ≤ 45 s, stability ≤ 30 s, a quick run at most a third of the full run) and whether this run
  met each.
- ``sizing_wall_s``: the mem-inerter sizing of ``tests/studies/test_shimmy_sizing.py`` (30 Adam
  steps of ``memjax.studies.size_meminerter`` on ``memjax.models.shimmy.ride_objective`` over
  4 conditions of 2 s), compiled and converged, in a fresh process; ``grid_wall_s`` the
  10 × 10 × 10 ``memjax.studies.grid_search`` it is compared with.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

SWEEP_SCRIPT = r"""
import functools, json, sys, time
import jax, numpy as np
import memjax
from memjax.models.shimmy import shimmy_batch, shimmy_member
from memjax.studies import Grid, run_sweep

quick = sys.argv[1] == "quick"
seeds = range(2) if quick else range(8)
grid = Grid(load=[0, .5, 1], speed=[10., 20., 30.], gq=[16e-6, 64e-6], seed=seeds)
duration = 2.0 if quick else 10.0
member = functools.partial(shimmy_member, duration=duration)
start = time.perf_counter()
ds = run_sweep(member, grid, chunk_size=48, progress=False)
wall = time.perf_counter() - start
start = time.perf_counter()
ds = run_sweep(member, grid, chunk_size=48, progress=False)
warm = time.perf_counter() - start

# The same members straight through shimmy_batch, chunk by chunk, as run_sweep lays them out.
members = grid.members()
n = grid.size
batched = jax.jit(functools.partial(shimmy_batch, duration=duration))
chunk = ds.attrs["chunk_size"]
# Sharded over the devices as run_sweep shards a chunk, so that both use every core.
from jax.sharding import Mesh, NamedSharding, PartitionSpec
sharding = NamedSharding(Mesh(np.array(jax.devices()), ("batch",)), PartitionSpec("batch"))
def raw():
    out = []
    for i in range(0, n, chunk):
        idx = np.arange(i, min(i + chunk, n))
        idx = np.concatenate([idx, np.full(chunk - idx.size, idx[-1])])
        batch = jax.device_put({k: v[idx] for k, v in members.items()}, sharding)
        out.append(jax.block_until_ready(batched(batch)))
    return out
raw()
start = time.perf_counter()
raw()
raw_s = time.perf_counter() - start
print(json.dumps({"members": n, "duration_s": duration, "wall_s": wall, "warm_s": warm,
                  "raw_batch_s": raw_s, "n_devices": len(jax.devices()),
                  "n_failed": int(ds.attrs["n_failed"])}))
"""


SIZING_SCRIPT = r"""
import json, sys, time
import jax.numpy as jnp, optax
import memjax
from memjax.elements import FluidMemInerter
from memjax.models.shimmy import ride_objective
from memjax.studies import grid_search, size_meminerter, sizing_mode

quick = sys.argv[1] == "quick"
objective = ride_objective({"load": 0.5, "speed": jnp.array([10.0, 20.0, 10.0, 20.0]),
                            "road_class": jnp.array([0, 0, 1, 1]), "seed": jnp.arange(4)},
                           jnp.full(4, 0.25), duration=2.0)
bounds = {"D": (0.04, 0.07), "P_h": (0.008, 0.03), "r_h": (0.003, 0.008)}
steps, n = (3, 3) if quick else (30, 10)
start = time.perf_counter()
result = size_meminerter(objective, FluidMemInerter(), optax.adam(0.25), steps=steps,
                         bounds=bounds, stroke_margin=0.025)
wall = time.perf_counter() - start
start = time.perf_counter()
grid = grid_search(objective, bounds, n, stroke_margin=0.025, chunk_size=25)
grid_wall = time.perf_counter() - start
print(json.dumps({"sizing_wall_s": wall, "steps": steps, "objective": result.objective,
                  "best_step": result.step, "b0": float(result.device.b0),
                  "mode": sizing_mode(objective, ("D", "P_h", "r_h"), "auto"),
                  "grid_wall_s": grid_wall, "grid_points": n**3,
                  "grid_objective": grid.objective}))
"""


def _python_process(code: str, args: list[str], env: dict) -> dict:
    out = subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True,
                         text=True, timeout=3600)
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return json.loads(out.stdout.strip().splitlines()[-1])


def _env(**changes) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MEMJAX_CPU_LAYOUT")}
    env.update({k: v for k, v in changes.items() if v is not None})
    return env


def sweep(quick: bool) -> dict:
    mode = "quick" if quick else "full"
    default = _python_process(SWEEP_SCRIPT, [mode], _env())
    layout = (f"--xla_force_host_platform_device_count={os.cpu_count() or 1} "
              "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")
    bench = _python_process(SWEEP_SCRIPT, [mode], _env(XLA_FLAGS=layout))
    single = _python_process(SWEEP_SCRIPT, [mode], _env(MEMJAX_CPU_LAYOUT="off"))
    n = default["members"]
    return {
        "sweep_wall_s": default["wall_s"],
        "sweep_members_per_s": n / default["warm_s"],
        "sweep_over_batch": default["raw_batch_s"] / default["warm_s"],
        "default_layout_ratio": bench["warm_s"] / default["warm_s"],
        "layout_off_ratio": bench["warm_s"] / single["warm_s"],
        "runs": {"default": default, "benchmark_layout": bench, "layout_off": single},
    }


QUICK_REPRODUCE = """
import sys
from memjax.paper.reproduction import reproduce
reproduce(out=sys.argv[1], quick=True, progress=False)
"""


def _quick_reproduce(out: Path, env: dict) -> float:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", QUICK_REPRODUCE, str(out)], env=env,
                          capture_output=True, text=True, timeout=3600)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-3000:])
    return time.perf_counter() - start


def _command(args: list[str], env: dict) -> float:
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-m", "memjax.cli", *args], env=env,
                         capture_output=True, text=True, timeout=3600)
    wall = time.perf_counter() - start
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    return wall


#: Wall-time targets of the commands on the 2-core machine [s] (``quick_over_full``: a ratio).
TARGETS = {"reproduce_wall_s": 30.0, "calibrate_wall_s": 45.0, "stability_wall_s": 30.0,
           "quick_over_full": 1 / 3}


#: Rounds of the command-line figures: each round runs every command once (cold caches), so that
#: a slow spell of the shared machine affects all commands alike; the figures are the medians.
ROUNDS = 3


def command_line(quick: bool) -> dict:
    rounds = 1 if quick else ROUNDS
    runs = {"reproduce_wall_s": [], "calibrate_wall_s": [], "stability_wall_s": []}
    with tempfile.TemporaryDirectory() as tmp:
        def cache(name):
            return _env(MEMJAX_CACHE_DIR=str(Path(tmp) / name))

        steps = "3" if quick else "60"
        warm = None
        for r in range(rounds):
            env = cache(f"cache{r}")
            if quick:
                runs["reproduce_wall_s"].append(_quick_reproduce(Path(tmp) / f"r{r}", env))
            else:
                runs["reproduce_wall_s"].append(_command(
                    ["reproduce", "--out", str(Path(tmp) / f"r{r}"), "--no-progress"], env))
            if warm is None:  # again, with the cache the first run left
                warm = (_quick_reproduce(Path(tmp) / "rw", env) if quick else _command(
                    ["reproduce", "--out", str(Path(tmp) / "rw"), "--no-progress"], env))
            runs["calibrate_wall_s"].append(_command(
                ["calibrate", "--out", str(Path(tmp) / f"c{r}"), "--steps", steps,
                 "--no-progress"], cache(f"cache_calibrate{r}")))
            if not quick:
                runs["stability_wall_s"].append(_command(
                    ["stability", "--out", str(Path(tmp) / f"s{r}"), "--no-progress"],
                    cache(f"cache_stability{r}")))
        result = {k: float(np.median(v)) for k, v in runs.items() if v}
        result.update(reproduce_warm_wall_s=warm, calibrate_steps=int(steps), quick=quick,
                      rounds=rounds, runs={k: v for k, v in runs.items() if v})
        if not quick:
            result["reproduce_quick_wall_s"] = _quick_reproduce(Path(tmp) / "rq",
                                                                cache("cache_quick"))
            result["quick_over_full"] = (result["reproduce_quick_wall_s"]
                                         / result["reproduce_wall_s"])
            result["targets"] = {k: {"target": t, "measured": result[k],
                                     "met": bool(result[k] <= t)}
                                 for k, t in TARGETS.items()}
    return result


def sizing(quick: bool) -> dict:
    return _python_process(SIZING_SCRIPT, ["quick" if quick else "full"], _env())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=str(HERE / "studies.json"))
    parser.add_argument("--only", choices=("sweep", "cli", "sizing"), default=None)
    args = parser.parse_args()
    machine = {"platform": platform.platform(), "processor": platform.processor(),
               "cpu_count": os.cpu_count(), "python": platform.python_version(),
               "load_average_start": os.getloadavg(),
               "versions": {p: importlib.metadata.version(p) for p in ("memjax", "jax",
                                                                      "diffrax")},
               "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    results = {"machine": machine, "quick": args.quick}
    if args.only and Path(args.out).exists():
        # one section rerun: the others are kept, each section with the machine it ran on
        results = json.loads(Path(args.out).read_text())
        results.setdefault("machine_by_section", {})[args.only] = machine
    if args.only in (None, "sweep"):
        results["sweep"] = sweep(args.quick)
        print(json.dumps(results["sweep"], indent=1))
    if args.only in (None, "cli"):
        results["command_line"] = command_line(args.quick)
        print(json.dumps(results["command_line"], indent=1))
    if args.only in (None, "sizing"):
        results["sizing"] = sizing(args.quick)
        print(json.dumps(results["sizing"], indent=1))
    machine["load_average_end"] = os.getloadavg()
    Path(args.out).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
