"""Throughput, gradient cost and accuracy of memjax on the shimmy model (paper Section 6.2).

    python benchmarks/run.py            # the full benchmark (about 6 minutes on 2 cores)
    python benchmarks/run.py --quick    # a smoke test of every measurement (smaller batches)

Prints a table and writes ``benchmarks/results.json`` (``--out`` to change). What is measured
(all float64, one process, the ratios from timings taken in the same run):

- ``pulse_curve``: pulse runs per second (5 s pulse, v = 10 m/s, integrated method) for batch
  sizes 1 ... 4096 over parameter variations (sprung mass 600-960 kg, i.e. no to full load,
  and initial shimmy angle 0.01-0.03 rad), each run ending with its nine PTP indicators. The
  fast path of ``benchmarks/fast_path.py``: fixed 2 ms Tsit5 steps, the batch in lockstep
  (``memjax.simulate_batch``), only the indicator signals saved and their extrema taken inside
  the loop (``memjax.Extrema``); ``pulse_sims_per_s`` is the best batch size.
  ``pulse_history`` is the same loop keeping the saved history, and ``pulse_vmap`` the same
  method as ``jax.vmap`` of ``memjax.simulate``, both at batch 256, in the same run.
- ``accuracy``: the fast path's PTP indicators against the adaptive Tsit5 reference at
  rtol 1e-9 / atol 1e-12, on the nominal case and four corners of the sweep (max relative
  difference); the same for adaptive rtol 1e-6 and for SciPy.
- ``random_sims_per_s``: 10 s class-B random road at 20 m/s (RMS indicators), fixed 1 ms steps
  (the road grid), one road realisation per batch member.
- ``scipy_pulse_sims_per_s``: ``scipy.integrate.solve_ivp`` RK45 at rtol 1e-6 / atol 1e-9 on
  the NumPy equations of ``benchmarks/shimmy_numpy.py``; first checked to give memjax's
  accelerations at random states to 1e-10.
- ``grad_over_forward``: reverse-mode gradient of the RMS body acceleration with respect to
  the mem-inerter geometry (D, P_h, r_h) of every member of a lockstep batch, over the time of
  the same forward run; ``jacfwd_over_forward`` the same with ``jax.jacfwd`` and
  ``diffrax.ForwardMode()``. ``derivatives_vmap`` the same for ``jax.vmap`` of
  ``memjax.simulate``. ``derivatives.grad_no_checkpoint_over_forward``: the gradient with
  every residual of every step stored (``simulate_batch(checkpoint=False)``).
- ``vector_field``: one evaluation of the lockstep loop's batched vector field (batch 64), its
  VJP and its JVP along 3 tangents, each timed in a loop of 2,000 in one program: since a
  reverse-mode gradient takes one VJP per evaluation of the forward run, ``vjp_over_eval`` is
  about the least ``grad_over_forward`` that storing or recomputing can reach on this machine.
- ``compile_s_forward``, ``compile_s_grad``: tracing + XLA compilation (ahead of time,
  ``jit(...).lower(...).compile()``) of the batched forward (at the best batch size) and
  gradient programs.

Times are wall-clock with ``jax.block_until_ready``. Every program is compiled ahead of time,
so no run time contains compilation; for the pulse curve, batches up to 256 take the best of
3 runs after a warm-up run and batch 1024 and 4096 the best of 2 runs, in each of two passes
through all sizes (the best of both counts: the shared machine's speed drifts over tens of
seconds); the other figures come from one pass.
The machine is shared: the load average at the start and end is recorded with the results.

Batch layout: memjax's default CPU layout, which ``import memjax`` sets before JAX starts (one
single-threaded XLA CPU device per core, unless ``XLA_FLAGS`` names a device count or
``MEMJAX_CPU_LAYOUT=off``; see ``memjax``'s module docstring); each batch is split across the
devices. ``layout_default_xla`` measures batch 256 with XLA's defaults (memjax's layout
switched off, no ``XLA_FLAGS``). The helpers live in ``benchmarks/timing.py`` (compilation and
timing) and ``benchmarks/gradient_cost.py`` (the derivative measurements).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import diffrax  # noqa: E402
import equinox as eqx  # noqa: E402
import fast_path as fp  # noqa: E402
import gradient_cost  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import scipy  # noqa: E402
import scipy.integrate  # noqa: E402
import shimmy_numpy as sn  # noqa: E402
from timing import compiled, log, max_rel, peak_rss_mb, shard, timed  # noqa: E402

import memjax  # noqa: E402
from memjax.models.shimmy import (  # noqa: E402
    INDICATORS,
    ShimmyParams,
    indicator_signals,
    initial_state,
    integrated_system,
    pulse_road,
    random_road,
)

TARGETS = {"pulse_sims_per_s": (">=", 500.0), "speedup_vs_scipy": (">=", 150.0),
           "grad_over_forward": ("<=", 3.0), "compile_s_forward": ("<=", 10.0),
           "compile_s_grad": ("<=", 20.0), "fast_path_max_rel_diff": ("<=", 1e-6)}


def machine_info() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    dev = jax.devices()[0]
    return {"cpu": cpu, "cores": os.cpu_count(), "jax_device_kind": dev.device_kind,
            "jax_platform": dev.platform, "jax_devices": len(jax.devices()),
            "xla_flags": os.environ.get("XLA_FLAGS", ""), "python": platform.python_version(),
            "jax": jax.__version__, "diffrax": diffrax.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__,
            "load_average_at_start": [round(v, 2) for v in os.getloadavg()]}


# -- checks ----------------------------------------------------------------------------------

def check_numpy_equations(seed: int = 1, samples: int = 5) -> float:
    """Max relative difference between the hand-written accelerations (and slip rates) and
    memjax's, at random states inside the pulse."""
    rng = np.random.default_rng(seed)
    system = integrated_system()
    acc = eqx.filter_jit(system.accelerations)
    worst = 0.0
    for load in ("none", "full"):
        p = ShimmyParams.for_load(load)
        road = pulse_road(p)
        c = sn.constants(p)
        for _ in range(samples):
            t = rng.uniform(0.02, 0.48)
            x = rng.normal(0.0, 0.01, 9)
            x[4:6] = sn.pulse(t, c) + rng.uniform(-0.006, 0.006, 2)  # tire loaded
            x[6:8] = c["r"] * x[4:6] - rng.uniform(-0.04, 0.045, 2)  # usable stroke
            v, alpha = rng.normal(0.0, 0.3, 9), rng.normal(0.0, 0.02, 2)
            state = system.initial_state(x, v, alpha, zeta0=rng.normal(0.0, 0.01, 9))
            a_mj = np.asarray(acc(t, state, (p, road)))
            r_mj = np.asarray(system.aux_derivative(t, state, (p, road)))
            a_np, r_np = sn.rhs_parts(t, x.tolist(), v.tolist(), alpha.tolist(), c)
            worst = max(worst, float(np.max(np.abs(a_mj - a_np)) / np.max(np.abs(a_mj))),
                        float(np.max(np.abs(r_mj - r_np)) / np.max(np.abs(r_mj))))
    return worst


