"""memjax's default CPU layout, in fresh processes: one XLA CPU device per core unless the
user's XLA_FLAGS choose a device count or MEMJAX_CPU_LAYOUT=off; a sweep sharded over that
layout equals the single-device sweep."""

import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import os, sys, json
    import memjax, jax, numpy as np
    from memjax.models.examples import figure4_member
    from memjax.studies import Grid, run_sweep
    import functools
    fn = functools.partial(figure4_member, t1=0.5, steps=50, n_save=26)
    grid = Grid(D=[0.045, 0.05, 0.055], v0=[0.05, 0.1])
    ds = run_sweep(fn, grid, chunk_size=4, progress=False)
    print(json.dumps({"devices": len(jax.devices()), "flags": os.environ.get("XLA_FLAGS", ""),
                      "n_devices": ds.attrs["n_devices"],
                      "rms_acc": ds["rms_acc"].values.ravel().tolist()}))
""")


def _run(**env_changes):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MEMJAX_CPU_LAYOUT")}
    env.update(env_changes)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    import json

    return json.loads(out.stdout.strip().splitlines()[-1])


def test_default_layout_is_one_device_per_core_and_respects_the_user():
    cores = os.cpu_count() or 1
    default = _run()
    assert default["devices"] == cores == default["n_devices"]
    assert f"--xla_force_host_platform_device_count={cores}" in default["flags"]
    off = _run(MEMJAX_CPU_LAYOUT="off")
    assert off["devices"] == 1 and off["flags"] == ""
    own = _run(XLA_FLAGS="--xla_force_host_platform_device_count=3")
    assert own["devices"] == 3 and own["flags"] == "--xla_force_host_platform_device_count=3"
    # the same sweep on every layout: rounding only (the batch split differently)
    for other in (off, own):
        for a, b in zip(default["rms_acc"], other["rms_acc"]):
            assert abs(a - b) <= 1e-13 * abs(b)
