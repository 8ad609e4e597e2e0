"""Random-road sweeps of the shimmy model (memjax.models.shimmy.shimmy_member with
memjax.studies.run_sweep): the on-the-fly reduction against one full simulate_shimmy run, a
load × speed × road class × seed sweep against a Python loop of single unbatched runs, resume
after a SIGKILL, and derivatives of the RMS body acceleration with respect to the mem-inerter
geometry (reverse against forward mode against central finite differences, batched against
unbatched).

Default tier: 1 s runs (16 members). Slow tier: the issue's acceptance size, 3 loads × 3 speeds ×
2 road classes × 8 seeds of 10 s each, and the derivatives (their compilations alone take
40-100 s each on 2 cores).
"""

import functools
import os
import signal
import subprocess
import sys
import textwrap
import time

import jax
import numpy as np
import pytest

from memjax import Status
from memjax.models.shimmy import (
    INDICATORS,
    SWEEP_STROKE_LIMIT,
    ShimmyParams,
    indicator_values,
    liftoff_fraction,
    lowest_stroke,
    peak_stroke,
    random_road,
    road_class_gq,
    shimmy_member,
    simulate_shimmy,
)
from memjax.studies import Cases, Grid, normalized_sensitivities, run_sweep, value_and_gradient

OUTPUTS = INDICATORS + ("peak_stroke", "lowest_stroke", "liftoff_L", "liftoff_R", "t_final",
                        "status")
STROKE_CODES = (Status.FIRST_CONSTRAINT, Status.FIRST_CONSTRAINT + 1)  # left, right

# Module-level function objects: run_sweep hashes fn by identity, so every sweep of SHORT with
# the same parameter names, dtypes and chunk size shares one compiled program, and SINGLE is
# compiled once for every unbatched call.
SHORT = functools.partial(shimmy_member, duration=1.0)
SINGLE = jax.jit(SHORT)
CHUNK = 6
# Road classes B and D: at 30 m/s on class D the mem-inerter runs into its stroke limit w/2
# within the first second (2 of the 16 members fail on the stroke constraint, a third comes
# within 5 % of it); the others run to the end.
GRID = Grid(load=[0.0, 1.0], speed=[10.0, 30.0], road_class=[1, 3], seed=[0, 1])


def _members(spec):
    members = spec.members()
    return [{name: values[i] for name, values in members.items()} for i in range(spec.size)]


def _compare_with_loop(ds, spec, single):
    """Every member of the sweep `ds` against ``single(member)``: every value to 1e-9
    relative, status and end time exactly. The batched and unbatched programs fuse and order
    float operations differently, and fixed steps leave no adaptive amplification of that
    rounding; runs stop at 0.9·w/2 (``SWEEP_STROKE_LIMIT``), before the last per cent of the
    stroke where the explicit step no longer resolves the node and would amplify it (see
    :func:`memjax.models.shimmy.shimmy_member`).
    Returns, per kind (ran to the end / stopped on the stroke), the number of members, the
    largest relative deviation of a value and the largest difference of the end times [s].
    """
    report = {"ran": [0, 0.0, 0.0], "stopped": [0, 0.0, 0.0]}
    for member in _members(spec):
        ref = jax.device_get(single(member))
        got = {name: ds[name].sel(member).item() for name in OUTPUTS}
        kind = "ran" if int(ref["status"]) == 0 else "stopped"
        report[kind][0] += 1
        assert got["status"] == int(ref["status"]), member
        # The sweep runs each chunk in lockstep (shimmy_batch on a chunk), the single run is a
        # batch of one compiled as another program: end times to an ulp, not bitwise.
        np.testing.assert_allclose(got["t_final"], float(ref["t_final"]), rtol=1e-14, atol=0,
                                   err_msg=str(member))
        for name in OUTPUTS:
            want = float(ref[name])
            np.testing.assert_allclose(got[name], want, rtol=1e-9, atol=0,
                                       err_msg=f"member {member}, output {name}")
            assert np.isfinite(got[name]), (member, name)
            if want != 0 and name != "status":
                report[kind][1] = max(report[kind][1], abs(got[name] - want) / abs(want))
    return report


@pytest.fixture(scope="module")
def short_sweep():
    return run_sweep(SHORT, GRID, chunk_size=CHUNK, progress=False)


