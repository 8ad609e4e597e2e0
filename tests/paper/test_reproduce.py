"""The output machinery of ``memjax reproduce`` and the parameterisation of ``memjax calibrate``.

The simulations themselves are checked in test_shimmy.py and test_trends.py; here: atomic
writes, the tables beside the paper's values, a failed run reported (not raised), the bounds of
the calibration variables, and (slow) the quick reproduction end to end, the PTP values of the
calibration loss against diffrax, and several road seeds in one batch against one at a time.
"""

import csv
import io
import json
import math
import os

import jax.numpy as jnp
import numpy as np
import pytest

from memjax.models.shimmy import INDICATORS, STROKE_CONSTRAINTS, TABLE4
from memjax.paper.reproduction import CaseResult
from memjax.paper.reproduction._calibrate import to_physical, to_unconstrained
from memjax.paper.reproduction._report import (
    _csv,
    _error_range,
    _load_label,
    _markdown,
    _status_note,
    stopped_cases,
)
from memjax.studies.internal import save_figure, write_json, write_text


def fake_case(name="none", status_i=0, t_final=5.0):
    vi = {k: 1.0 + i for i, k in enumerate(INDICATORS)}
    vc = {k: 1.1 * v for k, v in vi.items()}
    return CaseResult(
        name=name, statistic="ptp", integrated=vi, classical=vc,
        error={k: abs(vc[k] - vi[k]) / vi[k] for k in vi},
        status={"integrated": status_i, "classical": 0},
        message={"integrated": "success" if status_i == 0 else
                 "constraint violated: " + STROKE_CONSTRAINTS[0],
                 "classical": "success"},
        t_final={"integrated": t_final, "classical": 5.0}, window_end=min(t_final, 5.0) - 0.01,
        liftoff={"integrated": [0.0, 0.1], "classical": [0.0, 0.0]},
        peak_stroke={"integrated": [0.04, 0.03], "classical": [0.03, 0.03]},
        num_steps={"integrated": 10, "classical": 10})


def test_atomic_write_replaces_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "a.txt"
    write_text(path, "first")
    write_text(path, "second")
    assert path.read_text() == "second"
    assert sorted(os.listdir(tmp_path)) == ["a.txt"]


def test_atomic_write_failure_keeps_old_file(tmp_path):
    path = tmp_path / "s.json"
    write_json(path, {"x": 1.0, "bad": math.nan})
    assert json.loads(path.read_text()) == {"x": 1.0, "bad": None}  # NaN written as null
    with pytest.raises(TypeError):
        write_json(path, {"x": object()})
    assert json.loads(path.read_text())["x"] == 1.0
    assert sorted(os.listdir(tmp_path)) == ["s.json"]


def test_save_figure_writes_png_and_keeps_old_file_on_failure(tmp_path):
    from matplotlib.figure import Figure

    path = tmp_path / "f.png"
    fig = Figure(figsize=(2, 1))
    fig.add_subplot().plot([0, 1], [1, 0])
    save_figure(fig, path, dpi=50)
    first = path.read_bytes()
    assert first[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(tmp_path)) == ["f.png"]
    with pytest.raises(ValueError):
        save_figure(fig, path, dpi=-1)  # Matplotlib refuses a negative resolution
    assert path.read_bytes() == first
    assert sorted(os.listdir(tmp_path)) == ["f.png"]


def test_tables_put_paper_values_beside_ours():
    results = {"none": fake_case()}
    md = _markdown("T4", results, TABLE4, _load_label, "ptp")
    # BA row: ours 1, 1.1, 10 %; the paper's 9.4783, 11.7546, 24.01 %.
    assert "| BA | m/s² | 1 | 1.1 | 10.00 % | 9.478 | 11.75 | 24.01 % |" in md
    assert "both runs reached the end" in md
    rows = list(csv.DictReader(io.StringIO(_csv("4", results, TABLE4, _load_label))))
    assert [r["indicator"] for r in rows] == list(INDICATORS)
    ba = rows[0]
    assert (float(ba["integrated"]), float(ba["classical"])) == (1.0, 1.1)
    assert float(ba["error (fraction)"]) == pytest.approx(0.1, rel=1e-12)
    assert (ba["paper integrated"], ba["paper classical"], ba["paper error (fraction)"]) == (
        "9.4783", "11.7546", "0.2401")
    assert ba["status integrated"] == "success"


