"""Bad inputs to the sweep API (run_sweep, Grid, Cases, ChunkStore, failure_summary): each is
one ValueError of one line that names the parameter, raised before anything is computed, and
no store folder is created."""

import threading

import numpy as np
import pytest
import xarray as xr
from cheap_member import CHUNK, GRID, MEMBER

from memjax.studies import Cases, ChunkStore, Grid, failure_summary, run_sweep

pytestmark = pytest.mark.bad_input


class Opaque:
    def __call__(self, m):
        return {"y": m["a"]}


_LOCK = threading.Lock()


def _with_lock():
    lock = _LOCK

    def member(m):
        assert lock is not None  # a closure value of the member
        return {"y": m["a"]}
    return member


# name: (call(store_path), what the message must contain)
RUN_SWEEP = {
    "chunk_size 0": (lambda s: run_sweep(MEMBER, GRID, chunk_size=0, store=s), "chunk_size"),
    "chunk_size -3": (lambda s: run_sweep(MEMBER, GRID, chunk_size=-3, store=s), "chunk_size"),
    "chunk_size 2.5": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2.5, store=s),
                       "chunk_size"),
    "chunk_size True": (lambda s: run_sweep(MEMBER, GRID, chunk_size=True, store=s),
                        "chunk_size"),
    "grid a dict": (lambda s: run_sweep(MEMBER, {"a": [1.0]}, chunk_size=2, store=s),
                    "ambiguous"),
    "grid a string": (lambda s: run_sweep(MEMBER, "a=1", chunk_size=2, store=s),
                      "expected a Grid"),
    "parameter named status": (lambda s: run_sweep(MEMBER, Grid(status=[1.0]), chunk_size=2,
                                                   store=s), "cannot be a parameter"),
    "shard (2, 2)": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s, shard=(2, 2)),
                     "shard"),
    "shard (0, 0)": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s, shard=(0, 0)),
                     "shard"),
    "shard without store": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, shard=(0, 2)),
                            "needs store="),
    "no devices": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s, devices=[]),
                   "devices"),
    "overwrite 'yes'": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s,
                                            overwrite="yes"), "overwrite must be True or"),
    "overwrite with shard": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s,
                                                 shard=(0, 2), overwrite=True), "overwrite"),
    "overwrite without store": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2,
                                                    overwrite=True), "pass store="),
    "fn_key empty": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s, fn_key=""),
                     "fn_key must be a non-empty string"),
    "fn_key a number": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s, fn_key=3),
                        "fn_key must be a non-empty string"),
    "fn_key without store": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, fn_key="k"),
                             "pass store="),
    "metadata a list": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s,
                                            metadata=[1]), "metadata must be a dict"),
    "metadata with NaN": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s,
                                              metadata={"x": float("nan")}),
                          "metadata must be JSON-serialisable"),
    "metadata with an object": (lambda s: run_sweep(MEMBER, GRID, chunk_size=2, store=s,
                                                    metadata={"x": object()}),
                                "metadata must be JSON-serialisable"),
    "opaque callable with store": (lambda s: run_sweep(Opaque(), GRID, chunk_size=2, store=s),
                                   "pass fn_key="),
    "closure over a lock with store": (lambda s: run_sweep(_with_lock(), GRID, chunk_size=2,
                                                           store=s), "pass fn_key="),
    "not callable with store": (lambda s: run_sweep(3, GRID, chunk_size=2, store=s),
                                "callable"),
    "not callable without store": (lambda s: run_sweep(3, GRID, chunk_size=2),
                                   "fn must be callable"),
    "store an existing file": (lambda s: run_sweep(MEMBER, GRID, chunk_size=CHUNK, store=s),
                               "exists and is not a folder"),
    "store a folder of other files": (lambda s: run_sweep(MEMBER, GRID, chunk_size=CHUNK,
                                                          store=s),
                                      "is a folder of other files"),
    # The spec types
    "Grid without axes": (lambda s: Grid(), "at least one axis"),
    "Grid empty axis": (lambda s: Grid(a=[]), "non-empty 1-D"),
    "Grid 2-D axis": (lambda s: Grid(a=[[1.0, 2.0]]), "non-empty 1-D"),
    "Grid strings": (lambda s: Grid(a=["x", "y"]), "must be numeric"),
    "Cases empty": (lambda s: Cases([]), "non-empty list"),
    "Cases different names": (lambda s: Cases([{"a": 1.0}, {"b": 2.0}]), "same parameters"),
    "Cases named case": (lambda s: Cases([{"case": 1.0}]), "'case' is the name"),
    # The store itself
    "ChunkStore manifest without fingerprint": (lambda s: ChunkStore(s, {"chunk_size": 2}),
                                                "fingerprint"),
    "ChunkStore overwrite shared": (lambda s: ChunkStore(s, {"fingerprint": "f"}, shared=True,
                                                         overwrite=True), "only"),
    "failure_summary without status": (
        lambda s: failure_summary(xr.Dataset({"y": ("x", np.zeros(2))})), "'status' and"),
}


def _file(store):
    store.write_text("my notes")


def _folder_of_other_files(store):
    store.mkdir()
    (store / "mine.txt").write_text("my data")


#: What is on disk before the call, for the cases about an existing path.
SETUP = {"store an existing file": _file,
         "store a folder of other files": _folder_of_other_files}


@pytest.mark.parametrize("case", list(RUN_SWEEP))
def test_bad_sweep_input_is_one_value_error(case, tmp_path):
    call, needle = RUN_SWEEP[case]
    store = tmp_path / "store"
    SETUP.get(case, lambda s: None)(store)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    with pytest.raises(ValueError) as info:
        call(store)
    message = str(info.value)
    assert "\n" not in message and needle in message, message
    assert sorted(p.name for p in tmp_path.rglob("*")) == before  # nothing created
    if case in SETUP:  # and the user's files untouched
        assert (store.read_text() if store.is_file() else (store / "mine.txt").read_text()) \
            in ("my notes", "my data")
