import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def memjax_cli(tmp_path_factory):
    """Run ``python -m memjax.cli ARGS`` (the command's real entry point) in a subprocess with
    this checkout on PYTHONPATH and its compilation cache in a temporary folder (never the
    user's ~/.cache)."""
    cache = tmp_path_factory.mktemp("cache")

    def run(*args, cwd=None, timeout=300, **env):
        path = os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        # As a user runs it: memjax's own CPU layout, not the test session's single device.
        environ = {k: v for k, v in os.environ.items()
                   if k not in ("MEMJAX_CPU_LAYOUT", "XLA_FLAGS")}
        environ.update(PYTHONPATH=path, MEMJAX_CACHE_DIR=str(cache), **env)
        return subprocess.run([sys.executable, "-m", "memjax.cli", *map(str, args)],
                              capture_output=True, text=True, timeout=timeout, cwd=cwd,
                              env=environ)

    run.cache = cache
    return run
