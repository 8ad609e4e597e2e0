"""Every notebook in notebooks/ executes without error (slow tier: a kernel and its compiles)."""

from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))
#: Notebooks that cannot be executed here, with the reason (each one a known defect, open).
KNOWN_HANGS = {
    "random_vibration.ipynb": "hangs on the 2-core CPU machine of 2026-12-24 in 5 of 6 runs "
    "(every thread idle, the main thread in equinox.filter_jit's block_until_ready); its "
    "first computation ran in 25 s as a script with EQX_ON_ERROR=nan or plain jax.jit but "
    "still hung in the kernel; executed by hand on 2026-12-24 19:10, outputs committed; "
    "docs/random_vibration.md",
}


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, monkeypatch):
    # The kernel runs as a user's would, with memjax's default CPU layout, not the one device
    # that tests/conftest.py sets for the test session.
    monkeypatch.delenv("MEMJAX_CPU_LAYOUT", raising=False)
    if path.name in KNOWN_HANGS:
        pytest.skip(KNOWN_HANGS[path.name])
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
