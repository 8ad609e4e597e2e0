"""Every Python block of README.md runs as shipped (the quick start in the default tier, the
sweep, which simulates 144 ten-second random-road runs, in the slow tier)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
SLOW = ("run_sweep",)


def _params():
    for i, code in enumerate(BLOCKS):
        marks = [pytest.mark.slow] if any(word in code for word in SLOW) else []
        yield pytest.param(code, id=f"block{i}", marks=marks)


def test_readme_has_python_blocks():
    assert len(BLOCKS) >= 2


@pytest.mark.parametrize("code", list(_params()))
def test_readme_block_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # blocks may write files (a sweep store, a NetCDF file)
    namespace = {"__name__": "__readme__"}
    exec(compile(code, str(README), "exec"), namespace)
    # What each block claims to produce: a successful run, or a labelled sweep on disk.
    if "sol" in namespace:
        assert int(namespace["sol"].status) == 0
    if "ds" in namespace:
        ds = namespace["ds"]
        assert dict(ds.sizes) == {"load": 3, "speed": 3, "gq": 2, "seed": 8}
        assert (tmp_path / "sweep.nc").exists()
        # The failure line the README quotes is the one this run prints.
        quoted = re.search(r"<!-- failures:.*?-->\s*`(.*?)`", README.read_text(encoding="utf-8"),
                           re.S).group(1)
        assert " ".join(quoted.split()) == " ".join(str(ds.attrs["failures"]).split())
