"""The physical inputs of the shimmy model have documented ranges: a value outside gives one
``ValueError`` naming the field, the range and its unit, when the parameters are built."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax.models.shimmy import ShimmyParams
from memjax.models.shimmy._params import RANGES

BAD = {
    "speed_far_above_any_vehicle": (dict(v=1e12), r"v must be in \(0, 150\] m/s"),
    "speed_just_above_range": (dict(v=150.5), r"v must be in \(0, 150\] m/s"),
    "sprung_mass_too_small": (dict(m_b=5.0), r"m_b must be in \[100, 3000\] kg"),
    "sprung_mass_in_grams": (dict(m_b=600e3), r"m_b must be in \[100, 3000\] kg"),
    "caster_in_degrees": (dict(gamma=3.4), r"gamma must be in \[-0.5, 0.5\] rad"),
    "wheelbase_in_mm": (dict(a=1220.0), r"a must be in \(0, 10\] m"),
    "kingpin_offset_in_mm": (dict(l_d=-200.0), r"l_d must be in \[-10, 10\] m"),
    "initial_steer_angle_in_degrees": (dict(theta1_0=11.5), r"theta1_0 must be in "
                                       r"\[-0.5, 0.5\] rad"),
    "pulse_higher_than_a_wheel": (dict(pulse_amplitude=2.0), r"pulse_amplitude must be in "
                                  r"\(0, 0.5\] m"),
    "random_run_of_thirty_years": (dict(random_duration=1e9), r"random_duration must be in "
                                   r"\(0, 600\] s"),
    "relaxation_length_in_mm": (dict(sigma=650.0), r"sigma must be in \(0, 10\] m"),
}


@pytest.mark.bad_input
@pytest.mark.parametrize("case", sorted(BAD))
def test_input_outside_its_range_is_refused(case):
    kwargs, match = BAD[case]
    with pytest.raises(ValueError, match=r"ShimmyParams: " + match):
        ShimmyParams(**kwargs)


def test_every_range_is_stated_in_the_docstring():
    """The class docstring's "Ranges" section states each bound that is checked."""
    doc = re.sub(r"\s+", " ", ShimmyParams.__doc__.split("**Ranges**")[1])
    for name, (low, high, unit, low_open, _) in RANGES.items():
        left = "(" if low_open else "["
        stated = f"{left}{low:g}, {high:g}] {unit}".replace("-", "−")
        assert f"`{name}`" in doc and stated in doc, (name, stated)


def test_the_paper_cases_are_inside_the_ranges():
    """Table 4/5's loads and speeds, and the limits of each range, are accepted."""
    for load in ("none", "half", "full"):
        for v in (10.0, 20.0, 30.0):
            ShimmyParams.for_load(load, v=v)
    ShimmyParams(v=150.0, m_b=100.0, gamma=-0.5, theta1_0=0.5, random_duration=600.0)


def test_ranges_are_not_checked_on_traced_values():
    """Inside jax.vmap the values cannot be inspected (they were checked where they were
    built): a batch of speeds builds and maps through."""
    speeds = jnp.array([10.0, 20.0])
    out = jax.vmap(lambda v: ShimmyParams(v=v).v * 2)(speeds)
    np.testing.assert_allclose(out, 2 * speeds)
