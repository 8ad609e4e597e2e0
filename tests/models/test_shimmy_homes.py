"""Concepts of the shimmy model that live in one place: the indicators' units, the speed, load
and trail setters of ShimmyParams, and the paper's error ranges computed from its tables."""

import jax
import jax.numpy as jnp
import numpy as np

from memjax.models import shimmy


def test_printed_error_range_of_hand_made_tables():
    table = {1: {"BA": (1.0, 1.1, 0.1), "SWS_L": (2.0, 2.6, 0.3)},
             2: {"BA": (1.0, 0.95, 0.05), "SWS_L": (2.0, 2.2, 0.1)}}
    assert shimmy.printed_error_range(table) == [0.05, 0.3]


def test_printed_error_ranges_against_the_text():
    # Section 6.3's text: "errors ranging from 6.07 % to 24.54 %" (Table 4) and "from 5.17 %
    # to 17.23 %" (Table 5); Table 5 prints 5.16 % (DTL_L, case 1) as its smallest error.
    assert shimmy.printed_error_range(shimmy.TABLE4) == [0.0607, 0.2454]
    assert shimmy.printed_error_range(shimmy.TABLE5) == [0.0516, 0.1723]
    assert shimmy.TABLE5[1]["DTL_L"][2] == 0.0516


def test_units_have_one_home():
    from memjax.cli._sweep import output_units
    from memjax.paper.reproduction._cases import UNITS

    assert tuple(shimmy.INDICATOR_UNITS) == shimmy.INDICATORS
    assert UNITS["BA"] == "m/s²" and UNITS["BRAA"] == "rad/s²" and UNITS["DTL_L"] == "kN"
    member = shimmy.shimmy_member.units
    assert all(member[k] == u for k, u in shimmy.INDICATOR_UNITS.items())
    assert all(output_units()[k] == u for k, u in member.items())


def test_setters_are_methods_of_the_parameters():
    from memjax.paper import stability as st

    p = shimmy.ShimmyParams()
    q = p.with_speed(23.5).with_load(800.0).with_trail(0.05)
    assert (float(q.v), float(q.m_b), float(q.e)) == (23.5, 800.0, 0.05)
    assert q.v.dtype == jnp.float64 and float(p.v) != 23.5  # a copy; p is unchanged
    # the setters have one home: the study packages do not define their own
    for name in ("with_speed", "with_load", "with_trail"):
        assert not hasattr(st, name), name
    # a batch of speeds under vmap, as limit_cycle_amplitudes builds it
    batch = jax.vmap(p.with_speed)(jnp.array([10.0, 20.0]))
    np.testing.assert_array_equal(batch.v, [10.0, 20.0])
