"""Parameter sweeps: one compiled, vmapped, optionally sharded member function over fixed-size
chunks, with on-disk resume, shared by the tasks of a job array or the processes of a
``jax.distributed`` run, and labelled (xarray) results."""

from __future__ import annotations

import dataclasses
import functools
import logging
from collections.abc import Callable, Mapping, Sequence

import equinox as eqx
import jax
import numpy as np
import xarray as xr
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from ._failures import failure_summary
from ._fingerprint import digest, sweep_identity
from ._progress import tqdm
from ._spec import AbstractSpec, as_spec
from ._store import ChunkStore, DamagedChunk

logger = logging.getLogger("memjax.studies")

#: Names that :func:`run_sweep` adds to the result: they cannot be outputs of ``fn``.
FAILED = "failed"
STATUS = "status"


def _unwrapped(fn: Callable):
    """``(function, args, keywords)`` of `fn`, looking through ``functools.partial``."""
    args, keywords = (), {}
    while isinstance(fn, functools.partial):
        args, keywords = fn.args + args, {**fn.keywords, **keywords}
        fn = fn.func
    return fn, args, keywords


def batched_form(fn: Callable) -> Callable | None:
    """The batched form of a member function: ``fn.batched`` (a function of a batch of members,
    ``{name: (B,) array}``, that returns the outputs with a leading batch axis), also through
    a ``functools.partial`` of such a function (with the partial's arguments), else ``None``."""
    inner, args, keywords = _unwrapped(fn)
    batched = getattr(inner, "batched", None)
    return None if batched is None else functools.partial(batched, *args, **keywords)


def _describe(dataset: xr.Dataset, fn: Callable) -> None:
    """Units and legends from the member function (``fn.units``: ``{output: unit}``,
    ``fn.status_messages``: the message of each status code), as variable attributes."""
    inner = _unwrapped(fn)[0]
    for name, unit in (getattr(inner, "units", None) or {}).items():
        if name in dataset:
            dataset[name].attrs["units"] = unit
    messages = getattr(inner, "status_messages", None)
    legend = ("; ".join(f"{code}: {text}" for code, text in enumerate(messages))
              if messages else "0: success; any other value: the run failed")
    dataset[STATUS].attrs.update(long_name="status of the member's run", legend=legend)
    dataset[FAILED].attrs.update(
        long_name="member failed: non-zero status or a non-finite floating-point output")


@eqx.filter_jit
def _run_chunk(fn, batch):
    # `fn` is static (hashed by identity) and `batch` has a fixed shape, dtype and sharding, so
    # every chunk of every sweep of the same fn and chunk shape reuses one compiled program.
    batched = batched_form(fn)
    return jax.vmap(fn)(batch) if batched is None else batched(batch)


def _place(batch: dict[str, np.ndarray], sharding: NamedSharding) -> dict:
    # Always this process's devices only: under jax.distributed every process runs chunks of
    # its own, so nothing is sharded across processes.
    return jax.device_put(batch, sharding)


def _to_host(outputs) -> dict[str, np.ndarray]:
    if not isinstance(outputs, dict) or not all(isinstance(k, str) for k in outputs):
        raise ValueError("fn(member) must return a dict {name: scalar or fixed-shape array} "
                         f"(got {type(outputs).__name__})")
    return {name: np.asarray(jax.device_get(value)) for name, value in outputs.items()}


def _owner(shard, n_processes: int) -> tuple[int, int]:
    """``(i, n)``: this call computes the chunks ``c`` with ``c % n == i``."""
    if shard is not None:
        if n_processes > 1:
            raise ValueError("shard=(i, n) splits a sweep between independent jobs; under "
                             "jax.distributed the processes split it themselves: pass no shard")
        ok = (isinstance(shard, tuple | list) and len(shard) == 2
              and all(isinstance(k, int | np.integer) and not isinstance(k, bool)
                      for k in shard))
        if not ok or not (shard[1] >= 1 and 0 <= shard[0] < shard[1]):
            raise ValueError(f"shard must be a pair (i, n) of integers with n >= 1 and "
                             f"0 <= i < n (got {shard!r})")
        return int(shard[0]), int(shard[1])
    return jax.process_index(), n_processes


def _member_failed(outputs: dict[str, np.ndarray], n: int) -> np.ndarray:
    """A member fails on a non-zero status or on any non-finite floating-point output."""
    failed = outputs[STATUS].reshape(n, -1).any(axis=1)
    for value in outputs.values():
        if np.issubdtype(value.dtype, np.inexact):
            failed |= ~np.isfinite(value.reshape(n, -1)).all(axis=1)
    return failed


