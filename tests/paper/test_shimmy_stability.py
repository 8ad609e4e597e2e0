"""The shimmy model's stability study (memjax.paper.stability).

Each test compares with something independent: the eigenvalues of the unreduced Jacobian,
finite differences of eigenvalues and of the critical speed, and time simulations of the
nonlinear model.
"""


import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import compilations, sort_eigenvalues

from memjax.models import shimmy
from memjax.paper import stability as st
from memjax.studies import stability


def test_shimmy_structure():
    """Two structural zeros (the damper nodes), no absement dependence, both methods equal."""
    params = shimmy.ShimmyParams.for_load("full", v=15.0)
    full = st.shimmy_linearization(params, reduce=False)
    assert full.neutral_states() == st.NEUTRAL
    assert [full.labels[i] for i in st.NEUTRAL] == ["z_s1", "z_s2"]
    assert float(jnp.max(jnp.abs(full.zeta_jacobian))) == 0.0
    assert float(jnp.max(jnp.abs(full.residual))) == 0.0
    classical = st.shimmy_linearization(params, "classical", reduce=False)
    np.testing.assert_allclose(classical.matrix, full.matrix, rtol=0, atol=1e-9)
    lam_full = sort_eigenvalues(np.linalg.eigvals(np.asarray(full.matrix)))
    lam_red = np.asarray(stability.modal_analysis(full.reduced()).eigenvalues)
    assert np.sum(np.abs(lam_full) < 1e-9) == 2
    np.testing.assert_allclose(sort_eigenvalues(np.concatenate([lam_red, [0, 0]])), lam_full,
                               atol=1e-8)
    assert "z_s1" in full.reduced().explain()


@pytest.mark.parametrize("load", ["none", "half", "full"])
def test_modal_table(load):
    params = shimmy.ShimmyParams.for_load(load)
    modes = st.shimmy_modes(params)
    rows = stability.mode_table(modes, shimmy.COORDINATES, st.SHIMMY_LABELS)
    assert rows[0]["mode"] == "body roll" and rows[1]["mode"] == "body bounce"
    # the printed model: body modes almost undamped (the damper c4 is in series with the
    # inerter), both below 2 % as the linear prediction of the issue says
    assert 0 < rows[0]["damping_ratio"] < 1e-3 and 0 < rows[1]["damping_ratio"] < 2e-2
    hop = [r for r in rows if r["mode"].startswith("wheel hop")]
    assert len(hop) == 2 and all(9 < r["natural_frequency_hz"] < 12 for r in hop)
    assert "| body roll |" in stability.table_markdown(rows)


def test_eigenvalue_gradient_matches_finite_differences():
    """d(steering abscissa)/dv through the perturbation formula of modal_analysis."""
    params = shimmy.ShimmyParams.for_load("full")
    g = lambda v: st.steering_abscissa(params.with_speed(v))  # noqa: E731
    d = float(jax.grad(g)(20.0))
    h = 1e-4
    fd = (float(g(20.0 + h)) - float(g(20.0 - h))) / (2 * h)
    np.testing.assert_allclose(d, fd, rtol=1e-7)


@pytest.mark.slow
def test_critical_speed_gradient_matches_finite_differences():
    """dv_c/d(D, P_h, r_h) by implicit differentiation against central differences, 1e-5
    relative (the acceptance bound). The variant with the reciprocal caster torque couples the
    suspension into the steering; without it the gradient is structurally zero (slow test)."""
    params = shimmy.ShimmyParams.for_load("full", reciprocal_caster_torque=True)
    lo, hi = 12.0, 15.0
    vc = float(st.critical_speed(params, lo, hi))
    assert 13 < vc < 15
    assert abs(float(st.steering_abscissa(params.with_speed(vc)))) < 1e-9
    grad = jax.grad(lambda p: st.critical_speed(p, lo, hi))(params)
    for get in (lambda p: p.meminerter.D, lambda p: p.meminerter.P_h,
                lambda p: p.meminerter.r_h):
        x0 = float(get(params))
        h = 1e-4 * x0
        up = float(st.critical_speed(eqx.tree_at(get, params, jnp.asarray(x0 + h)), lo, hi))
        dn = float(st.critical_speed(eqx.tree_at(get, params, jnp.asarray(x0 - h)), lo, hi))
        fd = (up - dn) / (2 * h)
        # bisection to 1e-13 relative and O(h²) ≈ 1e-8 truncation: FD good to ~1e-7
        np.testing.assert_allclose(float(get(grad)), fd, rtol=1e-5)


