"""side_by_side (memjax.studies.internal): results in order, one device per call, the first
call with the caller's settings (it reuses the caller's compiled program), errors raised."""

import jax
import jax.numpy as jnp
import pytest

from memjax.studies.internal import side_by_side


def test_results_in_order_each_call_on_its_own_device():
    traces = []

    @jax.jit
    def f(x):
        traces.append(1)  # runs once per trace
        return 2 * x

    f(jnp.ones(3))  # the caller's own program
    out = side_by_side([lambda k=k: (k, f(jnp.full(3, float(k)))) for k in range(2)])
    assert [k for k, _ in out] == [0, 1]
    assert [float(y[0]) for _, y in out] == [0.0, 2.0]
    devices = [next(iter(y.devices())) for _, y in out]
    if len(jax.devices()) > 1:
        assert devices[0] == jax.devices()[0] and devices[1] != devices[0]
        # The first call reused the caller's trace; the other device traced once more.
        assert len(traces) == 2
    # place=False: the calls place their inputs on their devices, and the trace of the
    # caller's call serves every device.
    f(jnp.ones(4))
    traces.clear()
    out = side_by_side([lambda d=d: f(jax.device_put(jnp.ones(4), d)) for d in jax.devices()],
                       place=False)
    assert [next(iter(y.devices())) for y in out] == list(jax.devices())
    assert traces == []


def test_an_error_of_a_call_is_raised():
    def bad():
        raise ValueError("call 2 failed")

    with pytest.raises(ValueError, match="call 2 failed"):
        side_by_side([lambda: 1, bad])
