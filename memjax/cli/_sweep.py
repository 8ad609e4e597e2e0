"""``memjax sweep scenario.toml``: a random-road sweep of the shimmy model described by a TOML
file (the format is in docs/command_line.md; an example is examples/shimmy_sweep.toml).

The whole file is checked before anything is created or computed: a malformed file, an
unknown key, a value of the wrong type or outside its documented range (:data:`GRID_KEYS`,
:data:`MAX_DURATION`, :data:`MAX_CHUNK_SIZE`), a sweep whose estimated memory exceeds the
machine's (:func:`memory_estimate`), or an output path that cannot be written or would replace a
file of another kind ends with one line that names the key and what it may be (exit code 2).
The sweep runs with :func:`memjax.studies.run_sweep` into a store that records the scenario
(everything but its output paths) in its fingerprint, so that an interrupted run resumes and
a changed scenario is refused (or, with ``--overwrite``, starts the store over).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import itertools
import math
import os
import re
import tempfile
import time
from pathlib import Path

from ._args import UsageError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the same parser as the tomli package
    import tomli as tomllib

#: Grid keys: name -> (unit, what the values must be). The values of a key are one value or a
#: list of them; the grid is their cartesian product.
GRID_KEYS = {
    "load": ("-", "numbers in [0, 1] (load fraction: m_b = 600 + 360 load kg)"),
    "m_b": ("kg", "numbers in (0, 10000] (sprung mass)"),
    "speed": ("m/s", "numbers in (0, 100]"),
    "road_class": ("ISO 8608", "ISO 8608 class letters 'A'..'H' (or class indices 0..7)"),
    "gq": ("m^3", "numbers in (0, 1] (G_q(n0) of ISO 8608: class A 16e-6, class H 0.26)"),
    "seed": ("-", "integers in [0, 2147483647]"),
    "D": ("m", "numbers in (0, 1]"),
    "d": ("m", "numbers in (0, 1]"),
    "r_h": ("m", "numbers in (0, 1]"),
    "P_h": ("m", "numbers in (0, 1]"),
    "w": ("m", "numbers in (0, 1]"),
    "rho": ("kg/m^3", "numbers in (0, 20000]"),
}
#: The upper bound of each grid key (the lower bound is 0, excluded; load and seed include
#: it): a range that holds every vehicle, road and device the model is meant for (sprung
#: masses of 600-960 kg, speeds of 5-60 m/s, the ISO 8608 classes, a device of centimetres)
#: with a wide margin, and refuses a value that can only be a slip (a speed of 1e12 m/s).
GRID_MAX = {"load": 1.0, "m_b": 1e4, "speed": 100.0, "gq": 1.0, "seed": 2**31 - 1, "D": 1.0,
            "d": 1.0, "r_h": 1.0, "P_h": 1.0, "w": 1.0, "rho": 2e4}
#: Longest simulated time of a run [s]: an hour of road; memory also bounds it.
MAX_DURATION = 3600.0
#: Largest chunk: members per compiled call; memory also bounds it.
MAX_CHUNK_SIZE = 100_000
#: Estimated bytes per member and road sample of a chunk: an upper bound, with margin, of the
#: growth of a chunk's peak memory with its horizon (the road's noise, profile and slopes of
#: both tracks, and the generator's and solver's intermediates), measured by
#: benchmarks/sweep_road_memory.py (docs/performance.md).
BYTES_PER_ROAD_SAMPLE = 256
#: Estimated bytes per member of the assembled results: the outputs and parameters (about 25
#: float64 values) held as chunks, concatenated, as a Dataset and as a CSV row.
BYTES_PER_MEMBER = 1024
TOP_KEYS = ("duration", "chunk_size", "store", "netcdf", "csv", "shard", "grid", "params")
#: Units of the run flags of the sweep, beside those of the outputs of
#: memjax.models.shimmy.shimmy_member (its ``units``), for the CSV header.
FLAG_UNITS = {"status": "-", "failed": "-"}
#: ShimmyParams fields that [params] may not set: the modules (the mem-inerter geometry is a
#: grid key) and the horizon (the top-level `duration`).
NOT_PARAMS = ("meminerter", "tire", "random_duration")
DEFAULT_CHUNK_SIZE = 8


def _type_name(value) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(value), type(value).__name__)


def _bad(key: str, allowed: str, value) -> UsageError:
    return UsageError(f"{key}: must be {allowed} (got {value!r}, {_type_name(value)})")


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _number(key: str, value, allowed: str, ok=lambda x: True) -> float:
    if not (_is_number(value) and math.isfinite(value) and ok(value)):
        raise _bad(key, allowed, value)
    return float(value)


def _integer(key: str, value, allowed: str, ok=lambda x: True) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and ok(value)):
        raise _bad(key, allowed, value)
    return value


def _path(key: str, value) -> Path:
    if not (isinstance(value, str) and value.strip()):
        raise _bad(key, "a non-empty path (a string)", value)
    return Path(value).expanduser()


def _axis(name: str, values) -> list:
    from ..models.shimmy import ISO8608_GQ

    key = f"grid.{name}"
    allowed = GRID_KEYS[name][1]
    items = values if isinstance(values, list) else [values]
    if not items:
        raise _bad(key, f"one value or a non-empty list of {allowed}", values)
    if name == "road_class":
        letters = list(ISO8608_GQ)
        out = []
        for item in items:
            if isinstance(item, str) and item.upper() in ISO8608_GQ:
                out.append(letters.index(item.upper()))
            elif isinstance(item, int) and not isinstance(item, bool) and 0 <= item < 8:
                out.append(item)
            else:
                raise _bad(key, allowed, item)
        return out
    top = GRID_MAX[name]
    if name == "seed":
        return [_integer(key, item, allowed, lambda x: 0 <= x <= top) for item in items]
    if name == "load":
        return [_number(key, item, allowed, lambda x: 0 <= x <= top) for item in items]
    return [_number(key, item, allowed, lambda x: 0 < x <= top) for item in items]


def _grid(table, base) -> dict[str, list]:
    from ..elements import FluidMemInerter

    if not isinstance(table, dict):
        raise _bad("grid", "a table ([grid]) of parameter lists", table)
    for name in table:
        if name not in GRID_KEYS:
            raise UsageError(f"grid.{name}: unknown key; allowed: {', '.join(GRID_KEYS)}")
    for a, b in (("load", "m_b"), ("road_class", "gq")):
        if a in table and b in table:
            raise UsageError(f"grid.{b}: give grid.{a} or grid.{b}, not both")
    axes = {name: _axis(name, values) for name, values in table.items()}
    if not axes:
        raise UsageError(f"grid: give at least one of {', '.join(GRID_KEYS)}")
    # The device of every combination of the swept geometry must exist (e.g. 0 < d < D).
    swept = [name for name in FluidMemInerter.GEOMETRY if name in axes]
    for values in itertools.product(*(axes[name] for name in swept)):
        geometry = {name: getattr(base.meminerter, name) for name in FluidMemInerter.GEOMETRY}
        geometry.update(zip(swept, values))
        try:
            FluidMemInerter(**geometry)
        except ValueError as exc:
            raise UsageError(f"grid ({', '.join(swept)}): {exc}") from None
    return axes


def _params(table, grid_keys):
    from ..models.shimmy import SWEEP_STROKE_LIMIT, ShimmyParams

    if not isinstance(table, dict):
        raise _bad("params", "a table ([params]) of ShimmyParams fields", table)
    fields = {f.name: f for f in dataclasses.fields(ShimmyParams) if f.name not in NOT_PARAMS}
    values = {}
    for name, value in table.items():
        key = f"params.{name}"
        if name not in fields:
            raise UsageError(f"{key}: unknown key; allowed: ShimmyParams fields "
                             f"{', '.join(fields)}")
        if isinstance(fields[name].default, bool):
            if not isinstance(value, bool):
                raise _bad(key, "true or false", value)
            values[name] = value
        else:
            values[name] = _number(key, value, "a finite number")
    for param, axes in (("m_b", ("load", "m_b")), ("v", ("speed",))):
        clash = [a for a in axes if a in grid_keys]
        if param in values and clash:
            raise UsageError(f"params.{param}: also set by grid.{clash[0]}; give one of them")
    values.setdefault("stroke_limit", SWEEP_STROKE_LIMIT)
    try:
        return ShimmyParams(**values)
    except ValueError as exc:
        raise UsageError(f"params: {exc}") from None


def _duration(value) -> float:
    allowed = (f"a number of seconds in (0, {MAX_DURATION:g}], a multiple of 0.001 s (the road "
               "and save grid)")

    def ok(t):
        n = t / 1e-3
        return 0 < t <= MAX_DURATION and abs(n - round(n)) <= 1e-9 * max(n, 1.0)

    return _number("duration", value, allowed, ok)


def _shard(key: str, value) -> tuple[int, int]:
    allowed = "[i, n]: integers with n >= 1 and 0 <= i < n (this task's share of n)"
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(k, int) and not isinstance(k, bool) for k in value)
          and value[1] >= 1 and 0 <= value[0] < value[1])
    if not ok:
        raise _bad(key, allowed, value)
    return value[0], value[1]


def shard_argument(text: str) -> tuple[int, int]:
    """``I/N``: this task's share of a job array of N tasks (argparse type)."""
    import argparse

    try:
        i, n = (int(part) for part in text.split("/"))
        return _shard("--shard", [i, n])
    except (ValueError, UsageError):
        raise argparse.ArgumentTypeError(
            f"must be I/N with integers N >= 1 and 0 <= I < N (got {text!r})") from None