def test_stability_map_compiles_once():
    params = shimmy.ShimmyParams()
    speeds, loads = jnp.linspace(5, 60, 8), jnp.linspace(600, 960, 4)
    m = st.stability_map(params, speeds, loads)
    assert m.steering_abscissa.shape == (8, 4)
    speeds2, loads2 = jax.block_until_ready((speeds + 1.0, loads - 10.0))
    with compilations() as compiled:
        jax.block_until_ready(st.stability_map(params, speeds2, loads2))
    assert not compiled
    # another setter and base on a grid of the same size: the same program
    full = params.with_load(960.0)
    with compilations() as compiled:
        trail = st.stability_map(full, speeds, jnp.linspace(0.03, 0.1, 4),
                                 setter=shimmy.ShimmyParams.with_trail)
    assert not [c for c in compiled if "_map" in c], compiled
    np.testing.assert_allclose(trail.steering_abscissa[:, 2],
                               [st.steering_abscissa(full.with_trail(float(trail.values[2]))
                                                     .with_speed(float(v))) for v in speeds],
                               rtol=1e-9, atol=1e-12)
    # the unladen vehicle is stable, the fully laden one is not above about 14 m/s
    a = np.asarray(m.steering_abscissa)
    assert np.all(a[:, 0] < 0) and np.any(a[:, -1] > 0)


def test_shimmy_modes_compiles_once_for_defaults_and_set_values():
    """A default speed (weakly typed, from a Python float) and one set by with_speed, the
    method given or left out: one compiled program."""
    p = shimmy.ShimmyParams.for_load("full")
    jax.block_until_ready(st.shimmy_modes(p, "integrated").eigenvalues)
    with compilations() as compiled:
        jax.block_until_ready(st.shimmy_modes(p.with_speed(31.0)).eigenvalues)
        jax.block_until_ready(st.shimmy_modes(p.with_load(700.0), method="integrated")
                              .eigenvalues)
    assert not [c for c in compiled if "_modes" in c], compiled


def test_critical_speed_compiles_once_for_every_bracket():
    """A bracket given as Python floats (as the report and the notebook give it) is not a
    static argument: a second bracket reuses the compiled bisection, and both find the same
    crossing (the full-load loss of stability near 14 m/s, bracketed by the speed grid)."""
    params = shimmy.ShimmyParams.for_load("full")
    first = float(st.critical_speed(params, 13.0, 15.0))
    with compilations() as compiled:
        second = float(st.critical_speed(params, 13.5, 14.5))
    assert not compiled
    assert 13.5 < first < 14.5
    np.testing.assert_allclose(second, first, rtol=0, atol=1e-10)


@pytest.mark.slow
def test_time_simulation_confirms_linear_prediction():
    """Decay below v_c and growth above it at the predicted rate and frequency, then a limit
    cycle whose amplitude vanishes at v_c (supercritical)."""
    params = shimmy.ShimmyParams.for_load("full")
    vc = float(st.critical_speed(params, 12.0, 15.0))
    for v in (vc - 2.0, vc + 2.0):
        p = params.with_speed(v)
        modes = st.shimmy_modes(p)
        lam = np.asarray(modes.eigenvalues)
        steer = np.asarray(modes.shares)[:3].sum(0) > 0.5
        k = np.argmax(np.where(steer & (lam.imag > 0), lam.real, -np.inf))
        ts, theta, status = st.straight_running(p, t1=6.0, theta0=1e-3)
        assert int(status) == 0
        rate, freq = st.growth_and_frequency(ts, theta, 1.0, 6.0)
        assert np.sign(rate) == np.sign(v - vc)
        np.testing.assert_allclose(rate, lam[k].real, rtol=0.02)
        np.testing.assert_allclose(freq, lam[k].imag / (2 * np.pi), rtol=1e-3)
    offsets = np.array([0.5, 1.0, 2.0])
    r = st.limit_cycle_amplitudes(params, vc + offsets, t1=120.0, theta0=0.03, window=10.0)
    assert np.all(r["settled"]) and np.all(r["status"] == 0)
    assert r["ts"][0] == pytest.approx(110.0) and r["theta1"].shape == (3, 5001)
    # supercritical Hopf: amplitude ∝ (v − v_c)^½ (measured 0.47 over 0.25-1 m/s above v_c)
    exponent = np.polyfit(np.log(offsets), np.log(r["amplitude"]), 1)[0]
    assert 0.35 < exponent < 0.65
    # and no large cycle below v_c: a 0.1 rad start decays
    below = st.limit_cycle_amplitudes(params, np.array([vc - 0.5]), t1=100.0, theta0=0.1)
    assert below["amplitude"][0] < 1e-3