ACCURACY_CASES = [(600.0, 0.02), (600.0, 0.01), (600.0, 0.03), (960.0, 0.01), (960.0, 0.03)]


def accuracy(fast_b1) -> dict:
    """PTP indicators of the fast path and of adaptive rtol 1e-6 against the rtol-1e-9
    reference, one run at a time (batch of 1)."""
    ref_exe, ref_compile = compiled(fp.pulse_ptp, fp.batch_params([600.0], [0.02]),
                                    kind="reference")
    ada_exe, _ = compiled(fp.pulse_ptp, fp.batch_params([600.0], [0.02]), kind="adaptive")
    out = {"reference": "adaptive Tsit5, rtol 1e-9, atol 1e-12, PTP on the 1 ms save grid",
           "cases_m_b_theta0": ACCURACY_CASES, "fast_path_per_case": [],
           "adaptive_rtol1e-6_per_case": [], "reference_compile_s": ref_compile}
    worst_name = None
    for m_b, th in ACCURACY_CASES:
        batch = fp.batch_params([m_b], [th])
        ref, status = ref_exe(batch)
        assert int(status[0]) == 0, "reference run failed"
        fast, _ = fast_b1(batch)
        ada, _ = ada_exe(batch)
        rel = np.abs(np.asarray(fast[0]) / np.asarray(ref[0]) - 1.0)
        out["fast_path_per_case"].append(float(rel.max()))
        out["adaptive_rtol1e-6_per_case"].append(max_rel(ada[0], ref[0]))
        if rel.max() >= max(out["fast_path_per_case"]):
            worst_name = INDICATORS[int(rel.argmax())]
        if (m_b, th) == ACCURACY_CASES[0]:
            out["reference_ptp_nominal"] = fp.indicator_dict(ref[0])
            out["fast_path_rel_diff_nominal"] = dict(zip(INDICATORS, rel.tolist()))
    out["fast_path_max_rel_diff"] = max(out["fast_path_per_case"])
    out["fast_path_worst_indicator"] = worst_name
    out["adaptive_rtol1e-6_max_rel_diff"] = max(out["adaptive_rtol1e-6_per_case"])
    return out


