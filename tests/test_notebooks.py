"""Every notebook in notebooks/ executes without error (slow tier: a kernel and its compiles)."""

from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parent.parent / "notebooks").glob("*.ipynb"))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, monkeypatch):
    # The kernel runs as a user's would: with memjax's default CPU layout, not the one device
    # that tests/conftest.py sets for the test session, and with the XLA_FLAGS that its own
    # `import memjax` sets (not those this process inherited from its import).
    monkeypatch.delenv("MEMJAX_CPU_LAYOUT", raising=False)
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    nb = nbformat.read(path, as_version=4)
    nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}}).execute()
