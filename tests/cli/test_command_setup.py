"""What the command sets up before JAX starts: one CPU device per core (memjax's import-time
layout, unless XLA_FLAGS says otherwise) and the persistent compilation cache
(MEMJAX_CACHE_DIR; default ~/.cache/memjax/jax; "off"), checked through the real entry point
and in fresh processes."""

import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CORES = len(os.sched_getaffinity(0))
#: The XLA workaround that import memjax puts in front (memjax._devices.WORKAROUNDS).
WORKAROUND = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
LAYOUT = (f"--xla_force_host_platform_device_count={CORES} "
          "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

SCENARIO = """\
duration = 0.2
chunk_size = 1
store = "store"
netcdf = "out.nc"
csv = "out.csv"

[grid]
load = [0.5]
speed = [10.0]
road_class = ["B"]
seed = [0]
"""

SHOW = """
import os, jax
import memjax, memjax.cli, memjax.studies, memjax.models.shimmy
memjax.cli.configure_jax()
print(os.environ["XLA_FLAGS"])
print(jax.config.jax_compilation_cache_dir)
print(jax.device_count())
"""


def _show(tmp_path, **env):
    environ = {k: v for k, v in os.environ.items()
               if k not in ("XLA_FLAGS", "MEMJAX_CACHE_DIR", "JAX_COMPILATION_CACHE_DIR",
                            "MEMJAX_CPU_LAYOUT")}
    path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    environ.update(PYTHONPATH=path, HOME=str(tmp_path), JAX_PLATFORMS="cpu", **env)
    out = subprocess.run([sys.executable, "-c", SHOW], capture_output=True, text=True,
                         env=environ, timeout=120)
    assert out.returncode == 0, out.stderr
    flags, cache, count = out.stdout.splitlines()
    return flags, cache, int(count)


def test_devices_and_cache_directory(tmp_path):
    # Importing memjax (all its layers) starts no JAX backend: the device count set after the
    # imports still takes effect.
    flags, cache, count = _show(tmp_path)
    assert flags == f"{WORKAROUND} {LAYOUT}" and count == CORES
    assert cache == str(tmp_path / ".cache" / "memjax" / "jax")
    # The user's other flags are kept; a device count of theirs is not overridden.
    flags, _, _ = _show(tmp_path, XLA_FLAGS="--xla_cpu_enable_fast_math=false")
    assert flags == f"{WORKAROUND} --xla_cpu_enable_fast_math=false {LAYOUT}"
    flags, _, count = _show(tmp_path, XLA_FLAGS="--xla_force_host_platform_device_count=3")
    assert flags == f"{WORKAROUND} --xla_force_host_platform_device_count=3" and count == 3
    # MEMJAX_CACHE_DIR moves or disables the cache; JAX's own setting is kept without it.
    assert _show(tmp_path, MEMJAX_CACHE_DIR=str(tmp_path / "c"))[1] == str(tmp_path / "c")
    assert _show(tmp_path, MEMJAX_CACHE_DIR="off")[1] in ("None", "")
    assert _show(tmp_path, JAX_COMPILATION_CACHE_DIR=str(tmp_path / "j"))[1] == str(
        tmp_path / "j")


def _entries(cache: Path) -> set[str]:
    return {p.name for p in cache.iterdir() if p.name.endswith("-cache")}


def test_second_run_loads_the_sweep_program_from_the_cache(tmp_path, memjax_cli):
    """The sweep's one program (shimmy_member's batched form: memjax.simulate_batch, which has
    no host callbacks) is written to the persistent cache by the first run and loaded by the
    second, with no environment variable set."""
    (tmp_path / "s.toml").write_text(SCENARIO)
    env = {"JAX_LOG_COMPILES": "1"}
    start = time.perf_counter()
    first = memjax_cli("sweep", "s.toml", "--no-progress", cwd=tmp_path, **env)
    t_first = time.perf_counter() - start
    assert first.returncode == 0, first.stderr[-3000:]
    assert f"on {CORES} device" in first.stdout
    written = _entries(memjax_cli.cache)
    assert any(name.startswith("jit__run_chunk-") for name in written), sorted(written)

    for name in ("store", "out.nc", "out.csv"):  # a fresh sweep, the same program
        path = tmp_path / name
        subprocess.run(["rm", "-rf", str(path)], check=True)
    start = time.perf_counter()
    second = memjax_cli("sweep", "s.toml", "--no-progress", cwd=tmp_path, **env)
    t_second = time.perf_counter() - start
    assert second.returncode == 0, second.stderr[-3000:]
    assert "Persistent compilation cache hit for 'jit__run_chunk'" in second.stderr
    assert "PERSISTENT COMPILATION CACHE MISS for 'jit__run_chunk'" not in second.stderr
    assert _entries(memjax_cli.cache) == written  # nothing compiled (min compile time is 0)
    print(f"first run {t_first:.1f} s, second run {t_second:.1f} s")
