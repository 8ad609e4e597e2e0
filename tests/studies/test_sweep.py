"""Sweeps (memjax.studies.run_sweep) against a Python loop of single unbatched runs, resumed after
a SIGKILL, without recompilation, and sharded over 4 forced host devices.

The member function is the Figure 4 system (mem-inerter + mass + spring + damper) over a short
horizon with fixed steps: cheap, and every parameter of it (mem-inerter geometry, mass, k, c,
initial velocity) is swept.
"""

import functools
import os
import signal
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest
import xarray as xr

import memjax
from memjax.models.examples import figure4_batch, figure4_member
from memjax.studies import Cases, Grid, run_sweep

# One module-level function object: run_sweep hashes fn by identity, so every sweep below with
# the same parameter names and chunk size shares one compiled program.
FIG4_KWARGS = dict(t1=1.0, steps=100, n_save=51)
TRACES = {"fig4": 0, "cheap": 0}


def fig4(member):
    TRACES["fig4"] += 1  # a Python side effect: runs once per trace, never per evaluation
    return figure4_member(member, **FIG4_KWARGS)


CHUNK = 3
# Every Figure 4 parameter is swept. With the larger piston (D = 0.055 m: b0 ≈ 700 kg/m against
# 246 kg/m at D = 0.045 m) a start at v0 = 0.2 m/s runs into the stroke limit w/2 = 0.05 m: the
# inertial term −B'(x) ẋ² = b0 ẋ² of eq 24 pushes the stroke outwards, and the more so the
# larger b0. Those 4 members fail on the stroke constraint; the other 12 run to t1.
GRID = Grid(D=[0.045, 0.055], P_h=[0.014], r_h=[0.006], mass=[8.0, 12.0], k=[800.0, 1200.0],
            c=[5.0], v0=[0.05, 0.2])
OUTPUTS = ("ptp_x", "rms_acc", "peak_stroke", "t_final", "status")
STROKE = memjax.Status.FIRST_CONSTRAINT


def _member(ds, **sel):
    return {name: ds[name].sel(sel).item() for name in OUTPUTS}


def _compare_with_single_runs(ds, single):
    members = GRID.members()
    for i in range(GRID.size):
        member = {name: values[i] for name, values in members.items()}
        ref = jax.device_get(single({k: np.float64(v) for k, v in member.items()}))
        got = _member(ds, **member)
        for name in OUTPUTS:
            # 1e-9: the batched and the unbatched program may fuse and order float operations
            # differently; the solver's fixed steps leave no adaptive amplification of rounding.
            np.testing.assert_allclose(got[name], ref[name], rtol=1e-9, atol=0,
                                       err_msg=f"member {member}, output {name}")


@pytest.fixture(scope="module")
def grid_result():
    before = TRACES["fig4"]
    ds = run_sweep(fig4, GRID, chunk_size=CHUNK, progress=False)
    ds.attrs["traces"] = TRACES["fig4"] - before
    return ds


@pytest.fixture(scope="module")
def single():
    return jax.jit(fig4)


def test_sweep_equals_loop_of_single_runs(grid_result, single):
    ds = grid_result
    assert ds.sizes == dict(zip(GRID.dims, GRID.shape))
    assert ds.attrs["n_chunks"] == 6 and ds.attrs["chunks_computed"] == 6  # 16 = 5·3 + 1
    _compare_with_single_runs(ds, single)


def test_lockstep_sweep_equals_loop_of_single_runs(grid_result, single):
    """figure4_member has a batched form (figure4_batch: memjax.simulate_batch with the
    summaries folded in inside the loop), which run_sweep takes, also through
    functools.partial: the same values as the single runs (memjax.simulate) and as the vmapped
    sweep of the wrapper without it, failures included."""
    fn = functools.partial(figure4_member, **FIG4_KWARGS)
    assert figure4_member.batched is figure4_batch
    ds = run_sweep(fn, GRID, chunk_size=CHUNK, progress=False)
    assert int(ds["failed"].sum()) == int(grid_result["failed"].sum()) == 4
    _compare_with_single_runs(ds, single)


def test_failing_member_is_flagged_and_others_kept(grid_result):
    ds = grid_result
    status = ds["status"].values
    failed = ds["failed"].values
    big_fast = (ds["D"] == 0.055) & (ds["v0"] == 0.2)
    expected = big_fast.broadcast_like(ds["status"]).transpose(*ds["status"].dims).values
    assert failed.sum() == 4
    np.testing.assert_array_equal(failed, expected)
    assert np.all(status[failed] == STROKE)
    assert np.all(status[~failed] == 0)
    assert np.all(ds["t_final"].values[failed] < FIG4_KWARGS["t1"])
    for name in ("ptp_x", "rms_acc", "peak_stroke"):
        assert np.all(np.isfinite(ds[name].values[~failed])), name
    assert ds.attrs["n_failed"] == failed.sum()


