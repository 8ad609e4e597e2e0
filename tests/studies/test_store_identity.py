"""A store answers only for the sweep that filled it: a changed member function, a changed
value bound to it (partial argument, closure value, equinox field, code), other members, another
chunk size or other metadata is refused before anything is computed, with one line naming what
differs; overwrite=True starts over and gives the fresh sweep's results bitwise; a member
function whose state has no description needs the caller's fn_key. And the result says how
many members failed, and why (failure_summary, the Dataset's `failures`)."""

import functools

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from cheap_member import CHUNK, GRID, MEMBER, STOP, cheap, expected

from memjax.studies import Grid, StoreMismatch, failure_summary, run_sweep


def _files(store):
    return {p.name: p.read_bytes() for p in store.iterdir()}


def _sweep(fn, store, grid=GRID, **kwargs):
    return run_sweep(fn, grid, chunk_size=kwargs.pop("chunk_size", CHUNK), store=store,
                     progress=False, **kwargs)


def _refused(fn, store, needle, **kwargs):
    """The sweep is refused before computing: one line naming `needle`; the store untouched."""
    before = _files(store)
    computed = []
    with pytest.raises(StoreMismatch) as info:
        _sweep(fn, store, on_chunk=lambda i, out: computed.append(i), **kwargs)
    message = str(info.value)
    assert "\n" not in message and "holds another sweep" in message, message
    assert needle in message, message
    assert "use a new store, or overwrite it" in message
    assert computed == [] and _files(store) == before


def test_stored_results_are_the_members_values(tmp_path):
    ds = _sweep(MEMBER, tmp_path / "s")
    want = expected()
    np.testing.assert_allclose(ds["y"].values.ravel(), want["y"], rtol=1e-15, atol=0)
    np.testing.assert_array_equal(ds["status"].values.ravel(), want["status"])


def test_changed_partial_argument_is_refused(tmp_path):
    _sweep(MEMBER, tmp_path / "s")
    _refused(functools.partial(cheap, scale=3.0), tmp_path / "s",
             "the values bound to the member function")


def test_other_member_function_is_refused(tmp_path):
    _sweep(MEMBER, tmp_path / "s")

    def other(member):
        return {"y": member["a"] + member["b"]}

    _refused(other, tmp_path / "s", "the member function (stored")


def test_changed_closure_value_is_refused(tmp_path):
    def make(k):
        def member(m):
            return {"y": k * m["a"]}
        return member

    _sweep(make(1.0), tmp_path / "s")
    _refused(make(2.0), tmp_path / "s", "the values bound to the member function")
    assert _sweep(make(1.0), tmp_path / "s").attrs["chunks_loaded"] == 4  # the same: resumed


class Scaled(eqx.Module):
    scale: jnp.ndarray
    offset: float = eqx.field(static=True, default=0.0)

    def __call__(self, m):
        return {"y": self.scale * m["a"] + self.offset}


@pytest.mark.parametrize("change", ["array field", "static field"])
def test_changed_equinox_field_is_refused(tmp_path, change):
    _sweep(Scaled(jnp.asarray(1.0)), tmp_path / "s")
    other = (Scaled(jnp.asarray(1.5)) if change == "array field"
             else Scaled(jnp.asarray(1.0), offset=1.0))
    _refused(other, tmp_path / "s", "the values bound to the member function")


def test_other_members_or_chunk_size_are_refused(tmp_path):
    _sweep(MEMBER, tmp_path / "s")
    _refused(MEMBER, tmp_path / "s", "the members (grid or cases)",
             grid=Grid(a=np.linspace(0.0, 3.0, 8), b=[1.0, 2.0]))
    _refused(MEMBER, tmp_path / "s", "the chunk size (stored 4, now 5)", chunk_size=5)


def test_changed_metadata_is_refused_naming_the_key(tmp_path):
    _sweep(MEMBER, tmp_path / "s", metadata={"duration": 0.5, "params.c4": 4500.0})
    _refused(MEMBER, tmp_path / "s", "scenario key duration (stored 0.5, now 1.0)",
             metadata={"duration": 1.0, "params.c4": 4500.0})


def test_overwrite_starts_over_with_the_fresh_results(tmp_path):
    _sweep(MEMBER, tmp_path / "s")
    other = functools.partial(cheap, scale=3.0)
    ds = _sweep(other, tmp_path / "s", overwrite=True)
    assert ds.attrs["chunks_computed"] == 4 and ds.attrs["chunks_loaded"] == 0
    fresh = run_sweep(other, GRID, chunk_size=CHUNK, progress=False)
    for name in fresh.data_vars:
        np.testing.assert_array_equal(ds[name].values, fresh[name].values, err_msg=name)
    assert _sweep(other, tmp_path / "s").attrs["chunks_loaded"] == 4  # its own store now


class Opaque:
    """A callable whose state (here a plain attribute) memjax cannot describe."""

    def __init__(self, k):
        self.k = k

    def __call__(self, m):
        return {"y": self.k * m["a"]}


def test_unfingerprintable_member_needs_fn_key(tmp_path):
    with pytest.raises(ValueError, match="pass fn_key="):
        _sweep(Opaque(1.0), tmp_path / "s")
    assert not (tmp_path / "s").exists()
    assert run_sweep(Opaque(1.0), GRID, chunk_size=CHUNK, progress=False) is not None
    _sweep(Opaque(1.0), tmp_path / "s", fn_key="opaque k=1")
    with pytest.raises(StoreMismatch, match="the member function"):
        _sweep(Opaque(2.0), tmp_path / "s", fn_key="opaque k=2")


def test_failures_are_counted_by_status(tmp_path):
    ds = _sweep(MEMBER, tmp_path / "s")
    # Hand count: a = 3.0 is the only grid value > 2.5, with both values of b.
    line = "2 of 14 members failed: 2 constraint violated: a < 2.5 (status 5)"
    assert ds.attrs["failures"] == line == failure_summary(ds)
    assert int(ds["failed"].sum()) == 2 and set(ds["status"].values.ravel()) == {0, STOP}
    import xarray as xr
    with xr.open_dataset(tmp_path / "s" / "sweep.nc", engine="h5netcdf") as back:
        assert failure_summary(back) == line and back.attrs["failures"] == line


def test_failure_summary_of_a_clean_sweep_and_a_nonfinite_output():
    ds = run_sweep(lambda m: {"y": jnp.log(m["a"])}, Grid(a=[-1.0, 1.0, 2.0]), chunk_size=3,
                   progress=False)
    assert failure_summary(ds) == "1 of 3 members failed: 1 a non-finite output (status 0)"
    ds = run_sweep(lambda m: {"y": m["a"]}, Grid(a=[1.0, 2.0]), chunk_size=2, progress=False)
    assert ds.attrs["failures"] == "0 of 2 members failed"