def test_failed_run_is_reported_not_raised():
    r = fake_case(status_i=5, t_final=3.2)
    note = _status_note(r)
    assert "stroke left" in note and "t = 3.200 s" in note and "[0, 3.190] s" in note
    assert not r.ok
    md = _markdown("T", {"none": r}, TABLE4, _load_label, "ptp")
    assert note in md


def test_reproduction_outputs_mark_stopped_cases_consistently(tmp_path, monkeypatch, capsys):
    # "none" ran to the end (errors 10 %); "full" stopped at 3.2 s with errors of 250 %, the
    # kind of number a run outside its domain produced: it must be marked as stopped in the
    # Markdown, the CSV and the console line, and kept out of the headline range.
    done = fake_case("none")
    stopped = fake_case("full", status_i=5, t_final=3.2)
    stopped = CaseResult(**{**stopped.__dict__, "error": {k: 2.5 for k in INDICATORS}})
    results = {"none": done, "full": stopped}
    md = _markdown("T4", results, TABLE4, _load_label, "ptp")
    section = md.split("### ")[2]
    assert section.startswith(_load_label("full") + " — stopped at t = 3.200 s")
    assert "| BA | m/s² | 1 † | 1.1 † | 250.00 % † |" in section
    assert "†" not in md.split("### ")[1]
    rows = list(csv.DictReader(io.StringIO(_csv("4", results, TABLE4, _load_label))))
    assert {(r["case"], r["complete"], r["stopped at [s]"]) for r in rows} == {
        ("none", "yes", ""), ("full", "no", "3.2")}
    assert _error_range(results) == pytest.approx([0.1, 0.1])
    listed = stopped_cases(results)
    assert set(listed) == {"full"} and listed["full"]["t_stop"] == 3.2
    # The console's headline takes the same range and names the stopped case.
    from memjax.cli import _commands

    summary = {"table4_error_range": _error_range(results), "table5_error_range": [None, None],
               "paper_table4_error_range": [0.0607, 0.2454],
               "paper_table5_error_range": [0.0517, 0.1723], "table4_stopped": listed,
               "table5_stopped": {}, "elapsed_s": {"total": 1.0}, "files": []}
    monkeypatch.setattr("memjax.paper.reproduction.reproduce", lambda **kw: summary)
    args = type("Args", (), {"out": tmp_path, "no_progress": True})()
    assert _commands.reproduce(args) == 0
    printed = capsys.readouterr().out
    assert "Table 4 (pulse, PTP) 10.00%-10.00%" in printed and "250" not in printed
    assert "Table 4 case full: stopped at t = 3.200 s" in printed
    assert "Table 5 (random, RMS) none ran to the end" in printed


def test_calibration_parameterisation_bounds_and_inverse():
    u = to_unconstrained(3.0, 250.0, 0.02, -0.01)
    back = to_physical(u)
    np.testing.assert_allclose([back[k] for k in ("pulse_length", "J_br", "theta0", "theta3_0")],
                               [3.0, 250.0, 0.02, -0.01], rtol=1e-12)
    # Far out in the unconstrained space the values sit at (not beyond) their bounds; 1e-12
    # relative allows for the rounding of exp(log 25).
    for u, ends in ((50.0, (8.0, 2000.0, 0.1, 0.05)), (-50.0, (1.0, 25.0, 0.0, -0.05))):
        v = to_physical(jnp.full(4, u))
        np.testing.assert_allclose([v["pulse_length"], v["J_br"], v["theta0"], v["theta3_0"]],
                                   ends, rtol=1e-12, atol=1e-15)


