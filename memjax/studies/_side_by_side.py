"""Independent computations side by side, each on its own device.

memjax's CPU layout gives one single-threaded XLA device per core (``memjax._devices``), so a
program runs on one core. Independent programs (a study's batches of different shapes, its
two methods) then take every core when each is called from its own thread with its own default
device: their tracing shares Python's lock, their compilations and runs do not.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import jax


def side_by_side(calls: Sequence[Callable[[], object]], *, place: bool = True) -> list:
    """Call each of `calls` (no arguments) from its own thread and return their results in
    order; an exception of any call is raised here. With one device they run one after the
    other on it.

    **Arguments:**

    - `calls`: the computations.
    - `place`: run the first call with the caller's default device and set
      ``jax.default_device`` in the thread of each other call, to one of the other devices
      each (round robin), so that each call's arrays go to its device (arrays passed in from
      outside should then be uncommitted, not placed by ``jax.device_put`` with a device).
      ``False``: the calls place their inputs themselves (``jax.device_put`` to a device), and
      calls of one jitted function with inputs of the same shapes then share one trace (the
      default device is part of a jitted function's cache key, an input's device is not).
    """
    devices = jax.devices()
    if len(devices) < 2 or len(calls) < 2:
        return [call() for call in calls]
    # The first call on the caller's default device, with the caller's settings (so that it
    # shares the caller's compiled programs), the others each on one of the other devices.
    default = jax.config.jax_default_device or devices[0]
    others = [d for d in devices if d != default]
    targets = [None] + [others[i % len(others)] for i in range(len(calls) - 1)]

    def run(call, device):
        if not place or device is None:
            return jax.block_until_ready(call())
        with jax.default_device(device):
            return jax.block_until_ready(call())

    with ThreadPoolExecutor(max_workers=min(len(calls), len(devices))) as pool:
        futures = [pool.submit(run, call, device) for call, device in zip(calls, targets)]
        return [f.result() for f in futures]