def _nearest_existing(path: Path) -> Path:
    path = Path(os.path.abspath(path))
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _can_create(key: str, path: Path, *, folder: bool = False) -> None:
    """Refuse `path` (a file, or with `folder` a folder to hold files) unless it can be
    created or written: the nearest existing folder on its way is one in which a file can be
    made (checked with a temporary file, removed at once)."""
    existing = _nearest_existing(path if folder else path.parent)
    if not existing.is_dir():
        raise UsageError(f"{key}: {str(path)!r} cannot be created: {str(existing)!r} is a "
                         "file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=existing, prefix=".memjax-write-check.")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise UsageError(f"{key}: {str(path)!r} cannot be created (folder {str(existing)!r}: "
                         f"{exc.strerror or exc})") from None


HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_CSV_COLUMN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]* \[[^\]]*\]$")


def _is_sweep_csv(path: Path) -> bool:
    """Whether `path` starts with the header row of a ``memjax sweep`` CSV file."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            header = next(csv.reader([f.readline(65536)]), [])
    except (OSError, UnicodeDecodeError):
        return False
    return "failed [-]" in header and all(_CSV_COLUMN.match(col) for col in header)


def _is_hdf5(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(HDF5_SIGNATURE)) == HDF5_SIGNATURE
    except OSError:
        return False


def _output(key: str, value, kind: str) -> Path:
    """An output file (`kind` "netcdf" or "csv"): a new file that can be created, or one that
    a sweep wrote before (a NetCDF/HDF5 file, a sweep CSV), which is replaced."""
    path = _path(key, value)
    if path.is_dir():
        raise UsageError(f"{key}: {str(path)!r} is a folder; give a file name")
    if path.exists():
        ours = _is_hdf5(path) if kind == "netcdf" else _is_sweep_csv(path)
        if not ours:
            what = "a NetCDF file" if kind == "netcdf" else "a CSV file of memjax sweep"
            raise UsageError(f"{key}: {str(path)!r} exists and is not {what}, so it would be "
                             "overwritten: remove it or give another name")
        if not os.access(path, os.W_OK):
            raise UsageError(f"{key}: {str(path)!r} exists and cannot be written")
    _can_create(key, path)
    return path


def _store(value, default: str) -> Path:
    from ..studies import ChunkStore

    path = _path("store", value if value is not None else default)
    if path.exists() and not path.is_dir():
        raise UsageError(f"store: {str(path)!r} is an existing file, not a folder; give a "
                         "folder for the sweep's chunks")
    if path.is_dir() and not (path / ChunkStore.MANIFEST).exists():
        own = (ChunkStore.LOCK, ChunkStore.MANIFEST)
        others = sorted(p.name for p in path.iterdir() if p.name not in own
                        and not (p.name.startswith(".") and p.name.endswith(".tmp")))
        if others:
            raise UsageError(f"store: {str(path)!r} is a folder of other files (e.g. "
                             f"{others[0]!r}), not a sweep store: give a new or empty folder")
    _can_create("store", path, folder=True)
    return path


def _available_memory() -> int:
    """Bytes of memory available to a new allocation (MemAvailable, else the physical)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return 2**63


