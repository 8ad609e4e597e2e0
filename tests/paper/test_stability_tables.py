"""The modal table and the stability summary as text, on hand-made inputs (no model run)."""

import csv
import io

import jax.numpy as jnp
import numpy as np
import pytest

from memjax.cli._stability import stability_sentence, wrote_line
from memjax.paper.stability._damped import case_label
from memjax.studies import stability


def _modes():
    """Two coordinates: a damped pair λ = −0.5 ± 2π·3i (3 Hz) and a real decay λ = −40 /s,
    with λ = −40 living on coordinate "b" only."""
    lam = jnp.array([-0.5 - 2j * np.pi * 3, -0.5 + 2j * np.pi * 3, -40.0 + 0j])
    nat = jnp.abs(lam) / (2 * np.pi)
    shapes = jnp.array([[1.0, 1.0, 0.0], [0.1, 0.1, 1.0]], complex)
    shares = jnp.array([[0.99, 0.99, 0.0], [0.01, 0.01, 1.0]])
    return stability.Modes(eigenvalues=lam, natural_frequency=nat,
                    damped_frequency=jnp.abs(lam.imag) / (2 * np.pi),
                    damping_ratio=-lam.real / jnp.abs(lam), shapes=shapes, shares=shares)


def test_real_mode_has_no_natural_frequency():
    rows = stability.mode_table(_modes(), ("a", "b"))
    osc, real = rows
    assert osc["kind"] == "oscillatory" and real["kind"] == "real"
    # |λ|/2π of the pair, by hand: √(0.25 + 36π²)/2π
    np.testing.assert_allclose(osc["natural_frequency_hz"],
                               np.sqrt(0.25 + 36 * np.pi**2) / (2 * np.pi), rtol=1e-12)
    assert real["natural_frequency_hz"] is None and real["eigenvalue_real"] == -40.0
    md = stability.table_markdown(rows).splitlines()
    real_line = next(line for line in md if line.startswith("| b "))
    assert real_line.split(" | ")[1] == "—"
    assert stability.table_markdown(rows).rstrip().endswith(
        "so the mode has no natural frequency; its rate is eigenvalue_real [1/s].")
    table = list(csv.DictReader(io.StringIO(stability.table_csv(rows))))
    assert table[1]["natural_frequency_hz"] == "" and float(table[0]["natural_frequency_hz"]) > 3


def test_table_without_real_modes_has_no_note():
    rows = stability.mode_table(_modes(), ("a", "b"))[:1]
    assert "—" not in stability.table_markdown(rows)


def test_stability_sentence():
    assert stability_sentence("none", 600.0, [], True, 2.0, 80.0) == (
        "no load (m_b = 600 kg): straight running stable at every speed of 2-80 m/s "
        "(no critical speed)")
    assert stability_sentence("full", 960.0, [], False, 2.0, 80.0).startswith(
        "full load (m_b = 960 kg): straight running unstable at every speed")
    crossings = [{"kind": "loss", "speed": 13.96931}, {"kind": "regain", "speed": 68.4}]
    assert stability_sentence("half", 780.0, crossings, True, 2.0, 80.0) == (
        "half load (m_b = 780 kg): straight running stable at 2 m/s, unstable from 13.97 m/s, "
        "stable again from 68.40 m/s (speeds 2-80 m/s searched)")
    # unstable from the lowest speed on: the first regain is not "again"
    assert "unstable at 5 m/s, stable from 30.00 m/s" in stability_sentence(
        "full", 960.0, [{"kind": "regain", "speed": 30.0}], False, 5.0, 50.0)


def test_wrote_line_lists_every_file():
    files = ["modal_table.csv", "limit_cycle.png", "stability.json"]
    assert wrote_line("out", files) == (
        "wrote into out: modal_table.csv, limit_cycle.png, stability.json")


def test_case_label_is_words():
    assert case_label(1) == "class A, 30 m/s, no load"
    assert case_label("3h") == "class B, 30 m/s, half load"


def test_phases_count_and_time_each_phase():
    import io as _io
    import re

    from memjax.studies._progress import Phases

    stream = _io.StringIO()
    phases = Phases("job", 2, True, stream)
    with phases("first"):
        pass
    with phases("second"):
        pass
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2
    assert re.fullmatch(r"job \[1/2\] first \.\.\. \d+\.\d s \(total \d+\.\d s\)", lines[0])
    assert lines[1].startswith("job [2/2] second ... ")
    failing = _io.StringIO()
    with pytest.raises(RuntimeError):
        with Phases("job", 1, True, failing)("broken"):
            raise RuntimeError("x")
    assert re.fullmatch(r"job \[1/1\] broken \.\.\. failed after \d+\.\d s\n", failing.getvalue())
    quiet = _io.StringIO()
    with Phases("job", 1, False, quiet)("only"):
        pass
    assert quiet.getvalue() == ""