def test_straight_running_saves_from_a_later_time():
    """`save_from` keeps the save times of the whole grid from that time on, and their values:
    saving does not move the steps."""
    p = shimmy.ShimmyParams.for_load("full", v=20.0)
    ts, theta, status = st.straight_running(p, t1=1.0, save_dt=0.01)
    tail_ts, tail, tail_status = st.straight_running(p, t1=1.0, save_dt=0.01, save_from=0.6)
    keep = np.asarray(ts) >= 0.6
    assert int(status) == int(tail_status) == 0 and keep.sum() == 41
    np.testing.assert_array_equal(np.asarray(tail_ts), np.asarray(ts)[keep])
    np.testing.assert_allclose(np.asarray(tail), np.asarray(theta)[keep], rtol=1e-12,
                               atol=1e-15)


def test_parallel_damper_variant():
    """c_p = 0 is the printed model; c_p > 0 damps the body modes by the closed-form amount
    of a damper on a single-degree-of-freedom mode, c_eff/(2 m ω) with the lever ratio r."""
    with pytest.raises(ValueError, match="c_p"):
        shimmy.ShimmyParams(c_p=-1.0)
    printed = st.shimmy_linearization(shimmy.ShimmyParams())
    zero = st.shimmy_linearization(shimmy.ShimmyParams(c_p=0.0))
    np.testing.assert_array_equal(printed.matrix, zero.matrix)
    c_p = 300.0
    params = shimmy.ShimmyParams(c_p=c_p)
    rows = stability.mode_table(st.shimmy_modes(params), shimmy.COORDINATES, st.SHIMMY_LABELS)
    bounce = next(r for r in rows if r["mode"] == "body bounce")
    # body bounce on two dampers c_p (each at the body end of the branch, stroke r z_w − z_b
    # with the wheel nearly still at 1.3 Hz): ζ ≈ 2 c_p / (2 m_b ω), minus the printed ~0.001
    omega = 2 * np.pi * bounce["natural_frequency_hz"]
    expected = 2 * c_p / (2 * float(params.m_b) * omega)
    np.testing.assert_allclose(bounce["damping_ratio"], expected, rtol=0.1)


@pytest.mark.parametrize("argv, name", [
    (["stability", "--v-min", "5", "--v-max", "1"], "--v-min"),
    (["stability", "--v-max", "500"], "--v-max"),
    (["stability", "--n-speeds", "1"], "--n-speeds"),
    (["stability", "--n-values", "100000"], "--n-values"),
])
def test_cli_rejects_bad_input(argv, name, capsys, tmp_path, monkeypatch):
    """Through the memjax command's entry point: one line naming the parameter, exit code 2."""
    from memjax.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and name in err[0] and "Traceback" not in err[0]


@pytest.mark.slow
def test_parallel_damper_reduces_random_road_response():
    """On the same road, a parallel damper lowers the suspension stroke and tire-load RMS that
    the almost undamped printed model shows (the direction the Table 5 fit relies on)."""
    r = st.random_rms([0.0, 3000.0], cases=(1,), duration=2.0)
    assert np.all(r["status"][1] == 0)
    for name in ("SWS_L", "SWS_R", "DTL_L", "DTL_R"):
        low, high = r["values"][1][name]
        assert high < 0.8 * low, name


@pytest.mark.slow
def test_report_lists_every_file_it_writes_and_announces_each_phase(tmp_path, capsys):
    """`stability_report` on a small grid: the summary's ``files`` are exactly the files in
    the folder (no temporary left), ``stability.json`` holds the same summary, and each of
    the five phases (no limit cycle) is announced on stderr with its duration (slow: about
    50 s, all compilation)."""
    import json

    out = tmp_path / "st"
    summary = st.stability_report(str(out), v_min=5.0, v_max=40.0, n_speeds=4, n_values=2,
                                  limit_cycle=False, progress=True)
    assert sorted(summary["files"]) == sorted(p.name for p in out.iterdir())
    assert summary["files"][-1] == "stability.json"
    saved = json.loads((out / "stability.json").read_text())
    assert saved["files"] == summary["files"]
    assert saved["critical_speeds"] == summary["critical_speeds"]
    lines = capsys.readouterr().err.strip().splitlines()
    assert [line.split(" [")[1].split("]")[0] for line in lines] == [f"{k}/5" for k in
                                                                     range(1, 6)]
    assert all(line.startswith("memjax stability [") and line.endswith(" s)")
               for line in lines)
