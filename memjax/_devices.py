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


#: XLA CPU flags that memjax adds whatever the layout, each a workaround for a defect of the
#: XLA CPU runtime found on the supported jaxlib (docs/performance.md, "XLA workarounds"):
#:
#: - the concurrency-optimised scheduler: with it, a program that solves many complex linear
#:   systems beside eigen-decompositions (the spectral studies over a batch of speeds) waited
#:   forever in most runs on a 2-core machine, every thread idle; without it, none did, and the
#:   benchmarks' throughput is unchanged.
WORKAROUNDS = ("--xla_cpu_enable_concurrency_optimized_scheduler=false",)


def xla_workarounds() -> bool:
    """Add :data:`WORKAROUNDS` to ``XLA_FLAGS``, each unless the user's ``XLA_FLAGS`` set that
    flag already (any value), and none with ``MEMJAX_XLA_WORKAROUNDS=off``. Returns whether it
    changed ``XLA_FLAGS``."""
    if os.environ.get("MEMJAX_XLA_WORKAROUNDS", "").lower() in ("off", "0", "false", "no"):
        return False
    flags = os.environ.get("XLA_FLAGS", "")
    added = [f for f in WORKAROUNDS if f.split("=")[0] not in flags]
    if not added:
        return False
    # In front: XLA stops reading its flags at a word without dashes, such as the layout's
    # ``intra_op_parallelism_threads=1``, so a flag after it would be ignored.
    os.environ["XLA_FLAGS"] = " ".join([*added, flags]).strip()
    return True
