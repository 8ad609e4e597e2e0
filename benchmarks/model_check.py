"""What the check of a model before its first run costs, on the shimmy model.

:func:`memjax.simulate` checks a system's functions once at the initial state before its first
run (memjax/engine/_modelcheck.py: an abstract evaluation of their output shapes and one
compiled evaluation under checkify's index checks). This measures, on the integrated shimmy
model over the pulse road:

- the first ``simulate`` call (tracing, compilation and the run) with the check on and off,
  each in a fresh process, alternating on/off, `REPEATS` times each: min and median, and the
  ratio of each "on" process to the "off" process after it (similar load);
- the check's own time in the "on" processes (the first call of the check);
- a warm call (same shapes, compiled program reused) with the check on and off: the median of
  `WARM_CALLS` calls per process, and the check's own look-up time on a warm call.

Run ``python benchmarks/model_check.py``; it writes benchmarks/model_check.json.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

REPEATS = 5
WARM_CALLS = 20
T1 = 0.5  # a short pulse run: the first call is dominated by compilation

CHILD = r"""
import json, sys, time
import jax
import memjax
from memjax.engine import _modelcheck, _problem
from memjax.models.shimmy import ShimmyParams, integrated_system, pulse_road, initial_state

enabled = sys.argv[1] == "on"
_modelcheck.ENABLED = enabled
check_times = []
_inner = _problem.check_model

def timed_check(*a, **k):
    start = time.perf_counter()
    _inner(*a, **k)
    check_times.append(time.perf_counter() - start)

_problem.check_model = timed_check
# JAX's one-time set-up (backend, first lowering) before the clock starts, in both modes.
jax.jit(lambda x: x + 1).lower(1.0).compile()(1.0)
params = ShimmyParams()
road = pulse_road(params)
system = integrated_system()
state0 = initial_state(params)
ts = jax.numpy.linspace(0.0, T1, 51)

def call():
    sol = memjax.simulate(system, state0, (params, road), t1=T1, ts=ts)
    sol.state.x.block_until_ready()
    return sol

start = time.perf_counter()
sol = call()
first = time.perf_counter() - start
assert int(sol.status) == 0, sol.status
warm = []
for _ in range(WARM_CALLS):
    start = time.perf_counter()
    call()
    warm.append(time.perf_counter() - start)
print(json.dumps({"first_call_s": first, "check_first_s": check_times[0],
                  "check_warm_s": statistics.median(check_times[1:]),
                  "warm_call_s": statistics.median(warm)}))
"""


def _child(mode: str) -> dict:
    code = f"T1 = {T1}\nWARM_CALLS = {WARM_CALLS}\nimport statistics\n" + CHILD
    env = dict(os.environ)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)  # every process compiles afresh
    out = subprocess.run([sys.executable, "-c", code, mode], capture_output=True, text=True,
                         check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> dict:
    runs = {"on": [], "off": []}
    for _ in range(REPEATS):
        for mode in ("on", "off"):
            runs[mode].append(_child(mode))

    def stats(mode, field):
        values = [r[field] for r in runs[mode]]
        return {"min": min(values), "median": statistics.median(values), "all": values}

    first_on, first_off = stats("on", "first_call_s"), stats("off", "first_call_s")
    pairs = [a["first_call_s"] / b["first_call_s"] for a, b in zip(runs["on"], runs["off"])]
    warm_on, warm_off = stats("on", "warm_call_s"), stats("off", "warm_call_s")
    result = {
        "what": "integrated shimmy model, pulse road, memjax.simulate (adaptive Tsit5), "
                f"t1 = {T1} s; first call = trace + compile + run in a fresh process",
        "machine": "2-core CPU shared with other jobs (loaded)",
        "repeats": REPEATS, "warm_calls_per_process": WARM_CALLS,
        "first_call_s": {"check_on": first_on, "check_off": first_off},
        "first_call_ratio_on_over_off": {
            "min": first_on["min"] / first_off["min"],
            "median": first_on["median"] / first_off["median"]},
        # Each "on" process and the "off" process right after it ran under similar load.
        "first_call_paired_ratio_on_over_off": {
            "min": min(pairs), "median": statistics.median(pairs), "all": pairs},
        "check_first_s": stats("on", "check_first_s"),
        "check_share_of_first_call": statistics.median(
            r["check_first_s"] / r["first_call_s"] for r in runs["on"]),
        "warm_call_s": {"check_on": warm_on, "check_off": warm_off},
        "check_warm_s": stats("on", "check_warm_s"),
        "check_share_of_warm_call": statistics.median(
            r["check_warm_s"] / r["warm_call_s"] for r in runs["on"]),
    }
    path = Path(__file__).with_name("model_check.json")
    path.write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    print(json.dumps(main(), indent=2))
