"""On-disk persistence of a sweep: one atomically written ``.npz`` per finished chunk, a
manifest that identifies the sweep, and the final NetCDF file.

Every file is written by :func:`memjax.studies.atomic_write`: after a crash (even
``SIGKILL`` or a power cut) a chunk file either holds the whole chunk or does not exist.

Several processes may share one store (a job array, or the processes of a ``jax.distributed``
run) as long as each chunk has one owner: the manifest is created at most once (a complete
temporary file hard-linked into place, which fails if the manifest exists), and a process
removes only the leftovers of the chunks it writes.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from ._atomic import atomic_write

# mkstemp creates files readable by their owner only; the manifest should get the usual mode.
_UMASK = os.umask(0)
os.umask(_UMASK)

MANIFEST = "manifest.json"
RESULT = "sweep.nc"
FORMAT_VERSION = 1
_INDEX = "__index__"  # the member indices of a chunk, stored with its outputs as a check


def _create_once(path: Path, text: str) -> None:
    """Create `path` holding `text` unless it exists, atomically against concurrent creators:
    the text is written and ``fsync``-ed to a temporary file, then hard-linked to `path`
    (``link`` fails if `path` exists, so a reader sees no file or the whole of one)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            os.fchmod(f.fileno(), 0o666 & ~_UMASK)
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        with contextlib.suppress(FileExistsError):
            os.link(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


class ChunkStore:
    """A directory that holds the finished chunks of one sweep.

    **Arguments:**

    - `directory`: created if missing.
    - `manifest`: a JSON-serialisable dict identifying the sweep (its ``"fingerprint"`` is the
      hash of the spec and the chunk size). A directory whose manifest differs is refused.
    - `shared`: whether other processes write chunks of this sweep to the same directory at
      the same time (a job array, ``jax.distributed``). Then only the leftovers of a chunk
      that this process is about to write are removed (:meth:`clear`), not every leftover.
    """

    def __init__(self, directory, manifest: dict, *, shared: bool = False):
        self.directory = Path(directory)
        self.shared = shared
        self.directory.mkdir(parents=True, exist_ok=True)
        manifest = {"format": FORMAT_VERSION, **manifest}
        path = self.directory / MANIFEST
        if not path.exists():
            _create_once(path, json.dumps(manifest, indent=1))
        found = json.loads(path.read_text())
        if found != manifest:
            raise ValueError(
                f"the store {str(self.directory)!r} holds another sweep (its manifest has "
                f"fingerprint {found.get('fingerprint')!r}, chunk_size "
                f"{found.get('chunk_size')!r}; this sweep has {manifest['fingerprint']!r}, "
                f"{manifest['chunk_size']!r}): use a new directory, or delete it to start "
                "over")
        if not shared:
            # Leftovers of a run killed while writing: never complete, never read.
            for stale in self.directory.glob(".*.tmp"):
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()

    def chunk_path(self, i: int) -> Path:
        return self.directory / f"chunk_{i:06d}.npz"

    def finished(self, n_chunks: int) -> list[int]:
        """Indices of the chunks already on disk."""
        return [i for i in range(n_chunks) if self.chunk_path(i).exists()]

    def clear(self, i: int) -> None:
        """Remove the leftovers of an interrupted write of chunk `i` (call it as its owner)."""
        for stale in self.directory.glob(f".{self.chunk_path(i).name}.*.tmp"):
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()

    def load(self, i: int, index: np.ndarray) -> dict[str, np.ndarray]:
        with np.load(self.chunk_path(i)) as data:
            arrays = {name: data[name] for name in data.files}
        found = arrays.pop(_INDEX)
        if not np.array_equal(found, index):
            raise ValueError(f"{self.chunk_path(i)} holds members {found.tolist()}, expected "
                             f"{index.tolist()}: the store is inconsistent, delete it")
        return arrays

    def save(self, i: int, index: np.ndarray, outputs: dict[str, np.ndarray]) -> None:
        if _INDEX in outputs:
            raise ValueError(f"{_INDEX!r} is reserved")

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, **{_INDEX: index}, **outputs)

        atomic_write(self.chunk_path(i), write)

    def save_dataset(self, dataset) -> Path:
        """Write the assembled Dataset atomically to ``sweep.nc`` (NetCDF, engine h5netcdf)."""
        path = self.directory / RESULT
        atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="h5netcdf"))
        return path
