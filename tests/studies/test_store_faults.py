"""Injected faults on a sweep's store: a writer killed (SIGKILL) in the middle of a chunk file,
a damaged chunk file, a full disk (the writer raising ``OSError(ENOSPC)``), a second writer on
the same store, a changed sweep on an existing store. For each, the store stays consistent
(every chunk file at its final name is whole and verified, no temporary file is ever read) and
a rerun gives results bitwise equal to an undisturbed run."""

import errno
import io
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from cheap_member import CHUNK, GRID, MEMBER, N_CHUNKS

from memjax.studies import StoreBusy, StoreMismatch, run_sweep

pytestmark = pytest.mark.fault
ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


def _undisturbed():
    return run_sweep(MEMBER, GRID, chunk_size=CHUNK, progress=False)


def _assert_bitwise(ds, fresh):
    assert set(ds.data_vars) == set(fresh.data_vars)
    for name in fresh.data_vars:
        np.testing.assert_array_equal(ds[name].values, fresh[name].values, err_msg=name)


def _chunks(store):
    return sorted(p.name for p in store.glob("chunk_*.npz"))


def _rerun_equals_undisturbed(store, computed_expected):
    computed = []
    ds = run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False,
                   on_chunk=lambda i, out: computed.append(i))
    assert computed == computed_expected
    _assert_bitwise(ds, _undisturbed())
    assert not list(store.glob(".*.tmp"))
    return ds


def _python(script, *args, **kwargs):
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE)]),
           "XLA_FLAGS": "--xla_force_host_platform_device_count=1"}
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(script), *map(str, args)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            **kwargs)


KILL_MID_WRITE = """
    import io, os, signal, sys
    import numpy as np
    from cheap_member import CHUNK, GRID, MEMBER
    from memjax.studies import run_sweep

    real, calls = np.savez, []

    def savez(f, **arrays):  # the second chunk: half of its bytes written, then SIGKILL
        calls.append(1)
        if len(calls) < 2:
            return real(f, **arrays)
        buffer = io.BytesIO()
        real(buffer, **arrays)
        f.write(buffer.getvalue()[: len(buffer.getvalue()) // 2])
        f.flush()
        os.fsync(f.fileno())
        os.kill(os.getpid(), signal.SIGKILL)

    np.savez = savez
    run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=sys.argv[1], progress=False)
"""


def test_sigkill_during_a_chunk_write_leaves_no_partial_chunk(tmp_path):
    store = tmp_path / "store"
    proc = _python(KILL_MID_WRITE, store)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == -signal.SIGKILL, err
    assert _chunks(store) == ["chunk_000000.npz"]  # chunk 1 never reached its name
    assert len(list(store.glob(".chunk_000001.npz.*.tmp"))) == 1  # its half, aside
    _rerun_equals_undisturbed(store, [1, 2, 3])


def _flip_a_byte(path):
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))


def _truncate(path):
    path.write_bytes(path.read_bytes()[:100])


def _new_values_old_checksum(path):
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    arrays["y"] = arrays["y"] + 1.0  # a well-formed file whose values are not the chunk's
    with open(path, "wb") as f:
        np.savez(f, **arrays)


def _from_another_store(path):
    other = path.parent.parent / "other"
    run_sweep(lambda m: {"y": 0 * m["a"], "z": 0 * m["a"], "status": 0 * m["a"].astype(int)},
              GRID, chunk_size=CHUNK, store=other, progress=False)
    path.write_bytes((other / path.name).read_bytes())


@pytest.mark.parametrize("damage", [_flip_a_byte, _truncate, _new_values_old_checksum,
                                    _from_another_store],
                         ids=["flipped byte", "truncated", "values changed", "other store"])
def test_damaged_chunk_is_recomputed_never_returned(tmp_path, damage):
    store = tmp_path / "store"
    run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False)
    damage(store / "chunk_000002.npz")
    with pytest.warns(RuntimeWarning, match="chunk_000002.npz.*computed again"):
        _rerun_equals_undisturbed(store, [2])
    assert _chunks(store) == [f"chunk_{i:06d}.npz" for i in range(N_CHUNKS)]
    _rerun_equals_undisturbed(store, [])  # repaired: nothing to compute


def test_full_disk_keeps_the_finished_chunks(tmp_path, monkeypatch):
    store = tmp_path / "store"
    real, calls = np.savez, []

    def savez(f, **arrays):  # the third chunk: a few bytes, then the disk is full
        calls.append(1)
        if len(calls) == 3:
            buffer = io.BytesIO()
            real(buffer, **arrays)
            f.write(buffer.getvalue()[:64])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(f, **arrays)

    monkeypatch.setattr(np, "savez", savez)
    with pytest.raises(OSError) as info:
        run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False)
    assert info.value.errno == errno.ENOSPC
    assert _chunks(store) == ["chunk_000000.npz", "chunk_000001.npz"]
    assert not list(store.glob(".*.tmp")) and not (store / "sweep.nc").exists()
    monkeypatch.setattr(np, "savez", real)
    _rerun_equals_undisturbed(store, [2, 3])


HOLD_THE_STORE = """
    import os, sys, time
    from cheap_member import CHUNK, GRID, MEMBER
    from memjax.studies import run_sweep

    store, ready, go = sys.argv[1:]

    def wait(i, outputs):  # after the first chunk: hold the store until told to go on
        if i == 0:
            open(ready, "w").close()
            deadline = time.time() + 120
            while not os.path.exists(go) and time.time() < deadline:
                time.sleep(0.05)

    run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False, on_chunk=wait)
"""


def test_second_writer_on_one_store_is_refused(tmp_path):
    store, ready, go = tmp_path / "store", tmp_path / "ready", tmp_path / "go"
    proc = _python(HOLD_THE_STORE, store, ready, go)
    try:
        deadline = time.time() + 240
        while not ready.exists():
            assert proc.poll() is None and time.time() < deadline, proc.stderr.read()
            time.sleep(0.05)
        before = {p.name: p.read_bytes() for p in store.iterdir()}
        with pytest.raises(StoreBusy, match="being written by another run"):
            run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False)
        assert {p.name: p.read_bytes() for p in store.iterdir()} == before
    finally:
        go.touch()
        _, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err
    ds = _rerun_equals_undisturbed(store, [])  # the first writer's chunks, all of them
    assert ds.attrs["chunks_loaded"] == N_CHUNKS


def test_changed_sweep_on_an_existing_store_is_refused_and_kept(tmp_path):
    import functools

    from cheap_member import cheap

    store = tmp_path / "store"
    run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False,
              metadata={"duration": 0.5})
    before = {p.name: p.read_bytes() for p in store.iterdir()}
    for other, metadata in ((MEMBER, {"duration": 1.0}),
                            (functools.partial(cheap, scale=5.0), {"duration": 0.5})):
        with pytest.raises(StoreMismatch):
            run_sweep(other, GRID, chunk_size=CHUNK, store=store, progress=False,
                      metadata=metadata)
        assert {p.name: p.read_bytes() for p in store.iterdir()} == before
    ds = run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=store, progress=False,
                   metadata={"duration": 0.5})
    assert ds.attrs["chunks_loaded"] == N_CHUNKS
    _assert_bitwise(ds, _undisturbed())
