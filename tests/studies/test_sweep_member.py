"""The typed sweep member (memjax.models.SweepMember): run_sweep takes its batched form for the
chunks (also through a functools.partial, with the partial's keywords), writes its units and
status legend into the Dataset, and a store fingerprints it field by field; the shimmy, Figure 4
and fractional members are SweepMembers; bad fields are one ValueError each."""

import functools

import jax.numpy as jnp
import numpy as np
import pytest

from memjax.models import SweepMember
from memjax.studies import Grid, StoreMismatch, run_sweep

CALLS = {"run": 0, "batched": 0}


def _run(member, scale=1.0):
    CALLS["run"] += 1
    return {"y": scale * member["a"] ** 2, "status": jnp.where(member["a"] > 1.5, 5, 0)}


def _batched(members, scale=1.0):
    CALLS["batched"] += 1
    return {"y": scale * members["a"] ** 2, "status": jnp.where(members["a"] > 1.5, 5, 0)}


LEGEND = ("success", "b", "c", "d", "e", "constraint violated: a <= 1.5")
MEMBER = SweepMember(_run, batched=_batched, units={"y": "m^2"}, status_messages=LEGEND)
GRID = Grid(a=[0.5, 1.0, 2.0])


def test_sweep_takes_the_batched_form_and_the_declared_metadata():
    CALLS.update(run=0, batched=0)
    ds = run_sweep(functools.partial(MEMBER, scale=3.0), GRID, chunk_size=3, progress=False)
    assert CALLS == {"run": 0, "batched": 1}  # traced once, through the batched form
    np.testing.assert_array_equal(ds["y"].values, 3.0 * np.array([0.5, 1.0, 2.0]) ** 2)
    assert ds["y"].attrs["units"] == "m^2"
    assert ds["status"].attrs["legend"].endswith("5: constraint violated: a <= 1.5")
    assert ds.attrs["failures"] == ("1 of 3 members failed: 1 constraint violated: a <= 1.5 "
                                    "(status 5)")


def test_store_fingerprints_the_member_fields(tmp_path):
    run_sweep(MEMBER, GRID, chunk_size=3, store=tmp_path / "s", progress=False)
    other = SweepMember(_run, batched=None, units={"y": "m^2"}, status_messages=LEGEND)
    with pytest.raises(StoreMismatch, match="the values bound to the member function"):
        run_sweep(other, GRID, chunk_size=3, store=tmp_path / "s", progress=False)


def test_the_models_members_are_sweep_members():
    from memjax.models import fractional
    from memjax.models.examples import figure4_batch, figure4_member
    from memjax.models.shimmy import shimmy_batch, shimmy_member

    for member, batched in ((shimmy_member, shimmy_batch), (figure4_member, figure4_batch),
                            (fractional.shimmy_fractional_member,
                             fractional.shimmy_fractional_batch)):
        assert isinstance(member, SweepMember) and member.batched is batched
        assert member.status_messages[0] == "success" and member.units["t_final"] == "s"


@pytest.mark.bad_input
@pytest.mark.parametrize("fields, needle", [
    ({"run": 3}, "run must be callable"),
    ({"run": _run, "batched": "fast"}, "batched must be callable or None"),
    ({"run": _run, "units": {"y": 1}}, "units must be a mapping"),
    ({"run": _run, "status_messages": ["success"]}, "status_messages must be a tuple"),
], ids=["run", "batched", "units", "status_messages"])
def test_bad_sweep_member_field_is_one_value_error(fields, needle):
    with pytest.raises(ValueError) as info:
        SweepMember(**fields)
    assert needle in str(info.value) and "\n" not in str(info.value)
