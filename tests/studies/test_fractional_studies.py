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
    # The usage example of docs/fractional.md runs as printed (so that it does not rot), and
    # its α-derivative is finite and non-zero. Slow tier like the notebooks (about 10-20 s,
    # most of it compiling the reverse pass).
    import pathlib
    import re

    text = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "fractional.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    namespace = {}
    exec(compile(code.replace("print(", "_ = ("), "docs/fractional.md", "exec"), namespace)
    value, derivative = namespace["peak"](0.5), namespace["jax"].grad(namespace["peak"])(0.5)
    assert np.isfinite(value) and np.isfinite(derivative) and derivative != 0.0


@pytest.mark.slow
@pytest.mark.parametrize("member", [shimmy.shimmy_member, fractional.shimmy_fractional_member])
def test_duration_whose_save_grid_rounds_past_t1_runs(member):
    # 0.001·700 = 0.7000000000000001 > 0.7: the members clip their save grid to the duration,
    # which simulate and simulate_batch require (ts inside [t0, t1]).
    assert 0.001 * np.arange(701)[-1] > 0.7
    out = member(MEMBER, duration=0.7)
    assert float(out["t_final"]) == 0.7
