"""Every argument of ``memjax reproduce``, ``calibrate``, ``stability`` and ``demo`` is checked
before anything is computed or created.

Each case runs the real entry point (``python -m memjax.cli``) in an empty folder with JAX's
compile log switched on: the mistake must give exit code 2 and exactly one line on stderr
naming the option and the allowed range (so no program was compiled before the check, and no
traceback), and the folder must still be empty afterwards (no output folder made).
"""

import pytest

CASES = {
    "reproduce_unknown_option": (("reproduce", "--bogus"),
                                 "unrecognized arguments: --bogus"),
    "reproduce_unknown_option_after_out": (("reproduce", "--out", "r", "--no-progress", "--bogus"),
                                           "unrecognized arguments: --bogus"),
    "reproduce_out_is_a_file": (("reproduce", "--out", "FILE"),
                                "argument --out: 'FILE' exists and is not a folder"),
    "reproduce_out_not_writable": (("reproduce", "--out", "/proc/memjax-out/x"),
                                   "argument --out: cannot write to folder"),
    "calibrate_steps_zero": (("calibrate", "--out", "c", "--steps", "0"),
                             "argument --steps: must be an integer in 1..10000 (got 0)"),
    "calibrate_steps_too_many": (("calibrate", "--steps", "100000"),
                                 "argument --steps: must be an integer in 1..10000 "
                                 "(got 100000)"),
    "calibrate_steps_not_a_number": (("calibrate", "--steps", "many"),
                                     "argument --steps: must be an integer in 1..10000 "
                                     "(got 'many')"),
    "calibrate_unknown_option": (("calibrate", "--out", "c", "--bogus"),
                                 "unrecognized arguments: --bogus"),
    "stability_negative_speed": (("stability", "--v-min", "-1"),
                                 "argument --v-min: must be a number in (0, 150] m/s (got -1)"),
    "stability_speed_above_range": (("stability", "--out", "s", "--v-max", "500"),
                                    "argument --v-max: must be a number in (0, 150] m/s "
                                    "(got 500)"),
    "stability_speed_nan": (("stability", "--v-max", "nan"),
                            "argument --v-max: must be a number in (0, 150] m/s (got nan)"),
    "stability_speeds_reversed": (("stability", "--v-min", "50", "--v-max", "10"),
                                  "--v-min must be below --v-max (got 50 and 10 m/s)"),
    "stability_one_speed": (("stability", "--n-speeds", "1"),
                            "argument --n-speeds: must be an integer in 2..512 (got 1)"),
    "stability_too_many_values": (("stability", "--n-values", "100000"),
                                  "argument --n-values: must be an integer in 2..512 "
                                  "(got 100000)"),
    "demo_out_is_a_file": (("demo", "--out", "FILE"),
                           "argument --out: 'FILE' exists and is not a folder"),
    "demo_unknown_option": (("demo", "--out", "d", "--bogus"),
                            "unrecognized arguments: --bogus"),
}


@pytest.mark.bad_input
@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_argument_is_one_line_exit_2_and_creates_nothing(case, memjax_cli, tmp_path):
    argv, needle = CASES[case]
    (tmp_path / "FILE").write_text("not a folder")
    before = sorted(p.name for p in tmp_path.iterdir())
    out = memjax_cli(*argv, cwd=tmp_path, JAX_LOG_COMPILES="1")
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"memjax {argv[0]}: error: ") or lines[0].startswith(
        "memjax: error: "), lines[0]
    assert needle in lines[0]
    assert out.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == before