@pytest.mark.slow
def test_quick_reproduce_writes_everything(tmp_path):
    """``reproduce(quick=True)`` end to end (about 2 min: four programs to compile)."""
    from memjax.paper.reproduction import reproduce

    summary = reproduce(out=tmp_path, quick=True, progress=False)
    names = {"table4.csv", "table4.md", "table5.csv", "table5.md", "summary.json",
             "fig8_pulse_no_load.png", "fig10_random_case2.png"}
    assert names <= set(os.listdir(tmp_path))
    assert not [n for n in os.listdir(tmp_path) if n.endswith(".tmp")]
    assert summary["stages_completed"] == ["pulse", "random", "trends"]
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert set(on_disk["table4"]) == {"none", "half", "full"}
    assert set(on_disk["table5"]) == {"1", "2", "3", "4", "3h"}
    for case in on_disk["table4"].values():
        assert all(np.isfinite(case["integrated"][k]) for k in INDICATORS)


@pytest.mark.slow
def test_calibration_gradient_matches_finite_difference():
    """The gradient the fit follows (reverse mode through 2500 equal Tsit5 steps) against a
    central finite difference of the same loss, no-load case (about 2 min: the gradient
    compiles slowly). h = 1e-4 in the unconstrained variables: the truncation error of the
    difference, O(h²) relative to the curvature scale O(1), is ~1e-8, and the loss is smooth
    there (the pulse and the PTP extrema are interior). Measured agreement ~1e-7 relative;
    1e-5 asserted."""
    import jax

    from memjax.paper.reproduction._calibrate import make_loss

    loss = make_loss(("none",))
    value_and_grad = jax.jit(jax.value_and_grad(loss, has_aux=True))
    u = to_unconstrained(3.5, 200.0, 0.025, 0.01)
    (value, (_, status)), grad = value_and_grad(u)
    assert int(status[0]) == 0 and np.isfinite(float(value))
    h = 1e-4
    for i in range(4):
        e = jnp.zeros(4).at[i].set(h)
        (up, _), _ = value_and_grad(u + e)
        (down, _), _ = value_and_grad(u - e)
        fd = (float(up) - float(down)) / (2 * h)
        assert abs(float(grad[i]) - fd) <= 1e-5 * max(abs(fd), 1e-3), (i, float(grad[i]), fd)


@pytest.mark.slow
def test_calibration_ptp_lockstep_matches_vmap_of_simulate():
    """The PTP values inside the calibration loss (one ``memjax.simulate_batch`` over the loads,
    the extremes folded in at the save times) against an independent route: ``jax.vmap`` of
    ``simulate_shimmy`` through diffrax with ``diffrax.StepTo`` on the same grid, the whole
    history saved, and ``indicator_values(..., "ptp")`` of it. The same discrete solution, so
    equal to rounding (measured ~1e-12 relative over the 5 s window of the fit); 1e-9 asserted.
    A 1 s window with 500 steps at a point away from the defaults, three loads."""
    import diffrax
    import equinox as eqx
    import jax

    from memjax.models.shimmy import (
        ShimmyParams,
        indicator_values,
        pulse_road,
        simulate_shimmy,
    )
    from memjax.paper.reproduction._calibrate import _ptp_batch, with_fitted

    duration, steps = 1.0, 500
    base = jax.tree.map(lambda *a: jnp.stack(a),
                        *[ShimmyParams.for_load(load) for load in ("none", "half", "full")])
    params = with_fitted(base, to_physical(to_unconstrained(3.0, 300.0, 0.03, -0.01)))
    ptp, status = _ptp_batch(params, duration, steps)
    ts = jnp.linspace(0.0, duration, 501)

    @eqx.filter_jit
    def reference(params):
        def one(p):
            road = pulse_road(p)
            sol = simulate_shimmy(
                p, road, t1=duration, ts=ts, max_steps=steps + 1,
                stepsize_controller=diffrax.StepTo(ts=jnp.linspace(0.0, duration, steps + 1)))
            v = indicator_values(sol, p, road, "ptp")
            return jnp.stack([v[k] for k in INDICATORS]), sol.status

        return jax.vmap(one)(params)

    ref_ptp, ref_status = reference(params)
    np.testing.assert_array_equal(np.asarray(status), 0)
    np.testing.assert_array_equal(np.asarray(ref_status), 0)
    np.testing.assert_allclose(np.asarray(ptp), np.asarray(ref_ptp), rtol=1e-9, atol=0)


