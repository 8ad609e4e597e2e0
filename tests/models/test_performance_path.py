"""The fast path of ``benchmarks/fast_path.py``: as accurate as promised, and compiled once.

The fast path integrates the shimmy model with fixed 2 ms Tsit5 steps and saves only the nine
indicator signals (``memjax.simulate(..., steps=..., save_fn=...)``). Its claim, measured on the
5 s pulse in ``benchmarks/run.py``, is PTP indicators within 1e-6 relative of the adaptive
float64 reference at rtol 1e-9; here it is checked on a short case (the first second: the
initial shimmy transient, the whole pulse and the first body-bounce peaks, where the largest
errors of the 5 s run occur) for three loads and initial angles.
"""

import logging
import sys
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import fast_path as fp  # noqa: E402

from memjax.models.shimmy import INDICATORS  # noqa: E402

T1 = 1.0


@pytest.fixture(scope="module")
def short_batch():
    return fp.batch_params(jnp.array([600.0, 960.0, 780.0]), jnp.array([0.02, 0.01, 0.03]))


def test_fast_path_matches_reference(short_batch):
    """PTP of every indicator within 1e-6 relative of adaptive Tsit5 at rtol 1e-9/atol 1e-12
    (the reference's own error is ~1e-7 on BA, ≤1e-9 elsewhere, against rtol 1e-11). The fast
    path's largest errors, ~8e-7 on BA and ~7e-7 on θ3, are the step (2 ms, the largest that
    meets 1e-6 on the 5 s pulse) and the interpolation to the 1 ms save grid; a 4x looser
    bound would pass a 2.5 ms step, which fails the 5 s claim."""
    fast, status_fast = fp.pulse_ptp(short_batch, kind="fast", t1=T1)
    ref, status_ref = fp.pulse_ptp(short_batch, kind="reference", t1=T1)
    assert np.all(np.asarray(status_fast) == 0) and np.all(np.asarray(status_ref) == 0)
    rel = np.abs(np.asarray(fast) / np.asarray(ref) - 1.0)
    worst = {name: float(rel[:, i].max()) for i, name in enumerate(INDICATORS)}
    assert max(worst.values()) <= 1e-6, worst
    # The indicators are not trivially equal: the cases differ by more than the tolerance.
    assert np.min(np.abs(np.asarray(ref)[0] / np.asarray(ref)[1] - 1.0)) > 1e-4


def test_fast_path_equals_library_indicators(short_batch):
    """The saved signals give the same PTP as ``memjax.models.shimmy.indicator_values`` of a full
    solution on the same steps: the same solve, the signals only evaluated elsewhere, so they
    agree to rounding, amplified in the roll acceleration BRAA (~0.06 rad/s² from moments of
    ~100 N·m, observed 2e-12); 1e-10 leaves room for that, and is far below any step error."""
    import memjax
    from memjax.models.shimmy import indicator_values, initial_state, integrated_system, pulse_road

    p = jax.tree_util.tree_map(lambda a: a[0], short_batch)
    road = pulse_road(p)
    sol = memjax.simulate(integrated_system(), initial_state(p), (p, road), t1=T1,
                          ts=fp.save_times(T1), **fp.solve_options("fast", T1))
    lib = np.array([float(v) for v in indicator_values(sol, p, road).values()])
    fast, _ = fp.pulse_ptp(short_batch, kind="fast", t1=T1)
    np.testing.assert_allclose(np.asarray(fast)[0], lib, rtol=1e-10)


def test_sweep_values_do_not_recompile(short_batch):
    """New values of swept parameters (load, initial angle, mem-inerter geometry, tyre
    coefficients) reuse the compiled program: no new jit cache entry and no XLA compilation."""
    fp.pulse_ptp(short_batch, kind="fast", t1=T1)  # compiled (or already cached)
    entries = fp.pulse_ptp._cache_size()
    other = fp.batch_params(jnp.array([700.0, 900.0, 650.0]), jnp.array([0.015, 0.025, 0.02]))
    other = eqx.tree_at(lambda p: (p.meminerter.D, p.tire.pD2), other,
                        (other.meminerter.D * 1.05, other.tire.pD2 * 0.97))

    class Compiles(logging.Handler):
        def __init__(self):
            super().__init__(logging.DEBUG)
            self.messages = []

        def emit(self, record):
            message = record.getMessage()
            if "Compiling" in message or "compil" in message.lower():
                self.messages.append(message)

    handler = Compiles()
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    jax.config.update("jax_log_compiles", True)
    try:
        values, status = fp.pulse_ptp(other, kind="fast", t1=T1)
        jax.block_until_ready(values)
    finally:
        jax.config.update("jax_log_compiles", False)
        logger.removeHandler(handler)
    assert fp.pulse_ptp._cache_size() == entries
    assert handler.messages == []
    assert np.all(np.asarray(status) == 0)
    # ... and the new values were used.
    first, _ = fp.pulse_ptp(short_batch, kind="fast", t1=T1)
    assert np.all(np.abs(np.asarray(values) - np.asarray(first)) > 0)