# -- throughput ------------------------------------------------------------------------------

def pulse_curve(sizes, repeats_for, passes: int = 2) -> tuple[dict, dict, object]:
    """Pulse runs per second for each batch size: the best over `passes` passes through all
    sizes (each pass the best of ``repeats_for(size)`` runs). The machine is shared and its
    speed changes over tens of seconds (the same program measured 380-513 runs/s at batch 256
    in runs minutes apart), so the passes are spread in time rather than run back to back."""
    curve, compile_s, exes = {}, {}, {}
    for size in sizes:
        batch = shard(fp.batch_params(*fp.sweep_grid(size)), size)
        exes[size] = (compiled(fp.pulse_ptp, batch, kind="fast"), batch)
        compile_s[size] = exes[size][0][1]
    for n in range(passes):
        for size in sizes:
            (exe, c), batch = exes[size]
            repeats, warm = repeats_for(size)
            t, (_, status) = timed(exe, batch, repeats=repeats, warmup=warm and n == 0)
            assert np.all(np.asarray(status) == 0), "a fast-path run failed"
            curve[size] = max(curve.get(size, 0.0), size / t)
            log(f"  pulse fast path  batch {size:5d}, pass {n + 1}: {size / t:8.1f} sims/s  "
                f"({t:.3f} s per batch, compile {c:.1f} s)")
    fast_b1 = exes[sizes[0]][0][0] if sizes[0] == 1 else None
    return curve, compile_s, fast_b1


def adaptive_throughput(size: int, repeats: int) -> dict:
    batch = shard(fp.batch_params(*fp.sweep_grid(size)), size)
    exe, c = compiled(fp.pulse_ptp, batch, kind="adaptive")
    t, (_, status) = timed(exe, batch, repeats=repeats)
    assert np.all(np.asarray(status) == 0), "an adaptive run failed"
    return {"batch": size, "sims_per_s": size / t, "compile_s": c}


