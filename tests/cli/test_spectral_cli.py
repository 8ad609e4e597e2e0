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


@pytest.mark.slow
def test_spectral_command_writes_lists_and_announces(memjax_cli, tmp_path):
    """`memjax spectral` as a user runs it (slow: about a minute, mostly compilation): its
    closing line lists exactly the files in the folder, each phase is announced, and case 1's
    stationary RMS in table5_exact.json is that of scipy's Lyapunov solve of the same state
    space (an independent solver)."""
    import json

    import numpy as np
    import scipy.linalg as sl

    from memjax.models import shimmy
    from memjax.paper import spectral as shimmy_spectral

    out = tmp_path / "out"
    run = memjax_cli("spectral", "--out", out, timeout=600)
    assert run.returncode == 0, run.stderr
    last = run.stdout.strip().splitlines()[-1]
    assert last.startswith(f"wrote into {out}: ")
    listed = last.split(": ", 1)[1].split(", ")
    assert sorted(listed) == sorted(p.name for p in out.iterdir())
    phases = [line for line in run.stderr.splitlines() if line.startswith("memjax spectral [")]
    assert [line.split("[")[1].split("]")[0] for line in phases] == ["1/3", "2/3", "3/3"]
    assert all(line.endswith(" s)") for line in phases)

    report = json.loads((out / "table5_exact.json").read_text())
    assert report["files"] == listed
    case = shimmy.TABLE5_CASES[1]
    params = shimmy.ShimmyParams.for_load(case["load"], v=case["v"])
    ss = shimmy_spectral.shimmy_road_state_space(params, case["road_class"])
    a, b, c = (np.asarray(m) for m in (ss.A, ss.B, ss.C))
    p = sl.solve_continuous_lyapunov(a, -b @ b.T)
    var = np.diag(c @ p @ c.T)
    got = report["table5"]["1"]["stationary"]
    # (not the shimmy angles: on a straight road in the linear model they are not excited, and
    # their variance is round-off, about 1e-33 rad², of either sign in scipy's solve)
    for k in ("BA", "SWS_L", "DTL_R", "BRAA"):
        i = ss.output_names.index(k)
        np.testing.assert_allclose(got[k], np.sqrt(var[i]), rtol=1e-7, err_msg=k)
