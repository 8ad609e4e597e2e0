"""On-disk persistence of a sweep: one atomically written ``.npz`` per finished chunk, a
manifest that says what produced the chunks, and the final NetCDF file.

**What a store holds.** The manifest records the identity of the sweep (built by
:func:`memjax.studies.run_sweep`): a description of the member function and what is bound to
it, the members, the chunk size, the caller's metadata (the scenario of ``memjax sweep``), the
numerical settings and the package versions, and their hash, the ``fingerprint``. A store
whose fingerprint differs is refused before anything is computed, naming what differs; with
``overwrite=True`` its chunks are discarded instead.

**Every chunk checked.** Each chunk file holds a SHA-256 of its arrays (names, dtypes, shapes,
bytes), of its chunk number and of the store's fingerprint. :meth:`ChunkStore.load` verifies
it and raises :class:`DamagedChunk` on any mismatch or unreadable file; the sweep then
removes the file and computes the chunk again. A damaged chunk is never returned.

**Crashes.** Every file is written by :func:`memjax.studies.internal.atomic_write`: after a
crash (even ``SIGKILL`` or a power cut, or a full disk) a chunk file either holds the whole
chunk or does not exist.

**Writers.** A store opened by one writer (``shared=False``) holds an exclusive lock
(``flock`` on ``.lock``) until :meth:`ChunkStore.close`: a second writer is refused instead of
mixing its chunks or removing the first one's temporary files. Several processes may share one
store (``shared=True``: a job array, or the processes of a ``jax.distributed`` run) as long
as each chunk has one owner: they hold shared locks, the manifest is created at most once (a
complete temporary file hard-linked into place, which fails if the manifest exists), and a
process removes only the leftovers of the chunks it writes.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import hashlib
import json
import os
import tempfile
import warnings
from pathlib import Path

import numpy as np

from ._atomic import atomic_write

# mkstemp creates files readable by their owner only; the manifest should get the usual mode.
_UMASK = os.umask(0)
os.umask(_UMASK)

MANIFEST = "manifest.json"
RESULT = "sweep.nc"
LOCK = ".lock"
FORMAT_VERSION = 2
_INDEX = "__index__"  # the member indices of a chunk, stored with its outputs as a check
_CHECKSUM = "__sha256__"  # the chunk's checksum (see ChunkStore.load)
#: The parts of a sweep's identity, as a message names them when they differ.
PARTS = {"member": "the member function (fn and what is bound to it)",
         "members": "the members (grid or cases)", "chunk_size": "the chunk size",
         "metadata": "the caller's metadata", "numerics": "the numerical settings",
         "versions": "the package versions"}


class StoreMismatch(ValueError):
    """The store holds the chunks of another sweep."""


class StoreBusy(ValueError):
    """Another writer holds the store."""


class DamagedChunk(ValueError):
    """A chunk file that cannot be read or whose checksum does not match."""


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


def _short(value, limit: int = 60) -> str:
    text = json.dumps(value, sort_keys=True) if not isinstance(value, str) else value
    return text if len(text) <= limit else text[: limit - 3] + "..."


def differences(found: dict, manifest: dict) -> list[str]:
    """What differs between a stored manifest and this sweep's, in words."""
    if found.get("format") != manifest.get("format"):
        return [f"the store format (stored {found.get('format')!r}, now "
                f"{manifest.get('format')!r}: a store of an earlier memjax does not record "
                "what produced its chunks)"]
    old, new = found.get("identity", {}), manifest.get("identity", {})
    out = []
    for part in sorted(set(old) | set(new), key=lambda p: list(PARTS).index(p)
                       if p in PARTS else len(PARTS)):
        a, b = old.get(part), new.get(part)
        if a == b:
            continue
        if part in ("metadata", "versions") and isinstance(a, dict) and isinstance(b, dict):
            for key in sorted(set(a) | set(b)):
                if a.get(key) != b.get(key):
                    what = "scenario key" if part == "metadata" else "version of"
                    out.append(f"{what} {key} (stored {_short(a.get(key))}, now "
                               f"{_short(b.get(key))})")
        elif part == "member" and isinstance(a, dict) and isinstance(b, dict):
            if a.get("name") != b.get("name"):
                out.append(f"the member function (stored {a.get('name')}, now {b.get('name')})")
            else:
                out.append(f"the values bound to the member function {b.get('name')} (its "
                           "partial arguments, closure values, fields or code)")
        elif part in ("chunk_size", "numerics"):
            out.append(f"{PARTS[part]} (stored {_short(a)}, now {_short(b)})")
        else:
            out.append(PARTS.get(part, part))
    return out or ["the fingerprint"]


