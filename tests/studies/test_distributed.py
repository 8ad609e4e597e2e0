"""One sweep split between processes that share a store: two real ``jax.distributed`` processes
on this machine (localhost coordinator, CPU), and two independent tasks of a job array
(``shard=(i, n)``). In each, one process is SIGKILLed after it stored a chunk and the job is
run again; the assembled result must equal the single-process sweep bit for bit, and every
chunk must have been computed exactly once over all runs (each process logs the chunks it
computed from ``on_chunk``, which runs after the chunk is stored).
"""

import functools
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pytest
import xarray as xr

from memjax.models.examples import figure4_member
from memjax.studies import Grid, run_sweep

# One function object for the reference and the workers (run_sweep hashes fn by identity).
FN = functools.partial(figure4_member, t1=0.5, steps=100, n_save=51)
# 12 members in chunks of 2: chunks 0, 2, 4 belong to process (task) 0, chunks 1, 3, 5 to 1.
GRID = Grid(D=[0.045, 0.055], mass=[8.0, 12.0], k=[800.0, 1000.0, 1200.0])
CHUNK = 2
N_CHUNKS = 6
HERE = Path(__file__).resolve().parent

WORKER = textwrap.dedent("""
    import os, signal, sys
    import jax

    mode, rank, n, port, store, log, die_after = sys.argv[1:8]
    rank, n, die_after = int(rank), int(n), int(die_after)
    if mode == "distributed":
        jax.distributed.initialize(coordinator_address=f"localhost:{port}", num_processes=n,
                                   process_id=rank)
        assert jax.process_count() == n and jax.process_index() == rank
    import memjax
    from memjax.studies import run_sweep
    from test_distributed import CHUNK, FN, GRID

    computed = []

    def on_chunk(i, outputs):  # after chunk i was stored
        computed.append(i)
        with open(log, "a") as f:
            f.write(f"{i}\\n")
            f.flush()
            os.fsync(f.fileno())
        if len(computed) == die_after:
            os.kill(os.getpid(), signal.SIGKILL)

    ds = run_sweep(FN, GRID, chunk_size=CHUNK, store=store, progress=False, on_chunk=on_chunk,
                   shard=(rank, n) if mode == "shard" else None)
    if ds is None:
        print("PARTIAL")
    else:
        ds.to_netcdf(f"{log}.nc", engine="h5netcdf")
        print("ASSEMBLED")
""")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def _env(cache):
    path = os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    # A compilation cache shared by the workers: a restarted process loads the program instead
    # of compiling it again (the same XLA program, so the same bits).
    return {**os.environ, "PYTHONPATH": path, "JAX_PLATFORMS": "cpu",
            "JAX_COMPILATION_CACHE_DIR": str(cache),
            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}


def _start(tmp_path, mode, rank, n, port, store, name, die_after=0):
    log = tmp_path / name
    out = open(f"{log}.out", "w")
    proc = subprocess.Popen([sys.executable, "-c", WORKER, mode, str(rank), str(n), str(port),
                             str(store), str(log), str(die_after)],
                            env=_env(tmp_path / "cache"), stdout=out, stderr=subprocess.STDOUT)
    proc.log = log
    return proc


def _logged(proc) -> list[int]:
    return [int(line) for line in proc.log.read_text().split()] if proc.log.exists() else []


def _finish(proc, timeout=240) -> str:
    proc.wait(timeout=timeout)
    return Path(f"{proc.log}.out").read_text()


def _wait_until(condition, timeout=240):
    end = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.2)


def _chunk_files(store):
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("chunk_*.npz")}


@pytest.fixture(scope="module")
def reference():
    ds = run_sweep(FN, GRID, chunk_size=CHUNK, progress=False, devices=jax.devices()[:1])
    assert ds.attrs["n_chunks"] == N_CHUNKS
    return ds


def _assert_bitwise(ds, reference):
    assert set(ds.data_vars) == set(reference.data_vars)
    for name in reference.data_vars:
        np.testing.assert_array_equal(ds[name].values, reference[name].values, err_msg=name)
    for name in reference.coords:
        np.testing.assert_array_equal(ds[name].values, reference[name].values, err_msg=name)