def random_throughput(size: int, repeats: int, duration: float = 10.0,
                      accuracy_check: bool = True) -> dict:
    """10 s class-B random road at 20 m/s: fixed steps on the 1 ms road grid."""
    params = ShimmyParams.for_load("none", v=20.0)
    ts = fp.save_times(duration)
    steps = int(round(duration / 1e-3))

    def rms(sol):
        return memjax.masked_rms(sol.saved, sol.valid[..., None], axis=-2)

    def one(key, steps):
        road = random_road(key, "B", params=params, duration=duration)
        sol = memjax.simulate(integrated_system(), initial_state(params), (params, road),
                              t1=duration, ts=ts, steps=steps, save_fn=indicator_signals)
        return rms(sol), sol.status, sol.t_final

    def lockstep(keys):
        # The fast path: the whole batch in lockstep, one road realisation per member.
        roads = jax.vmap(lambda k: random_road(k, "B", params=params, duration=duration))(keys)
        batch = jax.tree_util.tree_map(lambda a: jnp.broadcast_to(a, (size,) + a.shape),
                                       params)
        states = jax.vmap(initial_state)(batch)
        sol = memjax.simulate_batch(integrated_system(), states, (batch, roads), t1=duration,
                                    ts=ts, steps=steps, save_fn=indicator_signals)
        return rms(sol), sol.status, sol.t_final

    run = jax.jit(lockstep)
    keys = shard(jax.random.split(jax.random.key(0), size), size)
    exe, c = compiled(run, keys)
    t, (rms_fast, status, t_final) = timed(exe, keys, repeats=repeats, warmup=False)
    out = {"batch": size, "sims_per_s": size / t, "compile_s": c, "step_s": 1e-3,
           "layout": "lockstep (memjax.simulate_batch)",
           "members_reaching_t1": int(np.sum(np.asarray(status) == 0)),
           "mean_t_final_s": float(np.mean(np.asarray(t_final)))}
    if accuracy_check:
        # RMS indicators of one road at 1 ms steps against 0.5 ms steps (same road grid;
        # simulate_shimmy's default), the latter by jax.vmap(simulate).
        first = int(np.argmax(np.asarray(status) == 0))  # a member that reached t1
        fine = jax.jit(lambda k: jax.vmap(lambda kk: one(kk, 2 * steps))(k))
        rms_fine, st_fine, _ = fine(jax.device_put(keys[first:first + 1], jax.devices()[0]))
        ok = int(status[first]) == 0 and int(st_fine[0]) == 0
        out["rms_rel_diff_vs_half_step"] = (max_rel(rms_fast[first], rms_fine[0]) if ok
                                            else None)
    return out


def default_layout(size: int) -> dict | None:
    """The fast path at one batch size with XLA's default CPU setup (one device, intra-op
    threads: memjax's layout switched off), in a subprocess (the flags are fixed when JAX
    starts)."""
    import subprocess

    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); import run; "
            f"print(len(run.jax.devices())); print(run.curve_point({size}))")
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    env["MEMJAX_CPU_LAYOUT"] = "off"
    try:
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=300, check=True).stdout.strip().splitlines()
        return {"batch": size, "sims_per_s": float(out[-1]), "xla_flags": "",
                "jax_devices": int(out[-2])}
    except (subprocess.SubprocessError, ValueError, IndexError) as err:
        return {"batch": size, "error": repr(err)}


def curve_point(size: int, repeats: int = 1) -> float:
    batch = shard(fp.batch_params(*fp.sweep_grid(size)), size)
    exe, _ = compiled(fp.pulse_ptp, batch, kind="fast")
    t, _ = timed(exe, batch, repeats=repeats, warmup=False)
    return size / t


# -- SciPy baseline --------------------------------------------------------------------------

def scipy_pulse(repeats: int) -> dict:
    p = ShimmyParams.for_load("none")
    c = sn.constants(p)
    rhs = sn.make_rhs(c)
    y0 = sn.initial_state(p)
    t_eval = np.asarray(fp.save_times())
    rtol, atol = fp.ADAPTIVE_TOLS
    best, sol, ind = float("inf"), None, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        sol = scipy.integrate.solve_ivp(rhs, (0.0, fp.T1), y0, method="RK45", rtol=rtol,
                                        atol=atol, t_eval=t_eval)
        ind = sn.ptp_indicators(sol.t, sol.y, c)
        best = min(best, time.perf_counter() - t0)
    assert sol.status == 0
    return {"sims_per_s": 1.0 / best, "seconds_per_sim": best, "nfev": int(sol.nfev),
            "ptp": ind, "method": "RK45", "rtol": rtol, "atol": atol}