def memory_estimate(n_members: int, chunk_size: int, duration: float,
                    road_dt: float = 1e-3) -> dict[str, int]:
    """Estimated bytes of a sweep: ``chunk`` (the members of one chunk × their road samples ×
    :data:`BYTES_PER_ROAD_SAMPLE`) and ``results`` (members × :data:`BYTES_PER_MEMBER`)."""
    samples = int(round(duration / road_dt)) + 1
    return {"chunk": chunk_size * samples * BYTES_PER_ROAD_SAMPLE,
            "results": n_members * BYTES_PER_MEMBER}


def _check_memory(n_members: int, chunk_size: int, duration: float) -> None:
    need = memory_estimate(n_members, chunk_size, duration)
    have = _available_memory()
    if sum(need.values()) <= have:
        return
    gib = 2**30
    if need["results"] > have / 2:
        key, hint = "grid", "fewer members (split the grid between scenario files)"
    elif memory_estimate(n_members, 1, duration)["chunk"] > have / 2:
        key, hint = "duration", "a shorter duration"
    else:
        key, hint = "chunk_size", "a smaller chunk_size"
    raise UsageError(
        f"{key}: the sweep needs about {sum(need.values()) / gib:.3g} GiB (chunk_size "
        f"{chunk_size} x {int(round(duration / 1e-3)) + 1} road samples x "
        f"{BYTES_PER_ROAD_SAMPLE} bytes, {n_members} members), more than the "
        f"{have / gib:.3g} GiB available: give {hint}")