@pytest.mark.slow
def test_random_cases_by_seed_match_one_seed_at_a_time():
    """Several road seeds in one lockstep batch give the results of one batch per seed
    (``random_cases``): the members are independent, so equal to rounding (1e-9 relative
    asserted on every value and error; 1 s runs, two cases, two seeds)."""
    from memjax.paper.reproduction import random_cases, random_cases_by_seed

    cases, seeds = ("1", "2"), (0, 3)
    together = random_cases_by_seed(seeds, cases, duration=1.0, keep_series=[(3, "2")])
    assert set(together) == set(seeds)
    for seed in seeds:
        alone = random_cases(cases, duration=1.0, seed=seed, keep_series=("2",))
        assert set(together[seed]) == set(cases)
        for case in cases:
            a, b = together[seed][case], alone[case]
            assert a.name == case and a.status == b.status and a.window_end == b.window_end
            for field in ("integrated", "classical", "error"):
                np.testing.assert_allclose([getattr(a, field)[k] for k in INDICATORS],
                                           [getattr(b, field)[k] for k in INDICATORS],
                                           rtol=1e-9, atol=0)
    assert together[3]["2"].series is not None and together[0]["2"].series is None


@pytest.mark.slow
def test_run_method_random_road_matches_vmap_of_simulate():
    """``run_method`` on a random road (one lockstep ``memjax.simulate_batch``) against an
    independent route: ``jax.vmap`` of ``simulate_shimmy`` through diffrax, whose equal steps
    on a random road are the same discrete solution (equal to rounding; 1e-9 relative
    asserted). Two parallel-damper values of case 4 on the road of seed 0, over 1 s, and the
    classical method; the statistic over each run's own window, as ``run_method`` documents."""
    import equinox as eqx
    import jax

    from memjax.models.shimmy import (
        ShimmyParams,
        indicator_values,
        random_road,
        simulate_shimmy,
    )
    from memjax.paper.reproduction import STOP_MARGIN, run_method, stack_cases

    params = [ShimmyParams.for_load("full", v=30.0, c_p=c) for c in (0.0, 4000.0)]
    road = random_road(jax.random.key(0), "B", params=params[0], duration=1.0)
    values, status, t_final = run_method(params, [road, road], t1=1.0, method="classical",
                                         statistic="rms")
    ts = jnp.linspace(0.0, 1.0, 1001)

    @eqx.filter_jit
    def reference(p, r):
        def one(p_, r_):
            sol = simulate_shimmy(p_, r_, method="classical", t1=1.0, ts=ts)
            end = jnp.where(sol.status == 0, sol.t_final, sol.t_final - STOP_MARGIN)
            v = indicator_values(sol, p_, r_, "rms", (jnp.zeros_like(end), end))
            return jnp.stack([v[k] for k in INDICATORS]), sol.status, sol.t_final

        return jax.vmap(one)(p, r)

    ref, ref_status, ref_t = reference(stack_cases(params), stack_cases([road, road]))
    np.testing.assert_array_equal(status, np.asarray(ref_status))
    np.testing.assert_allclose(t_final, np.asarray(ref_t), rtol=1e-12)
    got = np.stack([values[k] for k in INDICATORS], axis=-1)
    np.testing.assert_allclose(got, np.asarray(ref), rtol=1e-9, atol=0)