def _dataset(spec: AbstractSpec, outputs: dict[str, np.ndarray], attrs: dict) -> xr.Dataset:
    data_vars = {}
    for name, value in outputs.items():
        extra = value.shape[1:]
        dims = spec.dims + tuple(f"{name}_dim_{j}" for j in range(len(extra)))
        data_vars[name] = (dims, value.reshape(spec.shape + extra))
    return xr.Dataset(data_vars, coords=spec.coords(), attrs=attrs)


def run_sweep(
    fn: Callable[[dict], dict],
    grid_or_list,
    *,
    chunk_size: int,
    store=None,
    progress: bool = True,
    devices: Sequence[jax.Device] | None = None,
    on_chunk: Callable[[int, dict[str, np.ndarray]], None] | None = None,
    shard: tuple[int, int] | None = None,
    overwrite: bool = False,
    fn_key: str | None = None,
    metadata: Mapping | None = None,
) -> xr.Dataset | None:
    """Evaluate ``fn`` on every member of a parameter sweep, in compiled, vmapped chunks.

    ``fn(member)`` is a JAX function of one member's parameters, a dict ``{name: scalar}``,
    that returns a dict ``{name: scalar or small fixed-shape array}``: it should reduce the run
    on the fly (PTP, RMS, peak stroke, ...) so that the memory of a sweep grows with
    ``chunk_size × horizon``, never with the number of members. It should return the run's
    integer ``"status"`` (0 ok, e.g. ``memjax.Solution.status``); a zero one is added if it
    does not. It must use ``jax.numpy`` only on the member's values (they are tracers).

    Members are evaluated ``chunk_size`` at a time by ``jax.vmap(fn)`` under one ``jit``, or,
    if `fn` has a batched form (``fn.batched``: the declared field of a
    :class:`memjax.models.SweepMember`, or an attribute of a function; also through a
    ``functools.partial`` of `fn`:
    a function of the whole chunk ``{name: (B,) array}``, such as
    :func:`memjax.models.shimmy.shimmy_batch` for ``shimmy_member``, which runs the chunk in
    lockstep with :func:`memjax.simulate_batch`), by that batched form. The
    chunk shape is fixed: the last chunk is padded by repeating its last member and the padding
    is dropped, so a sweep compiles exactly once, and another sweep with the same ``fn``,
    parameter names and dtypes and ``chunk_size`` (and devices) reuses that program whatever the
    swept values. ``fn`` is hashed by identity: pass the same function object (not a fresh
    ``lambda``) to share the compilation; array leaves of an ``equinox.Module`` ``fn`` are traced
    like the members.

    A failed member does not stop or spoil the sweep: under ``vmap`` each member keeps its own
    status (``memjax.simulate`` never raises on a numerical failure), and the result flags it.

    **Several devices.** The chunk's batch axis is sharded over `devices` with
    ``NamedSharding(Mesh(devices, ("batch",)), PartitionSpec("batch"))``: the inputs are placed
    with ``jax.device_put`` and ``jit`` partitions the vmapped function (results equal the
    single-device ones; see ``tests/studies/test_sweep.py``). ``chunk_size`` is rounded up to a
    multiple of the device count.

    **Several jobs (job array).** With ``shard=(i, n)`` and a `store` on a file system that
    every task sees, task ``i`` of ``n`` computes only the chunks ``c`` with ``c % n == i``
    that are not in the store yet, and writes them there: each chunk has exactly one owner, so
    no chunk is computed twice by the tasks. It returns ``None`` unless every chunk is in the
    store by then, in which case it assembles, writes ``sweep.nc`` and returns the Dataset; so
    the last task to finish, or a later call without `shard` (which computes whatever is still
    missing), assembles the result. A task killed on the way is resumed by running it again.
    Every task must run the same ``fn`` on the same spec and chunk size and the same number of
    devices (the manifest checks the fingerprint below, with the rounded chunk size).

    **Several processes (``jax.distributed``).** After ``jax.distributed.initialize(...)`` in
    every process of the same script (``jax.process_count() > 1``), chunk ``c`` goes to process
    ``c % jax.process_count()``, which computes it on its own devices only (`devices` defaults
    to ``jax.local_devices()``; nothing is sharded across processes) and writes it to the
    `store`, which is then required and must be on a file system that every process sees. The
    manifest is created once, atomically, by whichever process comes first; every process
    checks it. The processes then wait for each other (``multihost_utils.sync_global_devices``)
    and every process assembles and returns the whole Dataset from the store; process 0 writes
    ``sweep.nc``. If a process dies, ``jax.distributed`` ends the others (after its heartbeat
    timeout): run the whole job again and it resumes from the store, computing only the missing
    chunks (``tests/studies/test_distributed.py``).

    **Persistence.** With ``store="path/dir"`` every finished chunk is written atomically as
    ``chunk_NNNNNN.npz`` (temporary file in the same directory, ``fsync``, ``os.replace``) with
    a SHA-256 checksum of its contents, next to a ``manifest.json`` that records what decides
    the results: the member function (its module and qualified name, and the values bound to
    it: ``functools.partial`` arguments, closure values, ``equinox.Module`` and dataclass
    fields, default arguments, the code of a user function and of the module-level functions
    it calls; library functions are pinned by the package versions), the members (parameter
    names, dtypes, values, dims), the chunk size, `metadata`, JAX's 64-bit mode and backend,
    and the versions of memjax, jax, jaxlib, diffrax, equinox, numpy and Python; its hash is
    the store's fingerprint (the Dataset's ``store_fingerprint``). Calling ``run_sweep`` again
    with the same fingerprint resumes: finished chunks are verified and loaded, not recomputed;
    a chunk whose file is damaged (unreadable, or its checksum does not match) is removed with
    a ``RuntimeWarning`` and computed again, never returned. A store with another fingerprint
    is refused with ``ValueError`` before anything is computed, naming what differs (e.g. ``the
    values bound to the member function``, ``scenario key duration (stored 0.5, now 1.0)``):
    use a new store, or ``overwrite=True`` to discard its chunks. Module-level data that `fn`
    reads as a global is not part of the fingerprint (a counter or cache would change it at
    every call): pass a setting that decides the results as a partial argument or closure
    value. A `fn` holding state with no such description (an object of an arbitrary class, a
    lock, a file) is refused for a store unless `fn_key` names it. While a single writer runs,
    it holds the store's lock: a second writer on the same store is refused (``ValueError``)
    rather than mixing its chunks in. The final Dataset is written atomically to ``sweep.nc``
    (NetCDF, engine h5netcdf).

    **Failures said.** The Dataset's ``failures`` attribute counts the failed members by status
    with the legend's messages (:func:`memjax.studies.failure_summary`, e.g. ``"50 of 144
    members failed: 30 constraint violated: ... (status 5); ..."``); it is also logged (logger
    ``memjax.studies``, level INFO).

    **Arguments:**

    - `fn`: ``fn(member: dict[str, scalar]) -> dict[str, array]`` (see above).
    - `grid_or_list`: a :class:`Grid` (cartesian product; one dimension per parameter), a
      :class:`Cases` or a list of ``{name: value}`` dicts (one dimension ``case``).
    - `chunk_size`: members per compiled call (rounded up to a multiple of the device count).
    - `store`: directory for resumable on-disk results, or ``None``.
    - `progress`: show a tqdm progress bar over chunks.
    - `devices`: devices to shard each chunk over (default ``jax.devices()``; under
      ``jax.distributed`` ``jax.local_devices()``, and only this process's are allowed).
    - `on_chunk`: called as ``on_chunk(i, outputs)`` after chunk ``i`` was computed (and
      stored), with its outputs (padding dropped); not called for chunks loaded from the store.
    - `shard`: ``(i, n)``, this job's share of a job array (see above; needs `store`), or
      ``None`` for every chunk (or this process's share under ``jax.distributed``).
    - `overwrite`: with `store`, discard the chunks of a store that holds another sweep
      instead of refusing it (not with `shard` or under ``jax.distributed``).
    - `fn_key`: with `store`, a non-empty string of your own that names `fn` and everything
      that decides its results, in place of the fingerprint of `fn`'s state (required for a
      `fn` whose state cannot be fingerprinted; change it whenever the results would change).
    - `metadata`: with `store`, a JSON-serialisable dict with string keys that also decides
      the results (``memjax sweep`` passes its scenario): recorded in the manifest, part of
      the fingerprint, and named key by key when it differs.

    **Returns:**

    ``None`` for a `shard` call that leaves chunks missing from the store; otherwise an
    ``xarray.Dataset`` with one variable per output of ``fn`` (extra axes of an array output
    named ``{name}_dim_{j}``), ``status`` (int) and ``failed`` (bool: non-zero status or a
    non-finite floating-point output; a failed member's other values are kept as ``fn``
    returned them, e.g. NaN), on the spec's dimensions and coordinates. ``attrs`` record
    ``chunk_size``, ``n_chunks``, ``chunks_computed``, ``chunks_loaded`` (by this call),
    ``n_failed``, ``failures`` (see above), ``n_devices`` (this process's) and, with a store,
    ``store_fingerprint``; each output variable has the ``units``
    attribute that ``fn.units`` gives it (``{output: unit}``, if `fn` has one), and ``status``
    has a ``legend`` from ``fn.status_messages`` (the message of each code, if `fn` has them):
    the declared fields of a :class:`memjax.models.SweepMember` (``shimmy_member``,
    ``figure4_member`` and ``shimmy_fractional_member`` are ones), or attributes set on a
    plain function.
    """
    plan = _plan(fn, grid_or_list, chunk_size, store, devices, shard, overwrite, fn_key,
                 metadata)
    chunk_store = None
    if store is not None:
        identity = sweep_identity(fn, plan.spec.fingerprint(), plan.chunk, fn_key=fn_key,
                                  metadata=metadata)
        chunk_store = ChunkStore(store, {"fingerprint": digest(identity), "identity": identity,
                                         "n_members": plan.n,
                                         "parameters": list(plan.members)},
                                 shared=plan.n_owners > 1, overwrite=overwrite)
    try:
        results, computed = _compute(fn, plan, chunk_store, progress, on_chunk)
        results = _gather(plan, chunk_store, results)
        if results is None:
            return None
        return _assemble(fn, plan, chunk_store, results, computed)
    finally:
        if chunk_store is not None:
            chunk_store.close()