def _checksum(fingerprint: str, i: int, arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256(f"{fingerprint}\0{i}\0".encode())
    for name in sorted(arrays):
        value = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{value.dtype.str}\0{value.shape}\0".encode())
        h.update(value.tobytes())
    return h.hexdigest()


class ChunkStore:
    """A directory that holds the finished chunks of one sweep (module docs).

    **Arguments:**

    - `directory`: created if missing; must not be a folder of other files.
    - `manifest`: a JSON-serialisable dict with the sweep's ``"fingerprint"`` (a string) and
      ``"identity"`` (the description it hashes, compared part by part to say what differs).
    - `shared`: whether other processes write chunks of this sweep to the same directory at
      the same time (a job array, ``jax.distributed``). Then only the leftovers of a chunk
      that this process is about to write are removed (:meth:`clear`), not every leftover.
    - `overwrite`: discard the chunks of another sweep (a store whose manifest differs)
      instead of refusing it; only for a single writer (``shared=False``).
    """

    #: File names in the store's folder: the manifest and the lock.
    MANIFEST = MANIFEST
    LOCK = LOCK

    def __init__(self, directory, manifest: dict, *, shared: bool = False,
                 overwrite: bool = False):
        if not (isinstance(manifest, dict) and isinstance(manifest.get("fingerprint"), str)):
            raise ValueError("manifest must be a dict with a 'fingerprint' string")
        if overwrite and shared:
            raise ValueError("overwrite=True discards the store's chunks: it needs the only "
                             "writer (not a shard of a job array or a jax.distributed process)")
        self.directory = Path(directory)
        self.shared = shared
        self._lock_fd = None
        if self.directory.exists() and not self.directory.is_dir():
            raise ValueError(f"store: {str(self.directory)!r} exists and is not a folder")
        if self.directory.is_dir() and not (self.directory / MANIFEST).exists():
            # (A manifest that another process created meanwhile makes it a store after all.)
            others = [p.name for p in self.directory.iterdir() if p.name not in (LOCK, MANIFEST)
                      and not (p.name.startswith(".") and p.name.endswith(".tmp"))]
            if others:
                raise ValueError(
                    f"store: {str(self.directory)!r} is a folder of other files (e.g. "
                    f"{sorted(others)[0]!r}), not a sweep store: give a new or empty folder")
        self.directory.mkdir(parents=True, exist_ok=True)
        self._lock()
        try:
            self._open(manifest, overwrite)
        except BaseException:
            self.close()
            raise

    def _lock(self) -> None:
        fd = os.open(self.directory / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(fd, (fcntl.LOCK_SH if self.shared else fcntl.LOCK_EX) | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise StoreBusy(
                    f"the store {str(self.directory)!r} is being written by another run (a "
                    "second writer would mix its chunks with the first one's): wait for it "
                    "to end, or split a sweep between jobs with shard=") from None
            raise
        self._lock_fd = fd

    def _open(self, manifest: dict, overwrite: bool) -> None:
        manifest = {"format": FORMAT_VERSION, **manifest}
        self.fingerprint = manifest["fingerprint"]
        path = self.directory / MANIFEST
        if not path.exists():
            _create_once(path, json.dumps(manifest, indent=1))
        try:
            found = json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError):
            found = {"format": None}
        if found.get("fingerprint") != self.fingerprint or found.get("format") != \
                FORMAT_VERSION:
            if not overwrite:
                raise StoreMismatch(
                    f"the store {str(self.directory)!r} holds another sweep (what differs: "
                    f"{'; '.join(differences(found, manifest))}): use a new store, or "
                    "overwrite it (run_sweep(..., overwrite=True), memjax sweep --overwrite)")
            self._discard()
            # The chunks go first: killed in between, the store is the old sweep, incomplete.
            atomic_write(path, lambda tmp: Path(tmp).write_text(
                json.dumps(manifest, indent=1), encoding="utf-8"))
        if not self.shared:
            # Leftovers of a run killed while writing: never complete, never read.
            for stale in self.directory.glob(".*.tmp"):
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()

    def _discard(self) -> None:
        for old in [*self.directory.glob("chunk_*.npz"), self.directory / RESULT,
                    *self.directory.glob(".*.tmp")]:
            with contextlib.suppress(FileNotFoundError):
                old.unlink()

    def close(self) -> None:
        """Release the store's lock (also when the process ends, however it ends)."""
        if getattr(self, "_lock_fd", None) is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        self.close()

    def chunk_path(self, i: int) -> Path:
        return self.directory / f"chunk_{i:06d}.npz"

    def finished(self, n_chunks: int) -> list[int]:
        """Indices of the chunks on disk (not yet verified: see :meth:`load`)."""
        return [i for i in range(n_chunks) if self.chunk_path(i).exists()]

    def clear(self, i: int) -> None:
        """Remove the leftovers of an interrupted write of chunk `i` (call it as its owner)."""
        for stale in self.directory.glob(f".{self.chunk_path(i).name}.*.tmp"):
            with contextlib.suppress(FileNotFoundError):
                stale.unlink()

    def load(self, i: int, index: np.ndarray) -> dict[str, np.ndarray]:
        """The outputs of chunk `i`, after checking its checksum and member indices; raises
        :class:`DamagedChunk` if the file cannot be read or does not match."""
        path = self.chunk_path(i)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {name: data[name] for name in data.files}
        except Exception as exc:  # zip, npy header or CRC errors, truncation, I/O errors
            raise DamagedChunk(f"{path}: unreadable ({type(exc).__name__}: {exc})") from None
        stored = arrays.pop(_CHECKSUM, None)
        if stored is None or str(stored) != _checksum(self.fingerprint, i, arrays):
            raise DamagedChunk(f"{path}: its checksum does not match its contents")
        found = arrays.pop(_INDEX)
        if not np.array_equal(found, index):
            raise DamagedChunk(f"{path} holds members {found.tolist()}, expected "
                               f"{index.tolist()}")
        return arrays

    def discard_damaged(self, i: int, reason: str) -> None:
        """Remove a damaged chunk file so that its owner computes it again, with a warning."""
        warnings.warn(f"memjax sweep store: {reason}; the chunk is removed and computed "
                      "again", RuntimeWarning, stacklevel=3)
        with contextlib.suppress(FileNotFoundError):
            self.chunk_path(i).unlink()

    def save(self, i: int, index: np.ndarray, outputs: dict[str, np.ndarray]) -> None:
        for reserved in (_INDEX, _CHECKSUM):
            if reserved in outputs:
                raise ValueError(f"{reserved!r} is reserved")
        arrays = {_INDEX: np.asarray(index), **outputs}
        arrays[_CHECKSUM] = np.array(_checksum(self.fingerprint, i, arrays))

        def write(tmp):
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

        atomic_write(self.chunk_path(i), write)

    def save_dataset(self, dataset) -> Path:
        """Write the assembled Dataset atomically to ``sweep.nc`` (NetCDF, engine h5netcdf)."""
        path = self.directory / RESULT
        atomic_write(path, lambda tmp: dataset.to_netcdf(tmp, engine="h5netcdf"))
        return path