@dataclasses.dataclass
class Scenario:
    """A checked scenario file."""

    axes: dict
    base: object
    duration: float
    chunk_size: int
    store: Path
    netcdf: Path
    csv: Path
    shard: tuple[int, int] | None
    #: What decides the results (everything but the output paths and the shard), flattened
    #: to ``{"duration": ..., "grid.speed": [...], "params.c4": ...}``: the store's metadata.
    metadata: dict


def read_scenario(path: Path) -> Scenario:
    """Read and check a scenario file; every mistake raises :class:`UsageError` (one line)."""
    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise UsageError(f"cannot read the file ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise UsageError("not a UTF-8 text file") from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"not valid TOML: {exc}") from None
    for key in table:
        if key not in TOP_KEYS:
            raise UsageError(f"{key}: unknown key; allowed: {', '.join(TOP_KEYS)}")
    for key in ("duration", "grid"):
        if key not in table:
            raise UsageError(f"{key}: missing; the file must give 'duration' (s) and [grid]")
    grid_table = table["grid"]
    params = _params(table.get("params", {}), grid_table if isinstance(grid_table, dict) else {})
    axes = _grid(grid_table, params)
    duration = _duration(table["duration"])
    chunk_size = _integer("chunk_size", table.get("chunk_size", DEFAULT_CHUNK_SIZE),
                          f"an integer in [1, {MAX_CHUNK_SIZE}]",
                          lambda x: 1 <= x <= MAX_CHUNK_SIZE)
    shard = _shard("shard", table["shard"]) if "shard" in table else None
    n_members = math.prod(len(values) for values in axes.values())
    _check_memory(n_members, chunk_size, duration)
    stem = Path(path).stem
    store = _store(table.get("store"), f"{stem}_store")
    netcdf = _output("netcdf", table.get("netcdf", f"{stem}.nc"), "netcdf")
    csv_path = _output("csv", table.get("csv", f"{stem}.csv"), "csv")
    for key, file in (("netcdf", netcdf), ("csv", csv_path)):
        if Path(os.path.abspath(store)) in Path(os.path.abspath(file)).parents:
            raise UsageError(f"{key}: {str(file)!r} is inside the store {str(store)!r}; give "
                             "a path outside it")
    if os.path.abspath(netcdf) == os.path.abspath(csv_path):
        raise UsageError(f"csv: {str(csv_path)!r} is also the netcdf file; give another name")
    metadata = {"duration": duration, "chunk_size": chunk_size,
                **{f"grid.{name}": values for name, values in axes.items()},
                **{f"params.{name}": value for name, value in
                   sorted(table.get("params", {}).items())}}
    return Scenario(axes=axes, base=params, duration=duration, chunk_size=chunk_size,
                    store=store, netcdf=netcdf, csv=csv_path, shard=shard, metadata=metadata)


def output_units() -> dict:
    """The unit of each output column: ``shimmy_member.units`` (the indicators' units from
    ``memjax.models.shimmy.INDICATOR_UNITS``), then the run flags (:data:`FLAG_UNITS`)."""
    from ..models.shimmy import shimmy_member

    return {**shimmy_member.units, **FLAG_UNITS}


def _csv_text(ds, dims) -> str:
    from ..models.shimmy import ISO8608_GQ

    letters = list(ISO8608_GQ)
    units = output_units()
    flat = ds.stack(member=dims)
    outputs = [name for name in units if name in ds.data_vars]
    outputs += sorted(set(ds.data_vars) - set(outputs))
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow([f"{name} [{GRID_KEYS[name][0]}]" for name in dims]
                    + [f"{name} [{units.get(name, '-')}]" for name in outputs])
    columns = {name: flat[name].values for name in (*dims, *outputs)}
    for j in range(flat.sizes["member"]):
        row = []
        for name in dims:
            value = columns[name][j]
            row.append(letters[int(value)] if name == "road_class" else repr(value.item()))
        for name in outputs:
            value = columns[name][j].item()
            row.append(str(value).lower() if isinstance(value, bool) else repr(value))
        writer.writerow(row)
    return buffer.getvalue()


def sweep(args) -> int:
    import numpy as np

    from ..models.shimmy import shimmy_member
    from ..studies import Grid, StoreBusy, StoreMismatch, run_sweep
    from ..studies.internal import atomic_write

    try:
        scenario = read_scenario(args.scenario)
    except UsageError as exc:
        raise UsageError(f"{args.scenario}: {exc}") from None
    shard = args.shard if args.shard is not None else scenario.shard
    if args.overwrite and shard is not None:
        raise UsageError("--overwrite: not with a shard (it would discard the chunks of the "
                         "other tasks); run it once without a shard, or name a new store")
    axes = {name: np.asarray(values, dtype=np.int64 if name in ("seed", "road_class")
                             else np.float64) for name, values in scenario.axes.items()}
    fn = functools.partial(shimmy_member, duration=scenario.duration, base=scenario.base)
    start = time.perf_counter()
    try:
        ds = run_sweep(fn, Grid(**axes), chunk_size=scenario.chunk_size, store=scenario.store,
                       progress=not args.no_progress, shard=shard,
                       overwrite=args.overwrite, metadata=scenario.metadata)
    except (StoreBusy, StoreMismatch) as exc:
        hint = str(exc).replace("run_sweep(..., overwrite=True), memjax sweep --overwrite",
                                "memjax sweep --overwrite")
        raise UsageError(f"store: {hint}") from None
    elapsed = time.perf_counter() - start
    if ds is None:
        print(f"memjax sweep: shard {shard[0]}/{shard[1]} done in {elapsed:.0f} s; its chunks "
              f"are in {scenario.store}; the sweep is not complete yet: the last task to "
              "finish, or a run without a shard, assembles it")
        return 0
    units = output_units()
    for name in ds.data_vars:
        if name in units:
            ds[name].attrs["units"] = units[name]
    for name in ds.dims:
        ds[name].attrs["units"] = GRID_KEYS[name][0]
    if "road_class" in ds.dims:
        ds["road_class"].attrs["long_name"] = "ISO 8608 road class index (0 = A, ..., 7 = H)"
    ds.attrs["duration_s"] = scenario.duration
    ds.attrs["created_by"] = "memjax sweep"
    for file in (scenario.netcdf, scenario.csv):
        file.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(scenario.netcdf, lambda tmp: ds.to_netcdf(tmp, engine="h5netcdf"))
    text = _csv_text(ds, list(scenario.axes))
    atomic_write(scenario.csv, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    n, failed, devices = ds.attrs["n_chunks"], int(ds["failed"].sum()), ds.attrs["n_devices"]
    print(f"memjax sweep: {int(np.prod(list(ds.sizes.values())))} members ({failed} failed) "
          f"in {n} chunks ({ds.attrs['chunks_loaded']} from the store) on {devices} "
          f"device{'s' if devices != 1 else ''}, {elapsed:.0f} s; files:\n  {scenario.netcdf}\n"
          f"  {scenario.csv}\n  {scenario.store} (the chunks; delete it when done)")
    print(f"memjax sweep: {ds.attrs['failures']}")
    return 0


def add_parser(subparsers) -> None:
    """Add ``memjax sweep`` to the subcommands."""
    p = subparsers.add_parser(
        "sweep", help="a sweep of the shimmy model from a TOML scenario file",
        description="Run a random-road sweep of the shimmy model (load, speed, ISO 8608 road "
        "class, seed, mem-inerter geometry) described by a TOML file; write a NetCDF file and "
        "a CSV summary (one row per member). Finished chunks are kept in the store: running "
        "the same command again resumes. Format: docs/command_line.md.")
    p.add_argument("scenario", type=Path, help="the scenario file (TOML)")
    p.add_argument("--shard", type=shard_argument, default=None, metavar="I/N",
                   help="compute only task I's share of a job array of N tasks (overrides "
                   "the file's 'shard'), e.g. --shard $SLURM_ARRAY_TASK_ID/8")
    p.add_argument("--overwrite", action="store_true",
                   help="if the store holds the chunks of another sweep (another scenario), "
                   "discard them and start over instead of refusing")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=sweep)
