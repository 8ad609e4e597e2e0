"""On-disk persistence of a sweep: one atomically written ``.npz`` per finished chunk, a
manifest that identifies the sweep, and the final NetCDF file.

Every file is written by :func:`memjax.studies._atomic.atomic_write`: after a crash (even
``SIGKILL`` or a power cut) a chunk file either holds the whole chunk or does not exist.
"""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import numpy as np

from ._atomic import atomic_write

MANIFEST = "manifest.json"
RESULT = "sweep.nc"
FORMAT_VERSION = 1
_INDEX = "__index__"  # the member indices of a chunk, stored with its outputs as a check
class ChunkStore:
    """A directory that holds the finished chunks of one sweep.

    **Arguments:**

    - `directory`: created if missing.
    - `manifest`: a JSON-serialisable dict identifying the sweep (its ``"fingerprint"`` is the
      hash of the spec and the chunk size). A directory whose manifest differs is refused.
    - `writer`: whether this process writes (in a multi-host run only process 0 does).
    """

    def __init__(self, directory, manifest: dict, *, writer: bool = True):
        self.directory = Path(directory)
        self.writer = writer
        self.directory.mkdir(parents=True, exist_ok=True)
        manifest = {"format": FORMAT_VERSION, **manifest}
        path = self.directory / MANIFEST
        if path.exists():
            found = json.loads(path.read_text())
            if found != manifest:
                raise ValueError(
                    f"the store {str(self.directory)!r} holds another sweep (its manifest has "
                    f"fingerprint {found.get('fingerprint')!r}, chunk_size "
                    f"{found.get('chunk_size')!r}; this sweep has {manifest['fingerprint']!r}, "
                    f"{manifest['chunk_size']!r}): use a new directory, or delete it to start "
                    "over")
        elif writer:
            atomic_write(path, lambda tmp: Path(tmp).write_text(json.dumps(manifest, indent=1)))
        if writer:
            # Leftovers of a run killed while writing: never complete, never read.
            for stale in self.directory.glob(".*.tmp"):
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()

    def chunk_path(self, i: int) -> Path:
        return self.directory / f"chunk_{i:06d}.npz"

    def finished(self, n_chunks: int) -> list[int]:
        """Indices of the chunks already on disk."""
        return [i for i in range(n_chunks) if self.chunk_path(i).exists()]

    def load(self, i: int, index: np.ndarray) -> dict[str, np.ndarray]:
        with np.load(self.chunk_path(i)) as data:
            arrays = {name: data[name] for name in data.files}
        found = arrays.pop(_INDEX)
        if not np.array_equal(found, index):
            raise ValueError(f"{self.chunk_path(i)} holds members {found.tolist()}, expected "
                             f"{index.tolist()}: the store is inconsistent, delete it")
        return arrays

    def save(self, i: int, index: np.ndarray, outputs: dict[str, np.ndarray]) -> None:
        if not self.writer:
            return
        if _INDEX in outputs:
            raise ValueError(f"{_INDEX!r} is reserved")

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, **{_INDEX: index}, **outputs)

        atomic_write(self.chunk_path(i), write)

    def save_dataset(self, dataset) -> Path:
        path = self.directory / RESULT
        if self.writer:
            atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="h5netcdf"))
        return path
