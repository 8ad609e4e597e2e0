"""Running the cases of the reproduction: both methods on the pulse (Table 4) and random-road
(Table 5) cases, each set in one batched call per method, with the statistics taken over the
window both runs reached. The pulse cases (eq 79) run adaptively (``simulate_shimmy``,
rtol 1e-8, one case after the other through one compiled program: the pulse tables are defined
by these runs); the random-road
cases (eq 80) take the equal steps that ``simulate_shimmy`` takes on a random road, the whole
set in lockstep (``memjax.simulate_batch``: the same steps, equal to ``jax.vmap`` of
``simulate_shimmy`` to rounding), the cases of several road seeds in one batch if asked
(:func:`random_cases_by_seed`).

The two methods' batches are independent: they run side by side from two threads, each on its
own XLA CPU device (memjax's CPU layout gives one single-threaded device per core), so the runs
take both cores. Their tracing holds Python's lock, and their compilations gain nothing from
running side by side (docs/performance.md has the measurements). The adaptive programs are compiled
afresh by every process (diffrax checks the save times with ``equinox.error_if``, a host
callback, and JAX does not keep programs with host callbacks in its persistent cache;
docs/command_line.md), so their compilation is what a second ``memjax reproduce`` waits for.

Each case is compared over the time both methods reached: if one run stops (e.g. a
mem-inerter stroke leaves its domain on either side), both statistics are taken over
``[0, t_stop − STOP_MARGIN]``, inside the domain, and the tables mark the case as stopped (its
values are then not in the headline error range); the run never crashes the job.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ...engine import simulate_batch
from ...models.shimmy import (
    INDICATOR_UNITS,
    INDICATORS,
    ROAD_SUBSTEPS,
    TABLE5_CASES,
    RandomRoad,
    ShimmyParams,
    indicator_values,
    initial_state,
    liftoff_fraction,
    lowest_stroke,
    peak_stroke,
    pulse_road,
    random_road,
    relative_error,
    system_for,
    time_series,
)
from ...models.shimmy import simulate_shimmy as _simulate_shimmy

#: The load cases of Table 4, in order.
LOADS = ("none", "half", "full")
#: Conditions of the random-road runs: the four cases of Table 5 and the half load of Fig 13
#: ("3h": class B, 30 m/s, Fig 13's load rate 0.5). The one home of these cases; the
#: stability study's parallel-damper variant runs the same.
RANDOM_CASES = {**{str(k): v for k, v in TABLE5_CASES.items()},
                "3h": {"road_class": "B", "v": 30.0, "load": "half"}}
#: Seed of the random roads (not given by the paper); all cases share it (see module docstring).
ROAD_SEED = 0
#: Save interval of all runs [s] (the statistics are taken over these samples).
SAVE_DT = 1e-3
#: Road seeds of the seed-median table of Table 5 (full run only): RMS errors over 10 s scatter
#: from road to road, so the trends of Figs 11-13 are judged on the median over these roads.
MEDIAN_SEEDS = tuple(range(8))
#: When a run stops early, the statistics of both methods end this long before the stop [s]
#: (its last step may have crossed the limit); the parallel-damper variant uses it too.
STOP_MARGIN = 0.01
#: Horizons of ``--quick`` [s]: a smoke test, not a result.
QUICK_PULSE_DURATION = 2.0
QUICK_RANDOM_DURATION = 2.0

#: The indicators' units (:data:`~memjax.models.shimmy.INDICATOR_UNITS`) as the tables print
#: them, with the exponent typeset (``m/s²``).
UNITS = {k: unit.replace("^2", "²") for k, unit in INDICATOR_UNITS.items()}
LABELS = {"BA": "BA", "SWS_L": "SWS_L", "SWS_R": "SWS_R", "DTL_L": "DTL_L", "DTL_R": "DTL_R",
          "theta1": "θ1", "theta2": "θ2", "theta3": "θ3", "BRAA": "BRAA"}
METHODS = ("integrated", "classical")


@dataclasses.dataclass(frozen=True)
class CaseResult:
    """Both methods on one case (numpy values, one batch member).

    **Fields:**

    - `name`: case label (``"none"``, ``"half"``, ``"full"`` or ``"1"`` ... ``"4"``, ``"3h"``).
    - `statistic`: ``"ptp"`` or ``"rms"``.
    - `integrated`, `classical`, `error`: ``{indicator: float}``; the relative error is
      ``|classical − integrated| / |integrated|``.
    - `status`, `message`, `t_final`: per method.
    - `window_end`: end of the common window of the statistics [s]: ``t1``, or
      :data:`STOP_MARGIN` before the earlier stop if a run stopped.
    - `liftoff`: per method, fraction of samples in the window with ``F_z ≤ 0``,
      ``(left, right)``.
    - `peak_stroke`: per method, largest mem-inerter stroke in the window [m],
      ``(left, right)``.
    - `num_steps`: per method.
    - `series`: ``{method: {indicator: (T,) array}}`` and ``"t"``, or ``None``.
    - `lowest_stroke`: per method, lowest mem-inerter stroke in the window [m],
      ``(left, right)`` (the domain is −w/2 < x < w/2), or ``None``.
    """

    name: str
    statistic: str
    integrated: dict
    classical: dict
    error: dict
    status: dict
    message: dict
    t_final: dict
    window_end: float
    liftoff: dict
    peak_stroke: dict
    num_steps: dict
    series: dict | None = None
    lowest_stroke: dict | None = None

    @property
    def ok(self) -> bool:
        """Both methods reached the end of the run."""
        return all(code == 0 for code in self.status.values())


def stack_cases(trees):
    """One batch from per-case pytrees of equal structure (parameters, roads): each leaf
    stacked along a new leading axis, the batch axis of :func:`run_cases`. Stacked on the host
    (NumPy), except typed PRNG keys: eager ``jnp.stack`` compiles a program per leaf shape."""
    def stack(*leaves):
        if any(isinstance(a, jax.Array) and jnp.issubdtype(a.dtype, jax.dtypes.prng_key)
               for a in leaves):
            return jnp.stack(leaves)
        return np.stack([np.asarray(a) for a in leaves])

    return jax.tree.map(stack, *trees)


@eqx.filter_jit
def _run_one(params, road, ts, t1, method):
    return _simulate_shimmy(params, road, method=method, t1=t1, ts=ts)


def _run_adaptive(params, roads, ts, t1, method):
    """The pulse cases one after the other through one compiled adaptive run, stacked into
    one batch: what ``jax.vmap`` of ``simulate_shimmy`` gives, to rounding (its batched
    program takes longer to trace and compile than the three runs take; docs/performance.md)."""
    return stack_cases([_run_one(p, r, ts, t1, method) for p, r in zip(params, roads)])


def _run_lockstep(params, roads, ts, t1, method):
    """The random-road cases in lockstep: the equal steps of ``simulate_shimmy`` on a random
    road (``road.dt / ROAD_SUBSTEPS``), the whole batch in one ``memjax.simulate_batch``."""
    system = system_for(method)
    states = stack_cases([initial_state(p, method) for p in params])
    params, roads = stack_cases(params), stack_cases(roads)
    steps = int(round(t1 / float(roads.dt))) * ROAD_SUBSTEPS
    sol = simulate_batch(system, states, (params, roads), t1=t1, ts=np.asarray(ts),
                         steps=steps)
    # The save times per member, as jax.vmap(simulate) gives them.
    return eqx.tree_at(lambda s: s.ts, sol, np.broadcast_to(np.asarray(sol.ts),
                                                            sol.valid.shape))


def _run(params, roads, ts, t1, method):
    """One method's cases (lists of per-case parameters and roads) by the path their road
    type takes (module docstring), as one batch."""
    if isinstance(roads[0], RandomRoad):
        return _run_lockstep(params, roads, ts, t1, method)
    return _run_adaptive(params, roads, ts, t1, method)


def _common_window(*sols):
    """The window the statistics are taken over: up to the earliest end of the runs, and,
    if any stopped, :data:`STOP_MARGIN` before it (a stopped run's last step may have crossed
    the stroke limit, and the samples inside that step are interpolated from it)."""
    end = sols[0].t_final
    ok = sols[0].status == 0
    for sol in sols[1:]:
        end, ok = jnp.minimum(end, sol.t_final), ok & (sol.status == 0)
    end = jnp.where(ok, end, end - STOP_MARGIN)
    return jnp.zeros_like(end), end


@eqx.filter_jit
def _evaluate_batch(sol_i, sol_c, params, roads, statistic):
    def one(si, sc, p, road):
        window = _common_window(si, sc)
        out = {"window_end": window[1]}
        for method, sol in (("integrated", si), ("classical", sc)):
            out[method] = indicator_values(sol, p, road, statistic, window)
            out[method + "_liftoff"] = liftoff_fraction(sol, p, road, window)
            out[method + "_stroke"] = peak_stroke(sol, p, window)
            out[method + "_lowest"] = lowest_stroke(sol, p, window)
            out[method + "_series"] = time_series(sol, p, road)
        return out

    return jax.vmap(one)(sol_i, sol_c, params, roads)


@eqx.filter_jit
def _one_method_statistics(sol, params, roads, statistic):
    def one(s, p, road):
        window = _common_window(s)
        return indicator_values(s, p, road, statistic, window), s.status, s.t_final

    return jax.vmap(one)(sol, params, roads)


def run_method(params, roads, *, t1: float, method: str, statistic: str,
               save_dt: float = SAVE_DT):
    """One method on cases that share shapes, by the reproduction's paths (adaptive runs on a
    pulse, lockstep on a random road, as :func:`run_cases`), each case's
    statistic over its own valid window (ending :data:`STOP_MARGIN` before a stop).

    **Arguments:**

    - `params`, `roads`: one :class:`ShimmyParams` and one road per case (same road type and
      shapes, same static fields).
    - `t1`: end time [s] (concrete); `save_dt`: save interval [s].
    - `method`: ``"integrated"`` or ``"classical"``; `statistic`: ``"ptp"`` or ``"rms"``.

    **Returns:**

    ``(values, status, t_final)``: ``{indicator: (N,) array}``, ``(N,)`` status codes and
    ``(N,)`` end times.
    """
    system_for(method)  # build (and cache) the system outside any trace
    ts = jnp.linspace(0.0, t1, int(round(t1 / save_dt)) + 1)
    sol = _run(params, roads, ts, t1, method)
    batch_params, batch_roads = stack_cases(params), stack_cases(roads)
    values, status, t_final = _one_method_statistics(sol, batch_params, batch_roads, statistic)
    return ({k: np.asarray(v) for k, v in values.items()}, np.asarray(status),
            np.asarray(t_final))


def run_cases(names, params, roads, *, t1: float, statistic: str, save_dt: float = SAVE_DT,
              keep_series=(), on_method: Callable[[str], None] | None = None) -> dict:
    """Run cases that share shapes with both methods: one compiled program per method
    (adaptive runs on a pulse, lockstep on a random road), the two methods side by side from two
    threads, each on its own device when there are several (module docstring).

    **Arguments:**

    - `names`: case labels (any hashable values).
    - `params`, `roads`: one :class:`ShimmyParams` and one road per case (same road type and
      shapes, same static fields).
    - `t1`: end time [s] (concrete).
    - `statistic`: ``"ptp"`` or ``"rms"``.
    - `save_dt`: save interval [s].
    - `keep_series`: names of the cases whose time series are kept (for figures).
    - `on_method`: called with the method name after each batched run (progress).

    **Returns:**

    ``{name: CaseResult}``.
    """
    for method in METHODS:
        system_for(method)  # build (and cache) the systems outside any trace
    ts = jnp.linspace(0.0, t1, int(round(t1 / save_dt)) + 1)
    devices = jax.devices()

    def run(method, device):
        # On its own device, so that the two methods run side by side (memjax's CPU layout
        # gives one single-threaded XLA device per core).
        with jax.default_device(device):
            return jax.block_until_ready(_run(params, roads, ts, t1, method))

    with ThreadPoolExecutor(max_workers=min(len(METHODS), len(devices))) as pool:
        futures = {m: pool.submit(run, m, devices[i % len(devices)])
                   for i, m in enumerate(METHODS)}
        sols = {}
        for method in METHODS:
            sols[method] = jax.device_put(futures[method].result(), devices[0])
            if on_method is not None:
                on_method(method)
    batch_params, batch_roads = stack_cases(params), stack_cases(roads)
    ev = jax.device_get(_evaluate_batch(sols["integrated"], sols["classical"], batch_params,
                                        batch_roads, statistic))
    codes = {m: np.asarray(jax.device_get(sols[m].status)) for m in METHODS}
    t_final = {m: np.asarray(jax.device_get(sols[m].t_final)) for m in METHODS}
    steps = {m: np.asarray(jax.device_get(sols[m].num_steps)) for m in METHODS}
    messages = sols["integrated"].messages
    results = {}
    for i, name in enumerate(names):
        vi = {k: float(ev["integrated"][k][i]) for k in INDICATORS}
        vc = {k: float(ev["classical"][k][i]) for k in INDICATORS}
        series = None
        if name in keep_series:
            series = {"t": np.asarray(ts)}
            for m in METHODS:
                series[m] = {k: np.asarray(ev[m + "_series"][k][i]) for k in INDICATORS}
        results[name] = CaseResult(
            name=name, statistic=statistic, integrated=vi, classical=vc,
            error={k: float(relative_error(vc[k], vi[k])) for k in INDICATORS},
            status={m: int(codes[m][i]) for m in METHODS},
            message={m: messages[int(codes[m][i])] for m in METHODS},
            t_final={m: float(t_final[m][i]) for m in METHODS},
            window_end=float(ev["window_end"][i]),
            liftoff={m: [float(x) for x in ev[m + "_liftoff"][i]] for m in METHODS},
            peak_stroke={m: [float(x) for x in ev[m + "_stroke"][i]] for m in METHODS},
            num_steps={m: int(steps[m][i]) for m in METHODS}, series=series,
            lowest_stroke={m: [float(x) for x in ev[m + "_lowest"][i]] for m in METHODS})
    return results


def pulse_cases(*, duration: float | None = None, keep_series=("none",), on_method=None,
                **overrides) -> dict:
    """The three load cases of Table 4 under the pulse of eq 79, both methods.

    **Arguments:**

    - `duration`: run length and PTP window [s] (default ``pulse_duration``, 5 s).
    - `keep_series`, `on_method`: see :func:`run_cases`.
    - `overrides`: passed to :meth:`ShimmyParams.for_load` (e.g. ``pulse_length=2.0``).

    **Returns:**

    ``{load: CaseResult}``.
    """
    params = [ShimmyParams.for_load(load, **overrides) for load in LOADS]
    t1 = float(params[0].pulse_duration) if duration is None else float(duration)
    roads = [pulse_road(p) for p in params]
    return run_cases(LOADS, params, roads, t1=t1, statistic="ptp", keep_series=keep_series,
                     on_method=on_method)


def random_cases(cases=None, *, duration: float | None = None, seed: int = ROAD_SEED,
                 keep_series=("2",), on_method=None, **overrides) -> dict:
    """Random-road cases (Table 5 and the half load of Fig 13), both methods.

    **Arguments:**

    - `cases`: labels of :data:`RANDOM_CASES` (default all).
    - `duration`: run length and RMS window [s] (default ``random_duration``, 10 s).
    - `seed`: key of the road noise, shared by all cases.
    - `keep_series`, `on_method`: see :func:`run_cases`.
    - `overrides`: passed to :meth:`ShimmyParams.for_load`.

    **Returns:**

    ``{case: CaseResult}``.
    """
    return random_cases_by_seed((seed,), cases, duration=duration,
                                keep_series=[(seed, name) for name in keep_series],
                                on_method=on_method, **overrides)[seed]


def random_cases_by_seed(seeds, cases=None, *, duration: float | None = None, keep_series=(),
                         on_method=None, **overrides) -> dict:
    """:func:`random_cases` for several road seeds at once: every case on the road of every
    seed, all in one batch per method (the runs are independent; one lockstep batch of
    ``len(seeds) × len(cases)`` members costs far less than one batch per seed).

    **Arguments:**

    - `seeds`: keys of the road noise (each shared by all cases of that seed).
    - `cases`, `duration`, `on_method`, `overrides`: as for :func:`random_cases`.
    - `keep_series`: ``(seed, case)`` pairs whose time series are kept.

    **Returns:**

    ``{seed: {case: CaseResult}}``.
    """
    seeds = tuple(seeds)
    names = tuple(RANDOM_CASES) if cases is None else tuple(cases)
    labels, params, roads = [], [], []
    for seed in seeds:
        for name in names:
            c = RANDOM_CASES[name]
            p = ShimmyParams.for_load(c["load"], **{"v": c["v"], **overrides})
            labels.append((seed, name))
            params.append(p)
            roads.append(random_road(jax.random.key(seed), c["road_class"], params=p,
                                     duration=duration))
    t1 = roads[0].duration
    results = run_cases(labels, params, roads, t1=t1, statistic="rms",
                        keep_series=tuple(tuple(k) for k in keep_series), on_method=on_method)
    return {seed: {name: dataclasses.replace(results[(seed, name)], name=name)
                   for name in names} for seed in seeds}
