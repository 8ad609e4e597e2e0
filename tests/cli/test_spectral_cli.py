"""``memjax spectral``: bad input is one line and exit code 2, before anything is computed or
created."""

import pytest


@pytest.mark.bad_input
@pytest.mark.parametrize("args, needle", [
    (("--speed", "-3"), "error: argument --speed: must be a number in (0, 150] m/s (got -3)"),
    (("--load", "heavy"), "--load must be one of none, half, full (got 'heavy')"),
    (("--road-class", "Z"), "--road-class must be one of A, B, C, D, E, F, G, H (got 'Z')"),
    (("--c-p", "-1"), "--c-p must be finite and >= 0 N·s/m (got -1.0)"),
    (("--monte-carlo", "100"), "error: argument --monte-carlo: must be an integer in 0..64 "
                                "(got 100)"),
])
def test_spectral_bad_input(memjax_cli, tmp_path, args, needle):
    out = memjax_cli("spectral", "--out", tmp_path / "out", *args)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert lines == [f"memjax spectral: {needle}"], out.stderr
    assert not (tmp_path / "out").exists()  # the output folder is made only after the checks