# -- report ----------------------------------------------------------------------------------

def verdicts(results: dict) -> dict:
    out = {}
    for key, (op, bound) in TARGETS.items():
        value = results.get(key)
        if value is None:
            value = results["accuracy"].get(key)
        out[key] = {"value": value, "target": f"{op} {bound:g}",
                    "met": bool(value <= bound if op == "<=" else value >= bound)}
    return out


def table(results: dict) -> str:
    rows = [("machine", f"{results['machine']['cpu']}, {results['machine']['cores']} cores, "
                        f"JAX {results['machine']['jax_device_kind']}"),
            ("pulse sims/s (best batch)", f"{results['pulse_sims_per_s']:.1f} "
                                          f"(batch {results['pulse_best_batch']})"),
            ("pulse curve sims/s", ", ".join(f"{k}: {v:.1f}"
                                             for k, v in results["pulse_curve"].items())),
            ("lockstep, history kept sims/s",
             f"{results['pulse_history']['sims_per_s']:.1f} "
             f"(batch {results['pulse_history']['batch']})"),
            ("jax.vmap(simulate) sims/s", f"{results['pulse_vmap']['sims_per_s']:.1f} "
                                          f"(batch {results['pulse_vmap']['batch']})"),
            ("adaptive rtol 1e-6 sims/s", f"{results['adaptive_rtol1e-6']['sims_per_s']:.1f} "
                                          f"(batch {results['adaptive_rtol1e-6']['batch']})"),
            ("random road sims/s", f"{results['random_sims_per_s']:.2f} "
                                   f"(batch {results['random']['batch']})"),
            ("scipy RK45 pulse sims/s", f"{results['scipy_pulse_sims_per_s']:.2f}"),
            ("speedup vs scipy", f"{results['speedup_vs_scipy']:.1f}x"),
            ("grad / forward", f"{results['grad_over_forward']:.2f} (vmap path "
                               f"{results['derivatives_vmap']['grad_over_forward']:.2f})"),
            ("grad / forward, checkpoint=False",
             f"{results['derivatives']['grad_no_checkpoint_over_forward']:.2f}"),
            ("jacfwd / forward", f"{results['jacfwd_over_forward']:.2f}"),
            ("vector field VJP / JVP x3 vs eval",
             f"{results['vector_field']['vjp_over_eval']:.2f} / "
             f"{results['vector_field']['jvp3_over_eval']:.2f} "
             f"(batch {results['vector_field']['batch']})"),
            ("compile forward / grad [s]", f"{results['compile_s_forward']:.1f} / "
                                           f"{results['compile_s_grad']:.1f}"),
            ("fast path PTP max rel diff",
             f"{results['accuracy']['fast_path_max_rel_diff']:.1e} "
             f"({results['accuracy']['fast_path_worst_indicator']})"),
            ("adaptive 1e-6 PTP max rel diff",
             f"{results['accuracy']['adaptive_rtol1e-6_max_rel_diff']:.1e}"),
            ("scipy PTP max rel diff", f"{results['scipy']['ptp_max_rel_diff']:.1e}"),
            ("numpy eqs vs memjax", f"{results['numpy_equations_max_rel_diff']:.1e}"),
            ("peak RSS [MB]", f"{results['peak_rss_mb']:.0f}"),
            ("wall time [s]", f"{results['wall_s']:.0f}")]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k.ljust(width)}  {v}" for k, v in rows]
    lines.append("targets: " + ", ".join(f"{k} {'met' if v['met'] else 'NOT met'}"
                                         for k, v in results["targets"].items()))
    return "\n".join(lines)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="short smoke version")
    parser.add_argument("--out", type=Path, default=HERE / "results.json")
    opts = parser.parse_args(argv)
    start = time.perf_counter()
    quick = opts.quick

    results = {"quick": quick, "machine": machine_info()}
    log(f"machine: {results['machine']}")
    results["fast_path"] = {
        "solver": "Tsit5", "step_s": 1.0 / fp.STEPS_PER_SECOND,
        "steps": int(round(fp.T1 * fp.STEPS_PER_SECOND)), "formulation": "momentum",
        "saved": "the 9 indicator signals at the 1 ms save times (save_fn)",
        "mass_structure": "detected (memjax.models.shimmy.integrated_system)"}

    results["numpy_equations_max_rel_diff"] = check_numpy_equations()
    log(f"hand-written NumPy accelerations vs memjax: max rel diff "
        f"{results['numpy_equations_max_rel_diff']:.1e}")
    assert results["numpy_equations_max_rel_diff"] < 1e-10

    sizes = [1, 16, 64] if quick else [1, 16, 64, 256, 1024, 4096]

    def repeats_for(size):
        # (repeats, warm-up run). Every program is compiled ahead of time, so a first run
        # carries no compilation; the two largest batches (3-10 s a run) get no warm-up.
        if quick:
            return 2, True
        if size >= 1024:
            return 2, False
        return 3, True

    log("pulse curve (fast path):")
    curve, compile_s, fast_b1 = pulse_curve(sizes, repeats_for)
    best = max(curve, key=curve.get)
    results.update(pulse_curve={str(k): v for k, v in curve.items()},
                   pulse_curve_compile_s={str(k): v for k, v in compile_s.items()},
                   pulse_sims_per_s=curve[best], pulse_best_batch=best,
                   compile_s_forward=compile_s[best])

    size = 16 if quick else 256
    batch = shard(fp.batch_params(*fp.sweep_grid(size)), size)
    exe, c = compiled(fp.pulse_ptp, batch, kind="fast_vmap")
    t, (ptp_vmap, status) = timed(exe, batch, repeats=1, warmup=True)
    ptp_lock, _ = fp.pulse_ptp(batch, kind="fast")
    results["pulse_vmap"] = {"batch": size, "sims_per_s": size / t, "compile_s": c,
                             "lockstep_sims_per_s": curve.get(size),
                             "max_rel_diff_lockstep_vs_vmap": max_rel(ptp_lock, ptp_vmap)}
    log(f"  jax.vmap(simulate), batch {size}: {size / t:.1f} sims/s; lockstep vs vmap PTP "
        f"max rel diff {results['pulse_vmap']['max_rel_diff_lockstep_vs_vmap']:.1e}")
    # The same lockstep loop keeping the saved history (the PTP taken from it afterwards).
    exe, c = compiled(fp.pulse_ptp, batch, kind="fast_history")
    t, (ptp_hist, _) = timed(exe, batch, repeats=1 if quick else 2, warmup=True)
    results["pulse_history"] = {"batch": size, "sims_per_s": size / t, "compile_s": c,
                                "max_rel_diff_vs_extrema_in_loop": max_rel(ptp_hist, ptp_lock)}
    log(f"  lockstep keeping the history, batch {size}: {size / t:.1f} sims/s; PTP vs the "
        f"in-loop extrema max rel diff "
        f"{results['pulse_history']['max_rel_diff_vs_extrema_in_loop']:.1e}")

    log("accuracy (PTP indicators vs adaptive rtol 1e-9):")
    acc = accuracy(fast_b1)
    results["accuracy"] = acc
    log(f"  fast path max rel diff {acc['fast_path_max_rel_diff']:.2e} "
        f"({acc['fast_path_worst_indicator']}); adaptive rtol 1e-6 "
        f"{acc['adaptive_rtol1e-6_max_rel_diff']:.2e}")

    size = 16 if quick else 256
    results["adaptive_rtol1e-6"] = adaptive_throughput(size, repeats=1 if quick else 2)
    log(f"  adaptive rtol 1e-6, batch {size}: "
        f"{results['adaptive_rtol1e-6']['sims_per_s']:.1f} sims/s")

    if not quick:
        results["layout_default_xla"] = default_layout(256)
        layout = results["layout_default_xla"]
        log(f"  default XLA layout (1 device, threaded), batch 256: "
            f"{layout.get('sims_per_s', float('nan')):.1f} sims/s "
            f"(this run: {curve.get(256, float('nan')):.1f})")

    log("scipy RK45 baseline:")
    results["scipy"] = scipy_pulse(repeats=2 if quick else 3)
    ref_nominal = np.array([acc["reference_ptp_nominal"][k] for k in INDICATORS])
    results["scipy"]["ptp_max_rel_diff"] = max_rel(
        [results["scipy"]["ptp"][k] for k in INDICATORS], ref_nominal)
    results["scipy_pulse_sims_per_s"] = results["scipy"]["sims_per_s"]
    results["speedup_vs_scipy"] = results["pulse_sims_per_s"] / results["scipy_pulse_sims_per_s"]
    log(f"  {results['scipy_pulse_sims_per_s']:.2f} sims/s, speedup "
        f"{results['speedup_vs_scipy']:.1f}x")

    log("random road (10 s, class B, 20 m/s):")
    size = 4 if quick else 64
    results["random"] = random_throughput(size, repeats=1, duration=2.0 if quick else 10.0,
                                          accuracy_check=not quick)
    results["random_sims_per_s"] = results["random"]["sims_per_s"]
    log(f"  batch {size}: {results['random_sims_per_s']:.2f} sims/s "
        f"({results['random']['members_reaching_t1']}/{size} reached t1)")

    log("derivatives (RMS body acceleration w.r.t. D, P_h, r_h):")
    size = 2 if quick else 64
    results["derivatives_vmap"] = gradient_cost.derivatives(size, repeats=1)
    log(f"  jax.vmap(simulate): grad/forward "
        f"{results['derivatives_vmap']['grad_over_forward']:.2f}")
    results["derivatives"] = gradient_cost.derivatives_lockstep(size, repeats=1 if quick else 3)
    d = results["derivatives"]
    results.update(grad_over_forward=d["grad_over_forward"],
                   jacfwd_over_forward=d["jacfwd_over_forward"],
                   compile_s_grad=d["compile_s_grad"])
    log(f"  grad/forward {d['grad_over_forward']:.2f}, jacfwd/forward "
        f"{d['jacfwd_over_forward']:.2f}, compile grad {d['compile_s_grad']:.1f} s; every "
        f"residual stored (checkpoint=False): grad/forward "
        f"{d['grad_no_checkpoint_over_forward']:.2f}")
    results["vector_field"] = gradient_cost.vector_field_cost(
        size, evaluations=50 if quick else 2000, repeats=1 if quick else 5)
    vf = results["vector_field"]
    log(f"  one vector-field evaluation, batch {size}: {vf['eval_us']:.1f} us; its VJP "
        f"{vf['vjp_over_eval']:.2f}x, its JVP along 3 tangents {vf['jvp3_over_eval']:.2f}x")

    results["peak_rss_mb"] = peak_rss_mb()
    results["machine"]["load_average_at_end"] = [round(v, 2) for v in os.getloadavg()]
    results["wall_s"] = time.perf_counter() - start
    results["targets"] = verdicts(results)
    opts.out.write_text(json.dumps(results, indent=2, default=float) + "\n")
    log("")
    log(table(results))
    log(f"\nwrote {opts.out}")
    return results


if __name__ == "__main__":
    main()