def test_nonfinite_output_counts_as_failed():
    def cheap(member):
        TRACES["cheap"] += 1
        return {"y": 1.0 / member["a"]}  # no status: run_sweep adds a zero one

    ds = run_sweep(cheap, Grid(a=[1.0, 0.0, 2.0]), chunk_size=2, progress=False)
    assert ds["status"].values.tolist() == [0, 0, 0]
    assert ds["failed"].values.tolist() == [False, True, False]
    np.testing.assert_array_equal(ds["y"].values, [1.0, np.inf, 0.5])


def test_no_recompilation_when_values_change(grid_result):
    """One compilation per fn and chunk shape, whatever the values, the number of members or
    the padding of the last chunk; a different chunk shape is a new program (the counter does
    count compilations)."""
    assert grid_result.attrs["traces"] == 1  # 6 chunks, the last one padded: one trace
    before = TRACES["fig4"]
    other = Grid(D=[0.05], P_h=[0.012, 0.016], r_h=[0.005], mass=[10.0], k=[1000.0, 1100.0],
                 c=[2.0, 4.0], v0=[0.1])
    cases = Cases([{**{n: float(v[i]) for n, v in GRID.members().items()}, "v0": 0.07}
                   for i in range(4)])
    run_sweep(fig4, other, chunk_size=CHUNK, progress=False)
    run_sweep(fig4, cases, chunk_size=CHUNK, progress=False)
    assert TRACES["fig4"] == before

    def cheap(member):
        TRACES["cheap"] += 1
        return {"y": member["a"] ** 2, "status": (member["a"] < 0).astype(int)}

    before = TRACES["cheap"]
    run_sweep(cheap, Grid(a=[1.0, 2.0, 3.0]), chunk_size=2, progress=False)
    run_sweep(cheap, Grid(a=np.linspace(-1, 1, 7)), chunk_size=2, progress=False)
    assert TRACES["cheap"] == before + 1
    run_sweep(cheap, Grid(a=[1.0, 2.0, 3.0]), chunk_size=4, progress=False)
    assert TRACES["cheap"] == before + 2


def test_cases_dimension_and_netcdf_roundtrip(tmp_path):
    cases = [{"D": 0.05, "P_h": 0.014, "r_h": 0.006, "mass": 10.0, "k": 1000.0, "c": 5.0,
              "v0": v0} for v0 in (0.05, 0.1, 0.15, 0.3)]
    ds = run_sweep(fig4, cases, chunk_size=CHUNK, progress=False, store=tmp_path / "s")
    assert ds["rms_acc"].dims == ("case",)
    np.testing.assert_array_equal(ds["v0"].values, [0.05, 0.1, 0.15, 0.3])
    on_disk = xr.open_dataset(tmp_path / "s" / "sweep.nc", engine="h5netcdf").load()
    xr.testing.assert_identical(on_disk, ds)
    ds.to_netcdf(tmp_path / "again.nc", engine="h5netcdf")
    assert not list((tmp_path / "s").glob(".*.tmp"))


# --- resume after a SIGKILL -----------------------------------------------------------------
RESUME_SCRIPT = textwrap.dedent("""
    import functools, os, signal, sys
    import memjax
    from memjax.studies import Cases, run_sweep
    from memjax.models.examples import figure4_member
    from test_sweep import RESUME_CASES, CHUNK, fig4

    def die(i, outputs):
        if i == 1:  # chunks 0 and 1 are on disk: die abruptly, no cleanup, no finally
            os.kill(os.getpid(), signal.SIGKILL)

    run_sweep(fig4, Cases(RESUME_CASES), chunk_size=CHUNK, store=sys.argv[1], progress=False,
              on_chunk=die)
""")
RESUME_CASES = [{"D": D, "P_h": 0.014, "r_h": 0.006, "mass": 10.0, "k": k, "c": 5.0, "v0": v0}
                for D in (0.045, 0.05) for k in (900.0, 1100.0) for v0 in (0.08, 0.12)]