@pytest.mark.parametrize("case, rtol", [
    ({"load": 1.0, "speed": 10.0, "road_class": 2, "seed": 0}, 1e-9),  # lifts off 4 % of the time
    # Stops on the stroke limit 0.9·w/2 after about 0.6 s.
    ({"load": 0.0, "speed": 30.0, "road_class": 3, "seed": 1}, 1e-9),
], ids=["ok", "stroke-failure"])
def test_reduction_equals_one_full_run(case, rtol):
    """The summaries folded in inside the solver's loop equal the indicators of one
    simulate_shimmy run over the whole horizon saved every millisecond (an independent path:
    one memjax.simulate solve over diffrax, then the package's indicator_values, peak_stroke and
    liftoff_fraction on the full time series)."""
    out = jax.device_get(SINGLE({k: np.asarray(v) for k, v in case.items()}))
    params = ShimmyParams(m_b=600.0 + 360.0 * case["load"], v=case["speed"],
                          stroke_limit=SWEEP_STROKE_LIMIT)
    road = random_road(jax.random.key(case["seed"]), params=params, speed=case["speed"],
                       gq=road_class_gq(case["road_class"]), duration=1.0)
    sol = simulate_shimmy(params, road, t1=1.0)
    assert int(out["status"]) == int(sol.status)
    np.testing.assert_allclose(out["t_final"], sol.t_final, rtol=1e-12)
    # A failed run counts the samples before its failing step (of 0.5 ms) only.
    window = None if case["road_class"] != 3 else (0.0, float(sol.t_final) - 0.25e-3)
    expected = {k: float(v) for k, v in
                indicator_values(sol, params, road, "rms", window=window).items()}
    expected["peak_stroke"] = float(np.max(peak_stroke(sol, params, window)))
    expected["lowest_stroke"] = float(np.min(lowest_stroke(sol, params, window)))
    expected["liftoff_L"], expected["liftoff_R"] = map(
        float, liftoff_fraction(sol, params, road, window))
    for name, value in expected.items():
        # The same steps and save times, reduced in another order: rounding only.
        np.testing.assert_allclose(out[name], value, rtol=rtol, atol=0, err_msg=name)
    if case["road_class"] == 3:
        assert int(out["status"]) in STROKE_CODES and 0.5 < float(out["t_final"]) < 0.75
        # the last millisecond sample before the stop is close to the limit 0.9·w/2
        limit = SWEEP_STROKE_LIMIT * float(params.meminerter.max_stroke)
        assert 0.95 * limit < float(out["peak_stroke"]) <= limit
    else:
        assert int(out["status"]) == 0 and float(out["liftoff_L"]) > 0  # the wheel does lift


def test_short_sweep_equals_loop_of_single_runs(short_sweep):
    ds = short_sweep
    assert ds.sizes == dict(zip(GRID.dims, GRID.shape))
    assert ds.attrs["n_chunks"] == 3 and ds.attrs["chunks_computed"] == 3
    report = _compare_with_loop(ds, GRID, SINGLE)
    print(f"\n[members, largest relative deviation, largest end-time difference]: {report}; "
          f"{int(ds['failed'].sum())} failed")
    failed = ds["failed"].values
    assert 0 < failed.sum() < GRID.size
    assert np.all(np.isin(ds["status"].values[failed], STROKE_CODES))
    assert np.all(ds["t_final"].values[~failed] == 1.0)
    # the seed is a parameter: two roads of one class give different values
    ba = ds["BA"].sel(load=0.0, speed=10.0, road_class=1).values
    assert abs(ba[0] - ba[1]) > 0.01 * ba[0]


# --- resume after a SIGKILL -----------------------------------------------------------------
RESUME_SCRIPT = textwrap.dedent("""
    import os, signal, sys
    import memjax
    from memjax.studies import run_sweep
    import test_shimmy_sweep as t

    fn, grid, chunk = {"short": (t.SHORT, t.GRID, t.CHUNK),
                       "full": (t.FULL, t.FULL_GRID, t.FULL_CHUNK)}[sys.argv[2]]

    def die(i, outputs):
        if i == 1:  # chunks 0 and 1 are on disk: die abruptly, no cleanup, no finally
            os.kill(os.getpid(), signal.SIGKILL)

    run_sweep(fn, grid, chunk_size=chunk, store=sys.argv[1], progress=False, on_chunk=die)
""")


