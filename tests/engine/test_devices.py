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


#: The XLA workaround memjax adds to every process (memjax._devices.WORKAROUNDS).
WORKAROUND = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def _run(**env_changes):
    env = {k: v for k, v in os.environ.items()
           if k not in ("XLA_FLAGS", "MEMJAX_CPU_LAYOUT", "MEMJAX_XLA_WORKAROUNDS")}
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
    assert off["devices"] == 1 and off["flags"] == WORKAROUND
    own = _run(XLA_FLAGS="--xla_force_host_platform_device_count=3")
    assert own["devices"] == 3
    assert own["flags"] == f"{WORKAROUND} --xla_force_host_platform_device_count=3"
    # the same sweep on every layout: rounding only (the batch split differently)
    for other in (off, own):
        for a, b in zip(default["rms_acc"], other["rms_acc"]):
            assert abs(a - b) <= 1e-13 * abs(b)


def test_xla_workarounds_are_added_once_and_respect_the_user(monkeypatch):
    # In-process on the environment only (JAX reads XLA_FLAGS once, at backend start; the
    # fresh processes above show the flag reaching a real backend).
    from memjax import _devices

    assert _devices.WORKAROUNDS == (WORKAROUND,)
    monkeypatch.delenv("MEMJAX_XLA_WORKAROUNDS", raising=False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_dump_to=/tmp/x")
    assert _devices.xla_workarounds()
    assert os.environ["XLA_FLAGS"] == f"{WORKAROUND} --xla_dump_to=/tmp/x"
    assert not _devices.xla_workarounds()  # already there: not added twice
    # the user's own value of the flag wins
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_concurrency_optimized_scheduler=true")
    assert not _devices.xla_workarounds()
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_concurrency_optimized_scheduler=true"
    # In front of the layout: XLA stops reading flags at the layout's word without dashes.
    monkeypatch.setenv("XLA_FLAGS", "")
    monkeypatch.delenv("MEMJAX_CPU_LAYOUT", raising=False)
    assert _devices.default_cpu_layout() and _devices.xla_workarounds()
    words = os.environ["XLA_FLAGS"].split()
    first_plain = next(i for i, w in enumerate(words) if not w.startswith("--"))
    assert words.index(WORKAROUND) < first_plain
    # and switched off altogether
    monkeypatch.setenv("XLA_FLAGS", "")
    monkeypatch.setenv("MEMJAX_XLA_WORKAROUNDS", "off")
    assert not _devices.xla_workarounds() and os.environ["XLA_FLAGS"] == ""