@pytest.mark.fault
def test_resume_after_sigkill(tmp_path):
    store = tmp_path / "store"
    env = {**os.environ, "PYTHONPATH": os.path.dirname(__file__)}
    proc = subprocess.run([sys.executable, "-c", RESUME_SCRIPT, str(store)], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    n_chunks = -(-len(RESUME_CASES) // CHUNK)
    files = sorted(p.name for p in store.glob("chunk_*.npz"))
    assert files == ["chunk_000000.npz", "chunk_000001.npz"]
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("chunk_*")}
    assert not (store / "sweep.nc").exists()

    computed = []
    resumed = run_sweep(fig4, Cases(RESUME_CASES), chunk_size=CHUNK, store=store,
                        progress=False, on_chunk=lambda i, out: computed.append(i))
    assert computed == list(range(2, n_chunks))  # finished chunks were loaded, not recomputed
    assert resumed.attrs["chunks_loaded"] == 2
    assert resumed.attrs["chunks_computed"] == n_chunks - 2
    after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("chunk_*")}
    assert {k: after[k] for k in before} == before  # not rewritten either
    # A third call loads everything.
    again = run_sweep(fig4, Cases(RESUME_CASES), chunk_size=CHUNK, store=store, progress=False)
    assert again.attrs["chunks_loaded"] == n_chunks

    # Identical to an uninterrupted sweep: the killed process ran the same XLA program.
    fresh = run_sweep(fig4, Cases(RESUME_CASES), chunk_size=CHUNK, progress=False)
    for ds in (resumed, again):
        for name in fresh.data_vars:
            np.testing.assert_array_equal(ds[name].values, fresh[name].values, err_msg=name)


def test_store_refuses_another_sweep(tmp_path):
    store = tmp_path / "store"
    cases = Cases(RESUME_CASES[:2])
    run_sweep(fig4, cases, chunk_size=CHUNK, store=store, progress=False)
    with pytest.raises(ValueError, match="holds another sweep"):
        run_sweep(fig4, cases, chunk_size=CHUNK + 1, store=store, progress=False)
    with pytest.raises(ValueError, match="holds another sweep"):
        run_sweep(fig4, Cases(RESUME_CASES[:3]), chunk_size=CHUNK, store=store, progress=False)


def test_invalid_specs():
    with pytest.raises(ValueError, match="non-empty"):
        Grid(a=[])
    with pytest.raises(ValueError, match="same parameters"):
        Cases([{"a": 1.0}, {"b": 2.0}])
    with pytest.raises(ValueError, match="ambiguous"):
        run_sweep(fig4, {"a": [1.0]}, chunk_size=2)
    with pytest.raises(ValueError, match="chunk_size"):
        run_sweep(fig4, Grid(a=[1.0]), chunk_size=0)
    with pytest.raises(ValueError, match="cannot be a parameter"):
        run_sweep(fig4, Grid(status=[1.0]), chunk_size=2)


# --- sharding over 4 forced host devices -----------------------------------------------------
SHARD_SCRIPT = textwrap.dedent("""
    import jax, numpy as np, xarray as xr
    import memjax
    from memjax.studies import Grid, run_sweep
    from memjax.studies._sweep import _run_chunk, _place
    from jax.sharding import Mesh, NamedSharding, PartitionSpec
    from test_sweep import GRID, fig4

    assert len(jax.devices()) == 4, jax.devices()
    sharded = run_sweep(fig4, GRID, chunk_size=6, progress=False)  # rounded up to 8
    single = run_sweep(fig4, GRID, chunk_size=8, progress=False, devices=jax.devices()[:1])
    assert sharded.attrs["n_devices"] == 4 and sharded.attrs["chunk_size"] == 8
    assert single.attrs["n_devices"] == 1
    for name in single.data_vars:
        np.testing.assert_allclose(sharded[name].values, single[name].values, rtol=1e-14,
                                   atol=0, err_msg=name)
    # the chunk really ran on 4 devices, 2 members each
    sharding = NamedSharding(Mesh(np.array(jax.devices()), ("batch",)), PartitionSpec("batch"))
    members = {k: v[:8] for k, v in GRID.members().items()}
    out = _run_chunk(fig4, _place(members, sharding))
    assert len(out["rms_acc"].sharding.device_set) == 4
    assert {s.data.shape for s in out["rms_acc"].addressable_shards} == {(2,)}
    print("sharded ok")
""")


def test_sharded_sweep_equals_single_device():
    env = {**os.environ, "PYTHONPATH": os.path.dirname(__file__),
           "XLA_FLAGS": (os.environ.get("XLA_FLAGS", "")
                         + " --xla_force_host_platform_device_count=4").strip(),
           "JAX_PLATFORMS": "cpu"}
    proc = subprocess.run([sys.executable, "-c", SHARD_SCRIPT], env=env, capture_output=True,
                          text=True, timeout=400)
    assert proc.returncode == 0, proc.stderr[-4000:]
    assert "sharded ok" in proc.stdout
