"""Independent computations side by side, each on its own device.

memjax's CPU layout gives one single-threaded XLA device per core (``memjax._devices``), so a
program runs on one core. Independent calls whose inputs are placed on different devices
(``jax.device_put`` to a device) then take every core when each is made from its own thread:
their tracing shares Python's lock, their compilations and runs do not, and calls of one
jitted function with inputs of the same shapes share one trace (an input's device is not part
of a jitted function's trace cache key; the default device is).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import jax


def side_by_side(calls: Sequence[Callable[[], object]]) -> list:
    """Call each of `calls` (no arguments; each places its own inputs on its device) from its
    own thread and return their results in order; an exception of any call is raised here.
    With one device, or one call, they run one after the other here.
    """
    if len(jax.devices()) < 2 or len(calls) < 2:
        return [call() for call in calls]
    with ThreadPoolExecutor(max_workers=min(len(calls), len(jax.devices()))) as pool:
        futures = [pool.submit(lambda c=call: jax.block_until_ready(c())) for call in calls]
        return [f.result() for f in futures]
