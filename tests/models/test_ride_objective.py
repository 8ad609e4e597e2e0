"""memjax.models.shimmy.ride_objective (the sizing objective over operating conditions) and the
single-run form of shimmy_member, against separate runs of shimmy_member."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax.elements import FluidMemInerter
from memjax.models.shimmy import ride_objective, road_class_gq, shimmy_member

DURATION = 0.2
SPEEDS = np.array([10.0, 25.0])
SEEDS = np.array([0, 1])
WEIGHTS = np.array([0.3, 0.7])
DEVICE = FluidMemInerter(D=0.055)


def test_objective_is_the_weighted_sum_of_separate_runs():
    objective = ride_objective({"load": 0.5, "speed": SPEEDS, "road_class": "B", "seed": SEEDS},
                               WEIGHTS, duration=DURATION)
    j, peak = jax.jit(objective)(DEVICE)
    geometry = {name: getattr(DEVICE, name) for name in FluidMemInerter.GEOMETRY}
    runs = [shimmy_member({"load": 0.5, "speed": v, "gq": road_class_gq("B"), "seed": s,
                           **geometry}, duration=DURATION) for v, s in zip(SPEEDS, SEEDS)]
    assert all(int(r["status"]) == 0 for r in runs)
    np.testing.assert_allclose(j, sum(w * float(r["BA"]) for w, r in zip(WEIGHTS, runs)),
                               rtol=1e-12)
    # The largest |stroke| of all runs: both ends of the domain count.
    np.testing.assert_allclose(
        peak, max(max(float(r["peak_stroke"]), -float(r["lowest_stroke"])) for r in runs),
        rtol=1e-12)
    assert float(j) > 0 and 0 < float(peak) < float(DEVICE.max_stroke)


def test_objective_of_a_stopped_design_is_inf():
    # A stroke limit far below the strokes the runs reach: every run stops.
    objective = ride_objective({"speed": SPEEDS, "seed": SEEDS}, duration=DURATION,
                               stroke_limit=1e-3)
    j, _ = objective(DEVICE)
    assert float(j) == np.inf


def test_member_defaults_and_letters():
    """A member given as a road-class letter, or with every parameter defaulted, is one run of
    the defaults (class B, seed 0, the base parameters)."""
    base = shimmy_member({"road_class": 1, "seed": 0}, duration=DURATION)
    for member in ({"road_class": "B"}, {}):
        out = shimmy_member(member, duration=DURATION)
        for name, value in base.items():
            np.testing.assert_array_equal(out[name], value, err_msg=f"{member} {name}")


@pytest.mark.parametrize("conditions, weights, message", [
    ({"speed": SPEEDS, "D": 0.05}, None, "may not set the geometry ['D']"),
    ({"speed": SPEEDS, "sped": 1.0}, None, "unknown conditions ['sped']"),
    ({"speed": SPEEDS, "seed": np.arange(3)}, None, "one length N"),
    ({"speed": SPEEDS}, np.ones(3), "weights must have shape (2,)"),
])
def test_bad_conditions(conditions, weights, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ride_objective(conditions, weights)


def test_member_rejects_arrays():
    with pytest.raises(ValueError, match="shimmy_batch"):
        shimmy_member({"speed": jnp.array([10.0, 20.0])}, duration=DURATION)