@dataclasses.dataclass(frozen=True)
class _Plan:
    """What a sweep will compute, where, and which share of it is this caller's."""

    spec: AbstractSpec
    members: dict[str, np.ndarray]
    chunk: int  # members per chunk, a multiple of the devices
    sharding: NamedSharding
    n_dev: int
    rank: int  # this caller's share: chunks i with i % n_owners == rank
    n_owners: int
    n_processes: int
    shard: tuple[int, int] | None

    @property
    def n(self) -> int:
        return self.spec.size

    @property
    def n_chunks(self) -> int:
        return -(-self.n // self.chunk)

    def indices(self, i: int) -> np.ndarray:
        return np.arange(i * self.chunk, min((i + 1) * self.chunk, self.n))


def _plan(fn, grid_or_list, chunk_size, store, devices, shard, overwrite, fn_key,
          metadata) -> _Plan:
    """Check :func:`run_sweep`'s arguments (one `ValueError` each) and lay out the chunks over
    the devices and the callers that share the sweep."""
    if not callable(fn):
        raise ValueError(f"fn must be callable, a function of one member (got "
                         f"{type(fn).__name__})")
    spec = as_spec(grid_or_list)
    if not (isinstance(chunk_size, int | np.integer) and not isinstance(chunk_size, bool)
            and chunk_size >= 1):
        raise ValueError(f"chunk_size must be an integer >= 1 (got {chunk_size!r})")
    n_processes = jax.process_count()
    rank, n_owners = _owner(shard, n_processes)
    if (shard is not None or n_processes > 1) and store is None:
        raise ValueError("a sweep split between jobs (shard) or processes (jax.distributed) "
                         "needs store=, a directory that all of them share")
    if devices is None:
        devices = jax.local_devices() if n_processes > 1 else jax.devices()
    elif isinstance(devices, jax.Device):
        devices = [devices]
    devices = list(devices)
    if not devices:
        raise ValueError("devices must not be empty")
    if any(d.process_index != jax.process_index() for d in devices):
        raise ValueError("devices must be this process's own (jax.local_devices()): under "
                         "jax.distributed each process computes its chunks on its own devices")
    n_dev = len(devices)
    members = spec.members()
    for reserved in (FAILED, STATUS, "case"):
        if reserved in members:
            raise ValueError(f"{reserved!r} cannot be a parameter name")
    if not isinstance(overwrite, bool):
        raise ValueError(f"overwrite must be True or False (got {overwrite!r})")
    if overwrite and (shard is not None or n_processes > 1):
        raise ValueError("overwrite=True discards the store's chunks: it needs the only "
                         "writer, not a shard of a job array or a jax.distributed process")
    if store is None and (overwrite or fn_key is not None or metadata is not None):
        raise ValueError("overwrite, fn_key and metadata describe a store: pass store= too")
    return _Plan(spec=spec, members=members, chunk=-(-int(chunk_size) // n_dev) * n_dev,
                 sharding=NamedSharding(Mesh(np.array(devices), ("batch",)),
                                        PartitionSpec("batch")),
                 n_dev=n_dev, rank=rank, n_owners=n_owners, n_processes=n_processes,
                 shard=shard)


def _verified(chunk_store, i, index):
    """Chunk `i` from the store, or ``None`` if it is missing or damaged (then removed)."""
    try:
        return chunk_store.load(i, index)
    except FileNotFoundError:
        return None
    except DamagedChunk as exc:
        chunk_store.discard_damaged(i, str(exc))
        return None


def _compute(fn, plan: _Plan, chunk_store, progress, on_chunk):
    """This caller's chunks: those in the store verified, the missing ones computed (and
    stored). Returns the chunks' outputs (``None`` for other callers' chunks) and how many
    were computed."""
    results: list[dict[str, np.ndarray] | None] = [None] * plan.n_chunks
    if chunk_store is not None:
        for i in chunk_store.finished(plan.n_chunks):  # every stored chunk verified before use
            results[i] = _verified(chunk_store, i, plan.indices(i))
    own = [i for i in range(plan.n_chunks) if i % plan.n_owners == plan.rank]
    todo = [i for i in own if results[i] is None]
    names = None
    desc = "sweep" if plan.n_owners == 1 else f"sweep {plan.rank}/{plan.n_owners}"
    with tqdm(total=len(own), initial=len(own) - len(todo), disable=not progress, unit="chunk",
              desc=desc) as bar:
        for i in todo:
            index = plan.indices(i)
            padded = np.concatenate([index, np.full(plan.chunk - index.size, index[-1])])
            batch = _place({name: values[padded] for name, values in plan.members.items()},
                           plan.sharding)
            outputs = _to_host(_run_chunk(fn, batch))
            outputs = {name: value[: index.size] for name, value in outputs.items()}
            if names is None:
                names = set(outputs)
                clash = names & (set(plan.members) | {FAILED, "case"})
                if clash:
                    raise ValueError(f"outputs of fn must not be named like a parameter, "
                                     f"'case' or 'failed' (got {sorted(clash)})")
            if chunk_store is not None:
                chunk_store.clear(i)
                chunk_store.save(i, index, outputs)
            results[i] = outputs
            if on_chunk is not None:
                on_chunk(i, outputs)
            bar.update(1)
    return results, len(todo)


def _gather(plan: _Plan, chunk_store, results):
    """Every chunk, the other callers' from the store once they are there (under
    ``jax.distributed`` after all processes have stored theirs); ``None`` for a shard of a job
    array while other shards' chunks are still missing."""
    if plan.n_processes > 1:
        from jax.experimental import multihost_utils

        # Every process's chunks are on disk (atomic_write renames after fsync) once all of
        # them have passed this point.
        multihost_utils.sync_global_devices("memjax.run_sweep: chunks stored")
    if chunk_store is None:
        return results
    for i in range(plan.n_chunks):
        if results[i] is None:
            results[i] = _verified(chunk_store, i, plan.indices(i))
    missing = [i for i in range(plan.n_chunks) if results[i] is None]
    if missing and plan.shard is not None:
        return None
    if missing:
        raise ValueError(f"chunks {missing} of the store {str(chunk_store.directory)!r} "
                         "are missing or damaged: run the sweep again to compute them")
    return results


def _assemble(fn, plan: _Plan, chunk_store, results, computed: int) -> xr.Dataset:
    """The labelled Dataset of all chunks, with the failure flags and summary (saved beside
    the store's chunks by process 0)."""
    n = plan.n
    keys = list(results[0])
    for i, result in enumerate(results):
        if list(result) != keys:
            raise ValueError(f"chunk {i} has outputs {sorted(result)}, chunk 0 has "
                             f"{sorted(keys)}: the store holds results of another fn")
    outputs = {name: np.concatenate([r[name] for r in results]) for name in keys}
    if STATUS not in outputs:
        outputs[STATUS] = np.zeros(n, dtype=np.int64)
    elif not np.issubdtype(outputs[STATUS].dtype, np.integer):
        raise ValueError(f"the 'status' output of fn must be an integer (got "
                         f"{outputs[STATUS].dtype})")
    failed = _member_failed(outputs, n)
    outputs[FAILED] = failed
    attrs = {"chunk_size": plan.chunk, "n_chunks": plan.n_chunks,
             "chunks_computed": computed, "chunks_loaded": plan.n_chunks - computed,
             "n_failed": int(failed.sum()), "n_devices": plan.n_dev}
    if chunk_store is not None:
        attrs["store_fingerprint"] = chunk_store.fingerprint
    dataset = _dataset(plan.spec, outputs, attrs)
    _describe(dataset, fn)
    dataset.attrs["failures"] = failure_summary(dataset)
    logger.info("run_sweep: %s", dataset.attrs["failures"])
    if chunk_store is not None and jax.process_index() == 0:
        chunk_store.save_dataset(dataset)
    return dataset
