"""Fractional variants of the studies: the Figure 4 system with a fractional mem-damper and the
shimmy model with fractional dampers c4, through the sweep machinery, α swept.

References: the integer-order members (α = 1), direct member calls, central differences.
"""

import functools

import numpy as np
import pytest

from memjax import studies
from memjax.models import examples, fractional, shimmy


def test_figure4_alpha_sweep():
    # α as a swept parameter: run_sweep (vmapped chunks) gives the member's own values to
    # rounding (1e-12), and α = 1 is the integer-order Figure 4 member.
    alphas = [0.3, 0.5, 0.7, 0.9, 1.0]
    ds = studies.run_sweep(fractional.figure4_fractional_member, studies.Grid(alpha=alphas),
                         chunk_size=5, progress=False)
    assert not ds["failed"].values.any()
    for alpha in alphas:
        direct = fractional.figure4_fractional_member({"alpha": alpha})
        np.testing.assert_allclose(ds["rms_acc"].sel(alpha=alpha), direct["rms_acc"],
                                   rtol=1e-12)
    integer = examples.figure4_member({})
    np.testing.assert_allclose(ds["rms_acc"].sel(alpha=1.0), integer["rms_acc"], rtol=1e-12)
    # A lower order makes the damper stiffer-like and less dissipative at this frequency: the
    # response differs by more than the scheme's accuracy (a test that could fail).
    assert abs(ds["rms_acc"].sel(alpha=0.5) / integer["rms_acc"] - 1) > 1e-2


MEMBER = {"load": 0.5, "speed": 20.0, "road_class": 1.0, "seed": 3}
DURATION = 0.5


@pytest.mark.slow
def test_shimmy_alpha_sweep_and_integer_limit():
    # α swept through run_sweep, which runs the member's batched form in lockstep
    # (shimmy_fractional_batch): equal to the member's own single runs (memjax.simulate) to
    # rounding, and α = 1 equals the integer-order shimmy member on the same road and steps to
    # 1e-9 relative (the two formulations, c4 in D̄ or in Q, differ by the Tsit5 truncation
    # error only).
    member = functools.partial(fractional.shimmy_fractional_member, duration=DURATION)
    assert fractional.shimmy_fractional_member.batched is fractional.shimmy_fractional_batch
    alphas = (0.5, 1.0)
    ds = studies.run_sweep(member, studies.Cases([{**MEMBER, "alpha": a} for a in alphas]),
                           chunk_size=2, progress=False)
    assert not ds["failed"].values.any()
    for i, alpha in enumerate(alphas):
        single = fractional.shimmy_fractional_member({**MEMBER, "alpha": alpha},
                                                     duration=DURATION)
        for name in shimmy.INDICATORS:
            np.testing.assert_allclose(ds[name].values[i], single[name], rtol=1e-12,
                                       err_msg=f"alpha {alpha} {name}")
    integer = shimmy.shimmy_member(MEMBER, duration=DURATION)
    for name in shimmy.INDICATORS:
        np.testing.assert_allclose(ds[name].values[1], integer[name], rtol=1e-9)
    assert abs(ds["BA"].values[0] / integer["BA"] - 1) > 1e-2


@pytest.mark.slow
def test_shimmy_alpha_sensitivity_matches_central_differences():
    # Forward-mode d(RMS)/dα through the fixed-step solve against central differences with
    # step 1e-4 (truncation ~1e-8 relative); bound 1e-5 on each indicator whose derivative is
    # not negligible (|dv/dα| · 0.1 > 1e-6 |v|).
    alpha, h = 0.6, 1e-4
    sens = fractional.shimmy_alpha_sensitivity({**MEMBER, "alpha": alpha}, duration=DURATION)
    up = fractional.shimmy_fractional_member({**MEMBER, "alpha": alpha + h}, duration=DURATION)
    down = fractional.shimmy_fractional_member({**MEMBER, "alpha": alpha - h},
                                               duration=DURATION)
    checked = 0
    for name, (value, derivative) in sens.items():
        fd = (up[name] - down[name]) / (2 * h)
        if abs(fd) * 0.1 > 1e-6 * abs(value):
            assert abs(derivative / fd - 1) < 1e-5, (name, float(derivative), float(fd))
            checked += 1
    assert checked >= 5


@pytest.mark.slow
def test_docs_example_runs():
    # The usage examples of docs/fractional.md run as printed, in order in one namespace (so
    # that they do not rot). The first one's α-derivative is finite and non-zero; the second
    # (two fractional elements composed with an AuxLayout, under simulate's defaults) reaches
    # t1. Slow tier like the notebooks (about 20-30 s, most of it compiling).
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "fractional.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 2
    namespace = {}
    for code in blocks:
        exec(compile(code.replace("print(", "_ = ("), "docs/fractional.md", "exec"), namespace)
    value, derivative = namespace["peak"](0.5), namespace["jax"].grad(namespace["peak"])(0.5)
    assert np.isfinite(value) and np.isfinite(derivative) and derivative != 0.0
    sol = namespace["sol"]
    assert int(sol.status) == 0 and bool(np.all(sol.valid))
    # The damper's equivalent damping (≈ +11 N·s/m) outweighs the lagging spring's (≈ −2.5,
    # both from the fractional impedances at 10 rad/s, see the docs): the motion decays, about
    # like exp(−0.4 t).
    x = np.asarray(sol.state.x[:, 0])
    assert np.max(np.abs(x[-10:])) < 0.5 * np.max(np.abs(x[:10]))


@pytest.mark.slow
@pytest.mark.parametrize("member", [shimmy.shimmy_member, fractional.shimmy_fractional_member])
def test_duration_whose_save_grid_rounds_past_t1_runs(member):
    # 0.001·700 = 0.7000000000000001 > 0.7: the members clip their save grid to the duration,
    # which simulate and simulate_batch require (ts inside [t0, t1]).
    assert 0.001 * np.arange(701)[-1] > 0.7
    out = member(MEMBER, duration=0.7)
    assert float(out["t_final"]) == 0.7


@pytest.mark.bad_input
@pytest.mark.parametrize("member, caller", [
    (shimmy.shimmy_member, "shimmy_member"),
    (fractional.shimmy_fractional_member, "shimmy_fractional_member"),
])
def test_unknown_member_parameter_names_the_member_and_what_it_reads(member, caller):
    # Both members read their conditions through shimmy.member_conditions; each error names
    # its own member and lists its own parameters.
    with pytest.raises(ValueError, match=rf"unknown member parameters \['alhpa'\]; {caller} "
                                         r"understands \[.*'seed'"):
        member({"alhpa": 0.5}, duration=0.1)


def test_fractional_member_reads_the_conditions_of_the_shimmy_member():
    # The same function reads them: the fractional member's parameters and road are those of
    # member_conditions for the same member (m_b given directly, a gq, a geometry field).
    member = {"m_b": 700.0, "gq": 64e-6, "seed": 4, "D": 0.055, "speed": 15.0}
    base = shimmy.ShimmyParams()
    params, road = shimmy.member_conditions(member, base, duration=0.2, road_dt=1e-3)
    assert float(params.m_b) == 700.0 and float(params.meminerter.D) == 0.055
    assert float(params.v) == 15.0
    state0, (p2, road2, _) = fractional._shimmy._run(
        {**member, "alpha": 0.6}, base, 0.2, 1e-3, None, 1e-3, 4000.0, 0.5)
    assert float(p2.m_b) == 700.0 and float(p2.meminerter.D) == 0.055
    np.testing.assert_array_equal(road2.profile(0.1), road.profile(0.1))
