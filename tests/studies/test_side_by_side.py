"""side_by_side (memjax.studies.internal) in a fresh process with two CPU devices (the test
session has one, tests/conftest.py): results in order, each call on the device its inputs
were placed on, the caller's trace serving every device, errors raised."""

import json
import os
import subprocess
import sys
import textwrap

import pytest

from memjax.studies.internal import side_by_side

SCRIPT = textwrap.dedent("""
    import json
    import jax, jax.numpy as jnp
    jax.config.update("jax_enable_x64", True)
    from memjax.studies.internal import side_by_side

    traces = []

    @jax.jit
    def f(x):
        traces.append(1)  # runs once per trace
        return 2 * x

    f(jnp.ones(4))
    traces.clear()
    out = side_by_side([lambda d=d: f(jax.device_put(jnp.ones(4), d)) for d in jax.devices()])
    placed = {"devices": [next(iter(y.devices())).id for y in out], "traces": len(traces)}
    print(json.dumps({"n": len(jax.devices()), "placed": placed}))
""")


def _two_devices(script):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MEMJAX_CPU_LAYOUT")}
    env["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_calls_in_order_each_on_its_own_device_sharing_traces():
    r = _two_devices(SCRIPT)
    assert r["n"] == 2
    # Inputs placed by the calls, on both devices, in order; the caller's trace serves both.
    assert r["placed"] == {"devices": [0, 1], "traces": 0}


def test_an_error_of_a_call_is_raised():
    def bad():
        raise ValueError("call 2 failed")

    with pytest.raises(ValueError, match="call 2 failed"):
        side_by_side([lambda: 1, bad])


LIMIT_CYCLE = textwrap.dedent("""
    import json
    import jax, numpy as np
    jax.config.update("jax_enable_x64", True)
    from memjax.models import shimmy
    from memjax.paper import stability as st

    params = shimmy.ShimmyParams.for_load("full")
    speeds, theta0 = np.array([12.0, 16.0, 20.0]), np.array([0.02, 0.05, 0.01])
    r = st.limit_cycle_amplitudes(params, speeds, t1=2.0, theta0=theta0, window=1.0)
    err, status = [], []
    for i, (v, th) in enumerate(zip(speeds, theta0)):
        ts, theta, s = st.straight_running(params.with_speed(v), t1=2.0, theta0=th,
                                           save_from=1.0)
        err.append(float(np.max(np.abs(r["theta1"][i] - np.asarray(theta)))
                         / np.max(np.abs(np.asarray(theta)))))
        status.append([int(r["status"][i]), int(s)])
    print(json.dumps({"n": len(jax.devices()), "shape": list(r["theta1"].shape),
                      "t_first": float(r["ts"][0]), "err": err, "status": status}))
""")


@pytest.mark.slow
def test_limit_cycle_runs_split_over_two_devices_keep_their_order():
    """limit_cycle_amplitudes splits its runs into one padded chunk per device (here 3 runs
    on 2 devices: chunks of 2, the second padded): each speed's saved angle and status are
    those of its own run (a start angle per speed, so that a misplaced run shows)."""
    r = _two_devices(LIMIT_CYCLE)
    assert r["n"] == 2 and r["shape"] == [3, 501] and abs(r["t_first"] - 1.0) < 1e-12
    assert all(a == b == 0 for a, b in r["status"])
    assert max(r["err"]) < 1e-8, r["err"]
