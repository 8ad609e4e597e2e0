"""Atomic output files: one home for how every study writes its results.

A file is written to a temporary file in the same directory, flushed and ``fsync``-ed, then
renamed over its final name with ``os.replace`` (atomic on POSIX), and the directory is
``fsync``-ed: after a crash (even ``SIGKILL`` or a power cut) the file either holds the whole
result or does not exist, and a file that existed before keeps its old content.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

# mkstemp creates files readable by their owner only; results should get the usual mode.
_UMASK = os.umask(0)
os.umask(_UMASK)


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable[[str], None]) -> None:
    """Call ``write(tmp_path)`` on a temporary path next to `path`, then move it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)
        write(tmp)
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def write_text(path: Path, text: str) -> Path:
    """Write a text file atomically (UTF-8)."""

    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)

    atomic_write(Path(path), write)
    return Path(path)


def save_figure(fig, path: Path, **savefig_kwargs) -> Path:
    """Write a Matplotlib figure as PNG atomically (`savefig_kwargs` to ``fig.savefig``, e.g.
    ``dpi``)."""
    atomic_write(Path(path), lambda tmp: fig.savefig(tmp, format="png", **savefig_kwargs))
    return Path(path)


def write_json(path: Path, data) -> Path:
    """Write JSON atomically (NaN/inf as ``null``; NumPy and JAX arrays as lists)."""
    return write_text(path, json.dumps(_jsonable(data), indent=2, ensure_ascii=False) + "\n")


def _jsonable(x):
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if hasattr(x, "__array__") and not isinstance(x, (str, bytes)):  # a JAX array
        return _jsonable(np.asarray(x).tolist())
    return x