def _kill_and_resume(tmp_path, which, fn, grid, chunk, uninterrupted):
    """Run the sweep in a subprocess that SIGKILLs itself after its second chunk, rerun it
    here on the same store, and check that only the missing chunks were computed and that
    the result is identical to the uninterrupted sweep."""
    store = tmp_path / "store"
    env = {**os.environ, "PYTHONPATH": os.path.dirname(__file__)}
    proc = subprocess.run([sys.executable, "-c", RESUME_SCRIPT, str(store), which], env=env,
                          capture_output=True, text=True, timeout=1800)
    assert proc.returncode == -signal.SIGKILL, proc.stderr[-4000:]
    assert sorted(p.name for p in store.glob("chunk_*.npz")) == ["chunk_000000.npz",
                                                                 "chunk_000001.npz"]
    before = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("chunk_*")}
    assert not (store / "sweep.nc").exists()

    computed = []
    resumed = run_sweep(fn, grid, chunk_size=chunk, store=store, progress=False,
                        on_chunk=lambda i, out: computed.append(i))
    n_chunks = resumed.attrs["n_chunks"]
    assert computed == list(range(2, n_chunks))  # finished chunks loaded, not recomputed
    assert resumed.attrs["chunks_loaded"] == 2
    assert resumed.attrs["chunks_computed"] == n_chunks - 2
    after = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in store.glob("chunk_*")}
    assert {k: after[k] for k in before} == before  # nor rewritten
    # Identical to the uninterrupted sweep: the killed process ran the same XLA program.
    for name in uninterrupted.data_vars:
        np.testing.assert_array_equal(resumed[name].values, uninterrupted[name].values,
                                      err_msg=name)


def test_resume_after_sigkill(tmp_path, short_sweep):
    _kill_and_resume(tmp_path, "short", SHORT, GRID, CHUNK, short_sweep)


# --- the acceptance size (slow) -------------------------------------------------------------
FULL = functools.partial(shimmy_member, duration=10.0)
FULL_GRID = Grid(load=[0.0, 0.5, 1.0], speed=[10.0, 20.0, 30.0], road_class=[0, 1],
                 seed=np.arange(8))
FULL_CHUNK = 24


@pytest.fixture(scope="module")
def full_sweep():
    start = time.perf_counter()
    ds = run_sweep(FULL, FULL_GRID, chunk_size=FULL_CHUNK, progress=False)
    return ds, time.perf_counter() - start


@pytest.mark.slow
def test_full_sweep_equals_loop_of_single_runs(full_sweep):
    """3 loads × 3 speeds × 2 road classes (A, B) × 8 seeds, 10 s each, in one run_sweep call,
    against 144 unbatched calls of the same member function, jitted once."""
    ds, sweep_s = full_sweep
    assert ds.sizes == {"load": 3, "speed": 3, "road_class": 2, "seed": 8}
    assert ds.attrs["n_chunks"] == 6
    start = time.perf_counter()
    report = _compare_with_loop(ds, FULL_GRID, jax.jit(FULL))
    loop_s = time.perf_counter() - start
    print(f"\nshimmy 144 x 10 s: run_sweep {sweep_s:.1f} s, loop of single runs {loop_s:.1f} s;"
          f" [members, largest relative deviation]: {report}; {int(ds['failed'].sum())} failed")
    failed = ds["failed"].values
    codes, counts = np.unique(ds["status"].values, return_counts=True)
    print(f"status codes {dict(zip(codes.tolist(), counts.tolist()))}")
    # Every failure is the stroke limit 0.9 × the domain (a stroke status, at either end:
    # −0.9·w/2 or 0.9·w/2), and runs that stop are checked to 1e-9 too (above). A run that
    # stops at the upper end has its peak stroke near 0.9·w/2; one that stops at the lower end
    # need not, so no side is asserted.
    max_stroke = float(ShimmyParams().meminerter.max_stroke)
    assert np.all(np.isin(ds["status"].values[failed], STROKE_CODES))
    for name in OUTPUTS:
        assert np.all(np.isfinite(ds[name].values)), name
    # The class B road is the class A road of the same seed scaled by 2 (4× G_q): in a linear
    # model the RMS body acceleration would double exactly (runs well inside the stroke only).
    inside = ~ds["failed"] & (ds["peak_stroke"] < 0.9 * max_stroke)
    both = (inside.sel(road_class=0) & inside.sel(road_class=1)).values
    ratio = (ds["BA"].sel(road_class=1) / ds["BA"].sel(road_class=0)).values[both]
    assert both.sum() >= 20 and np.all((ratio > 1.8) & (ratio < 2.3)), ratio


