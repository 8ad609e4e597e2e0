"""The limit cycle's runs split over two CPU devices, in a fresh process with two devices
(the test session has one, tests/conftest.py): each run keeps its own saved angle and
status, and the program that :func:`compile_limit_cycle` compiles before the speeds are
known is the one the runs use."""

import json
import os
import subprocess
import sys
import textwrap

import pytest


def _two_devices(script):
    env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "MEMJAX_CPU_LAYOUT")}
    env["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    out = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                         text=True, timeout=900)
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


LIMIT_CYCLE = textwrap.dedent("""
    import json
    import jax, numpy as np
    from jax import monitoring
    jax.config.update("jax_enable_x64", True)
    from memjax.models import shimmy
    from memjax.paper import stability as st

    compiled = []
    monitoring.register_event_duration_secs_listener(
        lambda name, d, **kw: compiled.append(kw.get("fun_name"))
        if name.endswith("backend_compile_duration") else None)
    params = shimmy.ShimmyParams.for_load("full")
    speeds, theta0 = np.array([12.0, 16.0, 20.0]), np.array([0.02, 0.05, 0.01])
    st.compile_limit_cycle(params, 3, t1=2.0, window=1.0)
    before = compiled.count("jit(_straight_sharded)")
    r = st.limit_cycle_amplitudes(params, speeds, t1=2.0, theta0=theta0, window=1.0)
    after = compiled.count("jit(_straight_sharded)")
    err, status = [], []
    for i, (v, th) in enumerate(zip(speeds, theta0)):
        ts, theta, s = st.straight_running(params.with_speed(v), t1=2.0, theta0=th,
                                           save_from=1.0)
        err.append(float(np.max(np.abs(r["theta1"][i] - np.asarray(theta)))
                         / np.max(np.abs(np.asarray(theta)))))
        status.append([int(r["status"][i]), int(s)])
    print(json.dumps({"n": len(jax.devices()), "shape": list(r["theta1"].shape),
                      "t_first": float(r["ts"][0]), "err": err, "status": status,
                      "compiles": [before, after]}))
""")


@pytest.mark.slow
def test_limit_cycle_runs_split_over_two_devices_keep_their_order():
    """limit_cycle_amplitudes splits its runs evenly over the devices (here 3 runs on 2
    devices: 2 each, the last padded): each speed's saved angle and status are those of its
    own run (a start angle per speed, so that a misplaced run shows). compile_limit_cycle,
    called first with the number of runs only, compiles the program once, and the runs then
    compile nothing."""
    r = _two_devices(LIMIT_CYCLE)
    assert r["n"] == 2 and r["shape"] == [3, 501] and abs(r["t_first"] - 1.0) < 1e-12
    assert all(a == b == 0 for a, b in r["status"])
    assert max(r["err"]) < 1e-8, r["err"]
    assert r["compiles"] == [1, 1]


def test_compile_limit_cycle_rejects_no_runs():
    from memjax.models import shimmy
    from memjax.paper import stability as st

    with pytest.raises(ValueError, match="n_runs must be an integer >= 1"):
        st.compile_limit_cycle(shimmy.ShimmyParams(), 0)
