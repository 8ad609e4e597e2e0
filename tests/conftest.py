import os

# One XLA CPU device, the layout the tests state their chunk sizes and device counts for:
# memjax's import-time default (one device per core) is switched off for the test session
# and its subprocesses; tests/engine/test_devices.py checks that default in a fresh process.
os.environ["MEMJAX_CPU_LAYOUT"] = "off"

import jax  # noqa: E402

# float64 everywhere: the accuracy targets of the tests (1e-10 .. 1e-12 relative) need it.
jax.config.update("jax_enable_x64", True)


def pytest_xdist_auto_num_workers(config):
    """Workers for ``-n auto`` (pyproject's ``addopts``): one per core this process may use,
    at most 4. Each worker compiles its own programs and peaks near 4 GB, so a many-core
    machine would gain little from more and could run out of memory."""
    return max(1, min(4, len(os.sched_getaffinity(0))))
