"""The command line through its real entry point: bad input gives one line, exit code 2, no
traceback, before anything is computed."""

import shutil
import subprocess
import sys

import pytest

import memjax


def run(*args, cwd=None):
    exe = shutil.which("memjax")
    cmd = [exe, *args] if exe else [sys.executable, "-m", "memjax.cli", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd)


def test_version():
    out = run("--version")
    assert out.returncode == 0
    assert out.stdout.strip() == f"memjax {memjax.__version__}"


@pytest.mark.parametrize("args, needle", [
    (("calibrate", "--steps", "-5"), "--steps: must be an integer in 1..10000 (got -5)"),
    (("calibrate", "--steps", "many"), "--steps: must be an integer in 1..10000 (got 'many')"),
    (("reproduce", "--out", "FILE"), "exists and is not a folder"),
    (("reproduce", "--out", "/proc/memjax-out"), "cannot write to folder"),
    (("reproduce", "--bogus"), "unrecognized arguments: --bogus"),
])
def test_bad_input_is_one_line_and_exit_2(args, needle, tmp_path):
    (tmp_path / "FILE").write_text("not a folder")
    out = run(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    assert needle in out.stderr
    # argparse prints the usage line and one error line; nothing else
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) <= 3, out.stderr
    assert lines[-1].startswith("memjax")


def test_help_has_no_restructuredtext_markup():
    out = run("--help")
    assert out.returncode == 0
    assert "``" not in out.stdout and ":func:" not in out.stdout


def test_nested_output_folder_is_checked_then_created(tmp_path):
    from memjax.cli._args import make_folder, planned_folder

    path = planned_folder(str(tmp_path / "a" / "b" / "c"))
    assert not (tmp_path / "a").exists()  # checked without creating anything
    assert make_folder(path).is_dir()
