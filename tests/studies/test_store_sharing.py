"""A store shared by processes that start at the same time: the manifest is created once and
whole (or the losers are refused), and a process removes only its own chunks' leftovers."""

import threading

import pytest

from memjax.studies._store import MANIFEST, ChunkStore

N = 16


def _race(directory, manifests):
    """Open the same store from N threads at once; the outcome of each."""
    barrier = threading.Barrier(len(manifests))
    outcome = [None] * len(manifests)

    def open_store(k):
        barrier.wait()
        try:
            ChunkStore(directory, manifests[k], shared=True).close()
            outcome[k] = "ok"
        except ValueError as exc:
            outcome[k] = str(exc)

    threads = [threading.Thread(target=open_store, args=(k,)) for k in range(len(manifests))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return outcome


@pytest.mark.parametrize("attempt", range(5))
def test_manifest_is_created_once(tmp_path, attempt):
    same = [{"fingerprint": "f", "chunk_size": 2}] * N
    assert _race(tmp_path / "a", same) == ["ok"] * N
    # Different sweeps racing for one directory: exactly one wins, the others are refused.
    others = [{"fingerprint": f"f{k}", "chunk_size": 2} for k in range(N)]
    outcome = _race(tmp_path / "b", others)
    assert outcome.count("ok") == 1
    assert all("holds another sweep" in o for o in outcome if o != "ok")
    assert not list((tmp_path / "b").glob(".*.tmp"))
    text = (tmp_path / "b" / MANIFEST).read_text()
    assert f'"f{outcome.index("ok")}"' in text  # the winner's manifest, whole


def test_shared_store_keeps_the_leftovers_of_other_writers(tmp_path):
    manifest = {"fingerprint": "f", "chunk_size": 2}
    store = ChunkStore(tmp_path, manifest)
    store.close()
    mine = tmp_path / f".{store.chunk_path(0).name}.abc.tmp"
    theirs = tmp_path / f".{store.chunk_path(1).name}.def.tmp"
    for path in (mine, theirs):
        path.write_bytes(b"half a chunk")
    with ChunkStore(tmp_path, manifest, shared=True) as shared:
        shared.clear(0)
    assert not mine.exists() and theirs.exists()  # another writer may be writing chunk 1
    ChunkStore(tmp_path, manifest).close()  # the only writer: every leftover goes
    assert not theirs.exists()
