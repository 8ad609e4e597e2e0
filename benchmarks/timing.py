"""Timing helpers of the benchmarks: ahead-of-time compilation, best-of-n wall times, the
batch split over the CPU devices, and the figures reported beside them."""

from __future__ import annotations

import resource
import time

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec


def log(msg: str) -> None:
    print(msg, flush=True)


def shard(tree, size: int):
    """Split the leading (batch) axis of every leaf over the CPU devices (when it divides)."""
    devices = jax.devices()
    if len(devices) == 1 or size % len(devices):
        return tree
    sharding = NamedSharding(Mesh(np.array(devices), ("batch",)), PartitionSpec("batch"))
    return jax.device_put(tree, sharding)


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


def timed(fn, *args, repeats: int, warmup: bool = True):
    """Best wall time of `repeats` calls (after one warm-up call unless `warmup` is False),
    and the output of the last call."""
    if warmup:
        jax.block_until_ready(fn(*args))
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return best, out


def compiled(jitted, *args, **static):
    """Ahead-of-time compiled `jitted` and the seconds it took (tracing + XLA)."""
    t0 = time.perf_counter()
    exe = jitted.lower(*args, **static).compile()
    return exe, time.perf_counter() - t0


def max_rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a / b - 1.0)))
