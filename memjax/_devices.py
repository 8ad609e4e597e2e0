"""The default CPU device layout: one single-threaded XLA CPU device per core.

XLA's CPU backend runs one device, and the small element-wise kernels of a lockstep batch
run on one core of it. With one device per core, :func:`memjax.simulate_batch` under ``jit``
and :func:`memjax.studies.run_sweep` shard their batch over all cores (docs/performance.md
measures the two layouts against each other). JAX reads ``XLA_FLAGS`` when its backend starts,
so the flags are set when memjax is imported, before any JAX computation.
"""

from __future__ import annotations

import os

#: The flags of the default layout; ``{cores}`` is :func:`cores`.
LAYOUT = ("--xla_force_host_platform_device_count={cores} "
          "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")


def cores() -> int:
    """The cores this process may run on (a job scheduler's limit counts), not the machine's."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def default_cpu_layout() -> bool:
    """Add the default layout to ``XLA_FLAGS``, unless the user chose a device count already
    (their ``XLA_FLAGS`` name ``xla_force_host_platform_device_count``) or switched it off
    (``MEMJAX_CPU_LAYOUT=off``). Returns whether it changed ``XLA_FLAGS``. Only a CPU backend
    reads these flags; on a GPU they do nothing."""
    if os.environ.get("MEMJAX_CPU_LAYOUT", "").lower() in ("off", "0", "false", "no"):
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_force_host_platform_device_count" in flags:
        return False
    layout = LAYOUT.format(cores=cores())
    os.environ["XLA_FLAGS"] = f"{flags} {layout}".strip()
    return True