@pytest.mark.slow
def test_full_sweep_resumes_after_sigkill(tmp_path, full_sweep):
    """The acceptance sweep killed after 2 of its 6 chunks: the rerun computes only the other
    4 and gives the same Dataset, bit for bit."""
    _kill_and_resume(tmp_path, "full", FULL, FULL_GRID, FULL_CHUNK, full_sweep[0])


# --- derivatives with respect to the geometry (slow: compilations of 40-100 s each) ----------
GEOMETRY = ("D", "P_h", "r_h")
P0 = {"load": 0.5, "speed": 20.0, "road_class": 1, "seed": 0, "D": 0.05, "P_h": 0.014,
      "r_h": 0.006}


def rms_body_acceleration(params, adjoint):
    """RMS body acceleration over 0.5 s of class B road."""
    return shimmy_member(params, adjoint, duration=0.5)["BA"]


@pytest.fixture(scope="module")
def derivatives():
    return {m: value_and_gradient(rms_body_acceleration, P0, GEOMETRY, mode=m)
            for m in ("reverse", "forward")}


@pytest.mark.slow
def test_geometry_gradient_reverse_forward_and_finite_differences(derivatives):
    (y_rev, g_rev), (y_fwd, g_fwd) = derivatives["reverse"], derivatives["forward"]
    assert float(y_rev) == pytest.approx(float(y_fwd), rel=1e-13)
    for name in GEOMETRY:
        # Two orderings of one chain rule through the same discrete solver: rounding only.
        np.testing.assert_allclose(g_rev[name], g_fwd[name], rtol=1e-9, err_msg=name)
        h = 1e-5 * P0[name]
        # The values of the forward-mode program at shifted points (no extra compilation).
        plus = value_and_gradient(rms_body_acceleration, {**P0, name: P0[name] + h}, GEOMETRY,
                                  mode="forward")[0]
        minus = value_and_gradient(rms_body_acceleration, {**P0, name: P0[name] - h}, GEOMETRY,
                                   mode="forward")[0]
        fd = (float(plus) - float(minus)) / (2 * h)
        # Fixed steps make the discrete solution smooth in the geometry: central differences
        # err by ~(h/p)² ≈ 1e-10 (truncation) and ~1e-16/1e-5 (cancellation), relative.
        np.testing.assert_allclose(g_rev[name], fd, rtol=1e-5, err_msg=name)
        assert abs(float(g_rev[name])) > 1e-3 * float(y_rev) / P0[name], name


BATCH = [{**P0, "D": D, "speed": v, "seed": s}
         for D, v, s in ((0.045, 10.0, 1), (0.05, 20.0, 0), (0.06, 30.0, 2))]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["forward", "reverse"])
def test_vmapped_gradients_equal_unbatched(mode, derivatives):
    table = normalized_sensitivities(rms_body_acceleration, Cases(BATCH), GEOMETRY, mode=mode,
                                     chunk_size=3)
    assert not table["failed"].any()
    for i, member in enumerate(BATCH):
        y, g = value_and_gradient(rms_body_acceleration, member, GEOMETRY, mode=mode)
        got = table.isel(case=i).sel(output="y")
        np.testing.assert_allclose(got["value"], y, rtol=1e-12)
        for name in GEOMETRY:
            np.testing.assert_allclose(got["derivative"].sel(parameter=name), g[name],
                                       rtol=1e-10, err_msg=f"{mode} {member} {name}")
    # the batch point equal to P0 reproduces the fixture's gradient (another compilation)
    _, g0 = derivatives[mode]
    got = table.isel(case=1).sel(output="y")
    for name in GEOMETRY:
        np.testing.assert_allclose(got["derivative"].sel(parameter=name), g0[name], rtol=1e-10)