def test_two_distributed_processes_killed_and_restarted(tmp_path, reference):
    store = tmp_path / "store"
    # Run 1: process 1 dies (SIGKILL) after storing its first chunk. jax.distributed cannot
    # take a process back, and it ends the survivor after its heartbeat timeout; we end
    # process 0 as soon as it has stored its chunks (it is then waiting for process 1).
    port = _free_port()
    p0 = _start(tmp_path, "distributed", 0, 2, port, store, "run1_p0")
    p1 = _start(tmp_path, "distributed", 1, 2, port, store, "run1_p1", die_after=1)
    try:
        p1.wait(timeout=240)
        assert p1.returncode == -signal.SIGKILL, _finish(p1)
        _wait_until(lambda: len(_logged(p0)) == 3 or p0.poll() is not None)
    finally:
        for p in (p0, p1):
            if p.poll() is None:
                p.kill()
            p.wait()
    assert _logged(p1) == [1]
    assert _logged(p0) == [0, 2, 4], _finish(p0)
    assert not (store / "sweep.nc").exists()
    before = _chunk_files(store)
    assert sorted(before) == [f"chunk_{i:06d}.npz" for i in (0, 1, 2, 4)]

    # Run 2: the whole job again, on a new coordinator; it resumes from the store.
    port = _free_port()
    q0 = _start(tmp_path, "distributed", 0, 2, port, store, "run2_p0")
    q1 = _start(tmp_path, "distributed", 1, 2, port, store, "run2_p1")
    outs = [_finish(q) for q in (q0, q1)]
    assert [q.returncode for q in (q0, q1)] == [0, 0], outs
    assert all("ASSEMBLED" in out for out in outs)
    assert _logged(q0) == [] and _logged(q1) == [3, 5]

    # Every chunk computed exactly once over both runs; stored chunks were not rewritten.
    computed = sorted(_logged(p0) + _logged(p1) + _logged(q0) + _logged(q1))
    assert computed == list(range(N_CHUNKS))
    after = _chunk_files(store)
    assert {k: after[k] for k in before} == before and len(after) == N_CHUNKS

    # Both processes assembled the whole sweep; process 0 wrote sweep.nc; all equal bitwise.
    for ds_path in (f"{q0.log}.nc", f"{q1.log}.nc", store / "sweep.nc"):
        with xr.open_dataset(ds_path, engine="h5netcdf") as ds:
            _assert_bitwise(ds.load(), reference)


def test_job_array_shards_killed_and_rerun(tmp_path, reference):
    store = tmp_path / "store"
    t0 = _start(tmp_path, "shard", 0, 2, 0, store, "task0")
    t1 = _start(tmp_path, "shard", 1, 2, 0, store, "task1", die_after=1)
    out0 = _finish(t0)
    t1.wait(timeout=240)
    assert t0.returncode == 0, out0
    assert t1.returncode == -signal.SIGKILL
    # Task 0 finished while chunks 3 and 5 were missing: it stored its share and returned None.
    assert "PARTIAL" in out0
    assert _logged(t0) == [0, 2, 4] and _logged(t1) == [1]
    assert not (store / "sweep.nc").exists()
    before = _chunk_files(store)

    # Task 1 run again computes its missing chunks only and, finding the store complete,
    # assembles the result.
    again = _start(tmp_path, "shard", 1, 2, 0, store, "task1_again")
    out = _finish(again)
    assert again.returncode == 0 and "ASSEMBLED" in out, out
    assert _logged(again) == [3, 5]
    computed = sorted(_logged(t0) + _logged(t1) + _logged(again))
    assert computed == list(range(N_CHUNKS))
    after = _chunk_files(store)
    assert {k: after[k] for k in before} == before

    # A final plain call loads every chunk and computes none.
    final = run_sweep(FN, GRID, chunk_size=CHUNK, store=store, progress=False,
                      devices=jax.devices()[:1])
    assert final.attrs["chunks_loaded"] == N_CHUNKS and final.attrs["chunks_computed"] == 0
    _assert_bitwise(final, reference)
    with xr.open_dataset(f"{again.log}.nc", engine="h5netcdf") as ds:
        _assert_bitwise(ds.load(), reference)


def test_shard_arguments_are_checked(tmp_path):
    with pytest.raises(ValueError, match="needs store="):
        run_sweep(FN, GRID, chunk_size=CHUNK, shard=(0, 2))
    for bad in ((2, 2), (-1, 2), (0, 0), (0.0, 2), (0,), "0/2"):
        with pytest.raises(ValueError, match="shard must be a pair"):
            run_sweep(FN, GRID, chunk_size=CHUNK, shard=bad, store=tmp_path / "s")
