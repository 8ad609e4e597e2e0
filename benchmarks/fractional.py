"""Benchmark of the fractional-order machinery, written to ``fractional.json``.

1. ``ᶜD^α y = −y``, ``y(0) = 1`` on [0, 10] for α = 0.3, 0.5, 0.7, 0.9, N = 10⁴ equal steps:
   the exact-history L1 scheme (:func:`memjax.elements.l1_relaxation`, O(N²)); the fast L1
   scheme with the default :class:`memjax.elements.CaputoKernel`
   (:func:`memjax.elements.l1_fast_relaxation`, O(N · 52)); and the kernel as ODE states in
   diffrax (:func:`memjax.elements.kernel_relaxation`, Kvaerno5, adaptive, rtol 1e-10).
   Errors relative to the Mittag-Leffler solution at t = 0.1, 0.2, ..., 10;
   wall times after compilation (best of 3).
2. The cost of a fractional element in a batched shimmy run: :func:`memjax.simulate_batch` of
   the integer-order model and of the model with fractional dampers c4
   (:mod:`memjax.models.fractional`), same batch (loads 0 ... 1), pulse road, 1 s, 2000 equal
   Tsit5 steps; time per run after compilation (best of 3).
3. (not with ``--quick``) d(RMS indicator)/dα of a 1 s random-road shimmy run at α = 0.6
   (:func:`memjax.models.fractional.shimmy_alpha_sensitivity`).

Usage: ``python benchmarks/fractional.py [--quick]`` (``--quick``: N = 2000 in part 1, batch 4,
no part 3).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import memjax
from memjax import elements
from memjax.models import fractional, shimmy

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "elements"))
from fractional_reference import mittag_leffler  # noqa: E402

ALPHAS = (0.3, 0.5, 0.7, 0.9)


def best_of(fn, repeats=3):
    jax.block_until_ready(fn())  # compile
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return min(times)


def relaxation(n_steps):
    t_eval = np.linspace(0.0, 10.0, 101)
    mesh = np.linspace(0.0, 10.0, n_steps + 1)
    every = n_steps // 100
    adaptive = jax.jit(lambda a: elements.kernel_relaxation(
        elements.CaputoKernel(a), 1.0, jnp.asarray(t_eval)))
    rows = []
    for alpha in ALPHAS:
        ref = mittag_leffler(alpha, t_eval[1:])
        kernel = elements.CaputoKernel(alpha)
        y_l1 = np.asarray(elements.l1_relaxation(alpha, 1.0, mesh))
        y_fast = np.asarray(elements.l1_fast_relaxation(kernel, 1.0, mesh))
        y_adaptive = np.asarray(adaptive(alpha))
        t_l1 = best_of(lambda a=alpha: elements.l1_relaxation(a, 1.0, mesh))
        t_fast = best_of(lambda k=kernel: elements.l1_fast_relaxation(k, 1.0, mesh))
        t_adaptive = best_of(lambda a=alpha: adaptive(a))
        rows.append({
            "alpha": alpha,
            "l1_max_rel_error": float(np.max(np.abs(y_l1[::every][1:] / ref - 1))),
            "fast_l1_max_rel_error": float(np.max(np.abs(y_fast[::every][1:] / ref - 1))),
            "fast_l1_max_rel_diff_from_l1": float(np.max(np.abs(y_fast / y_l1 - 1))),
            "ode_adaptive_max_rel_error": float(np.max(np.abs(y_adaptive[1:] / ref - 1))),
            "l1_seconds": t_l1, "fast_l1_seconds": t_fast, "ode_adaptive_seconds": t_adaptive,
            "speedup_fast_l1_over_l1": t_l1 / t_fast,
            "speedup_ode_adaptive_over_l1": t_l1 / t_adaptive,
        })
        print(rows[-1], flush=True)
    return {"n_steps": n_steps, "n_aux_states": elements.CaputoKernel(0.5).n_states,
            "rates": "1e-5 ... 1e6 /s, 2 per e-fold", "rows": rows}


def shimmy_batch(batch):
    t1, steps = 1.0, 2000
    ts = np.linspace(0.0, t1, 1001)
    loads = jnp.linspace(0.0, 1.0, batch)
    alphas = jnp.linspace(0.3, 0.9, batch)
    base = shimmy.ShimmyParams()
    m_b = shimmy.SPRUNG_MASS["none"] + (shimmy.SPRUNG_MASS["full"]
                                        - shimmy.SPRUNG_MASS["none"]) * loads
    params = jax.vmap(lambda m: eqx.tree_at(lambda p: p.m_b, base, m))(m_b)
    road = jax.vmap(shimmy.pulse_road)(params)
    dampers = jax.vmap(lambda a: fractional.fractional_damper(a, base.c4,
                                                              max_rate=2.0 * steps / t1))(alphas)
    integer = shimmy.integrated_system()
    frac = fractional.shimmy_fractional_system(dampers.n_states)
    s_int = jax.vmap(shimmy.initial_state)(params)
    s_frac = jax.vmap(fractional.shimmy_fractional_initial_state)(params, dampers)

    def run_integer():
        return memjax.simulate_batch(integer, s_int, (params, road), t1=t1, steps=steps,
                                     ts=ts).state.x

    def run_fractional():
        return memjax.simulate_batch(frac, s_frac, (params, road, dampers), t1=t1,
                                     steps=steps, ts=ts).state.x

    t_int, t_frac = best_of(run_integer), best_of(run_fractional)
    out = {"batch": batch, "t1": t1, "steps": steps, "n_aux_integer": integer.n_aux,
           "n_aux_fractional": frac.n_aux, "states_per_damper": dampers.n_states,
           "integer_seconds_per_run": t_int / batch,
           "fractional_seconds_per_run": t_frac / batch, "cost_ratio": t_frac / t_int}
    print(out, flush=True)
    return out


def sensitivity():
    member = {"load": 0.5, "speed": 20.0, "road_class": 1.0, "seed": 3, "alpha": 0.6}
    t = time.perf_counter()
    sens = fractional.shimmy_alpha_sensitivity(member, duration=1.0)
    out = {"member": member, "duration": 1.0, "seconds_incl_compile": time.perf_counter() - t,
           "indicators": {name: {"value": float(v), "d_dalpha": float(d),
                                 "normalized": float(d * member["alpha"] / v)}
                          for name, (v, d) in sens.items()}}
    print(out, flush=True)
    return out


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", default=str(Path(__file__).with_name("fractional.json")))
    opts = parser.parse_args()
    result = {
        "machine": {"platform": platform.platform(), "processor": platform.processor(),
                    "cpu_count": os.cpu_count(), "jax": jax.__version__,
                    "devices": [str(d) for d in jax.devices()],
                    "note": "CPU shared with other JAX processes while measured"},
        "quick": opts.quick,
        "relaxation": relaxation(2000 if opts.quick else 10_000),
        "shimmy_batch": shimmy_batch(4 if opts.quick else 8),
    }
    if not opts.quick:
        result["shimmy_alpha_sensitivity"] = sensitivity()
    Path(opts.out).write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
