"""``memjax sweep scenario.toml`` through the command's real entry point: the shipped example
runs and writes the NetCDF file and the CSV summary; a second run resumes from the store; every
mistake in the file ends with one line naming the key and what it may be, and exit code 2."""

import csv
import shutil
from pathlib import Path

import numpy as np
import pytest
import xarray as xr

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "shimmy_sweep.toml"
OUTPUTS = ("BA", "SWS_L", "SWS_R", "DTL_L", "DTL_R", "theta1", "theta2", "theta3", "BRAA",
           "peak_stroke", "lowest_stroke", "liftoff_L", "liftoff_R", "t_final", "status", "failed")


def test_example_runs_and_writes_both_files(tmp_path, memjax_cli):
    shutil.copy(EXAMPLE, tmp_path / "scenario.toml")
    out = memjax_cli("sweep", "scenario.toml", "--no-progress", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "8 members (0 failed)" in out.stdout and "(0 from the store)" in out.stdout
    assert out.stdout.splitlines()[-1] == "memjax sweep: 0 of 8 members failed"

    ds = xr.open_dataset(tmp_path / "shimmy_sweep.nc", engine="h5netcdf").load()
    assert dict(ds.sizes) == {"load": 2, "speed": 2, "road_class": 1, "seed": 2}
    assert ds["road_class"].values.tolist() == [1]  # "B" is ISO 8608 class index 1
    assert ds["BA"].attrs["units"] == "m/s^2" and ds["DTL_L"].attrs["units"] == "kN"
    assert np.all(ds["status"].values == 0) and not ds["failed"].values.any()
    np.testing.assert_array_equal(ds["t_final"].values, 2.0)  # the file's duration

    with open(tmp_path / "shimmy_sweep.csv", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    assert header[:4] == ["load [-]", "speed [m/s]", "road_class [ISO 8608]", "seed [-]"]
    assert header[4:] == [f"{name} [{ds[name].attrs.get('units', '-')}]" for name in OUTPUTS]
    assert len(body) == 8
    flat = ds.stack(member=("load", "speed", "road_class", "seed"))
    for j, row in enumerate(body):  # row-major over the grid, as the NetCDF file
        assert row[:4] == [repr(float(flat["load"][j])), repr(float(flat["speed"][j])), "B",
                           str(int(flat["seed"][j]))]
        for name, text in zip(OUTPUTS, row[4:]):
            value = flat[name].values[j]
            expected = str(bool(value)).lower() if name == "failed" else repr(value.item())
            assert text == expected, (j, name)

    # The same command again computes nothing: every chunk comes from the store.
    again = memjax_cli("sweep", "scenario.toml", "--no-progress", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert "in 2 chunks (2 from the store)" in again.stdout
    resumed = xr.open_dataset(tmp_path / "shimmy_sweep.nc", engine="h5netcdf").load()
    assert resumed.attrs["chunks_loaded"] == 2 and resumed.attrs["chunks_computed"] == 0
    xr.testing.assert_equal(resumed, ds)  # exact values; only the chunk counts differ


VALID = """\
duration = 0.5
chunk_size = 2
store = "store"
netcdf = "out.nc"
csv = "out.csv"

[grid]
load = [0.0]
speed = [10.0]
road_class = ["B"]
seed = [0]

[params]
c4 = 4500.0
"""


def _replace(old, new):
    assert old in VALID
    return VALID.replace(old, new)


BAD = {
    "malformed TOML": (_replace("duration = 0.5", "duration = "), "not valid TOML"),
    "unknown key": (_replace("chunk_size", "chunk_sise"),
                    "chunk_sise: unknown key; allowed: duration, chunk_size"),
    "unknown grid key": (_replace("speed =", "sped ="), "grid.sped: unknown key; allowed:"),
    "unknown params key": (_replace("c4 =", "c44 ="), "params.c44: unknown key; allowed:"),
    "negative duration": (_replace("duration = 0.5", "duration = -2.0"),
                          "duration: must be a number of seconds in (0, 3600]"),
    "duration not on the road grid": (
        _replace("duration = 0.5", "duration = 2.5004"),
        "a multiple of 0.001 s (the road and save grid) (got 2.5004"),
    "road class Z": (_replace('["B"]', '["Z"]'),
                     "grid.road_class: must be ISO 8608 class letters 'A'..'H'"),
    "duration as a string": (_replace("duration = 0.5", 'duration = "0.5"'),
                             "duration: must be a number of seconds in (0, 3600]"),
    "float seed": (_replace("seed = [0]", "seed = [0.5]"),
                   "grid.seed: must be integers in [0, 2147483647]"),
    "load out of range": (_replace("load = [0.0]", "load = [0.0, 1.5]"),
                          "grid.load: must be numbers in [0, 1]"),
    "speed as a table": (_replace("speed = [10.0]", "speed = {v = 10.0}"),
                         "grid.speed: must be numbers in (0, 100]"),
    "chunk size 0": (_replace("chunk_size = 2", "chunk_size = 0"),
                     "chunk_size: must be an integer in [1, 100000] (got 0"),
    "negative stiffness": (_replace("c4 = 4500.0", "k1 = -1.0"), "params: ShimmyParams: k1"),
    "boolean flag as a number": (_replace("c4 = 4500.0", "independent_tracks = 1"),
                                 "params.independent_tracks: must be true or false"),
    "impossible geometry": (_replace("seed = [0]", "seed = [0]\nd = [0.06]"),
                            "FluidMemInerter: d must satisfy 0 < d < D"),
    "bad shard": (_replace("csv = ", "shard = [2, 2]\ncsv = "), "shard: must be [i, n]"),
    "no grid": (VALID[:VALID.index("[grid]")], "grid: missing"),
    # Physical inputs outside their documented ranges.
    "speed 1e12": (_replace("speed = [10.0]", "speed = [1e12]"),
                   "grid.speed: must be numbers in (0, 100] (got 1000000000000.0"),
    "speed 0": (_replace("speed = [10.0]", "speed = [0.0]"), "grid.speed: must be numbers in"),
    "sprung mass 1e5 kg": (_replace("load = [0.0]", "m_b = [1e5]"),
                           "grid.m_b: must be numbers in (0, 10000]"),
    "G_q beyond class H": (_replace('road_class = ["B"]', "gq = [2.0]"),
                           "grid.gq: must be numbers in (0, 1]"),
    "seed 2**31": (_replace("seed = [0]", "seed = [2147483648]"),
                   "grid.seed: must be integers in [0, 2147483647]"),
    "piston 2 m": (_replace("seed = [0]", "seed = [0]\nD = [2.0]"),
                   "grid.D: must be numbers in (0, 1]"),
    "fluid density 1e6": (_replace("seed = [0]", "seed = [0]\nrho = [1e6]"),
                          "grid.rho: must be numbers in (0, 20000]"),
    "duration 1e9": (_replace("duration = 0.5", "duration = 1e9"),
                     "duration: must be a number of seconds in (0, 3600]"),
    "duration 3601": (_replace("duration = 0.5", "duration = 3601.0"),
                      "duration: must be a number of seconds in (0, 3600]"),
    "chunk size 1e9": (_replace("chunk_size = 2", "chunk_size = 1000000000"),
                       "chunk_size: must be an integer in [1, 100000] (got 1000000000"),
    "chunk size true": (_replace("chunk_size = 2", "chunk_size = true"),
                        "chunk_size: must be an integer in [1, 100000] (got True"),
    "memory of a chunk": (_replace("duration = 0.5", "duration = 3600.0").replace(
        "chunk_size = 2", "chunk_size = 100000"), "chunk_size: the sweep needs about"),
    # Output paths checked before anything is created.
    "store under /proc": (_replace('store = "store"', 'store = "/proc/x/store"'),
                          "store: '/proc/x/store' cannot be created"),
    "store an existing file": (_replace('store = "store"', 'store = "afile"'),
                               "store: 'afile' is an existing file, not a folder"),
    "store a folder of other files": (_replace('store = "store"', 'store = "afolder"'),
                                      "store: 'afolder' is a folder of other files"),
    "netcdf an unrelated file": (_replace('netcdf = "out.nc"', 'netcdf = "afile"'),
                                 "netcdf: 'afile' exists and is not a NetCDF file"),
    "csv an unrelated file": (_replace('csv = "out.csv"', 'csv = "afile"'),
                              "csv: 'afile' exists and is not a CSV file of memjax sweep"),
    "netcdf a folder": (_replace('netcdf = "out.nc"', 'netcdf = "afolder"'),
                        "netcdf: 'afolder' is a folder; give a file name"),
    "netcdf under a file": (_replace('netcdf = "out.nc"', 'netcdf = "afile/out.nc"'),
                            "netcdf: 'afile/out.nc' cannot be created: "),
    "csv under /proc": (_replace('csv = "out.csv"', 'csv = "/proc/x/out.csv"'),
                        "csv: '/proc/x/out.csv' cannot be created"),
    "netcdf inside the store": (_replace('netcdf = "out.nc"', 'netcdf = "store/out.nc"'),
                                "netcdf: 'store/out.nc' is inside the store 'store'"),
    "csv is the netcdf file": (_replace('csv = "out.csv"', 'csv = "out.nc"'),
                               "csv: 'out.nc' is also the netcdf file"),
}


def _tree(folder):
    """Every path under `folder` with its content (files) or None (folders)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def _workspace(tmp_path, text):
    """A folder with the scenario and an unrelated file and folder a user might have there."""
    (tmp_path / "bad.toml").write_text(text)
    (tmp_path / "afile").write_text("my notes, not a sweep's output\n")
    (tmp_path / "afolder").mkdir()
    (tmp_path / "afolder" / "data.txt").write_text("mine\n")
    return _tree(tmp_path)


@pytest.mark.bad_input
@pytest.mark.parametrize("case", list(BAD))
def test_bad_scenario_is_one_line_and_exit_2(case, tmp_path, monkeypatch, capsys):
    """Through the command's entry point (memjax.cli.main) in this process: exit 2, one line
    naming the key, and the folder exactly as it was (nothing created, nothing overwritten)."""
    from memjax.cli import main

    text, needle = BAD[case]
    before = _workspace(tmp_path, text)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MEMJAX_CACHE_DIR", "off")
    assert main(["sweep", "bad.toml", "--no-progress"]) == 2
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("memjax sweep: error: bad.toml: "), lines[0]
    assert needle in lines[0], lines[0]
    assert _tree(tmp_path) == before  # found before anything was created or computed


@pytest.mark.bad_input
@pytest.mark.parametrize("key", ["grid", "duration", "chunk_size"])
def test_sweep_larger_than_memory_is_refused_naming_the_key(key, tmp_path, monkeypatch, capsys):
    """The memory estimate (members x road samples x bytes) names the key to change: with
    1 MiB available, a long duration, a large chunk or a large grid each exceeds it."""
    import memjax.cli._sweep as sweep_command
    from memjax.cli import main

    text = {"duration": _replace("duration = 0.5", "duration = 60.0"),
            "chunk_size": _replace("chunk_size = 2", "chunk_size = 1000"),
            "grid": _replace("seed = [0]", f"seed = {list(range(2000))}")}[key]
    before = _workspace(tmp_path, text)
    monkeypatch.setattr(sweep_command, "_available_memory", lambda: 2**20)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MEMJAX_CACHE_DIR", "off")
    assert main(["sweep", "bad.toml"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and f"bad.toml: {key}: the sweep needs about" in lines[0], lines
    assert "more than the 0.000977 GiB available" in lines[0], lines[0]
    assert _tree(tmp_path) == before


@pytest.mark.bad_input
@pytest.mark.parametrize("case", ["speed 1e12", "store under /proc", "netcdf an unrelated file"])
def test_bad_scenario_through_the_executable(case, tmp_path, memjax_cli):
    """The same as a user runs it (a fresh ``python -m memjax.cli`` process)."""
    text, needle = BAD[case]
    before = _workspace(tmp_path, text)
    out = memjax_cli("sweep", "bad.toml", cwd=tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and needle in lines[0], out.stderr
    assert _tree(tmp_path) == before


def test_store_of_another_sweep_is_refused_and_kept(tmp_path, memjax_cli):
    (tmp_path / "ok.toml").write_text(VALID)
    store = tmp_path / "store"
    store.mkdir()
    manifest = '{"format": 1, "fingerprint": "another sweep", "chunk_size": 2}'
    (store / "manifest.json").write_text(manifest)
    (store / "chunk_000000.npz").write_bytes(b"a finished chunk of that sweep")
    out = memjax_cli("sweep", "ok.toml", cwd=tmp_path)
    assert out.returncode == 2
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "store: the store" in lines[0] and "holds another sweep" in \
        lines[0], out.stderr
    assert (store / "manifest.json").read_text() == manifest
    assert (store / "chunk_000000.npz").read_bytes() == b"a finished chunk of that sweep"


@pytest.mark.bad_input
@pytest.mark.parametrize("shard", [["--shard", "0/2"], []], ids=["option", "file"])
def test_overwrite_with_a_shard_is_refused(shard, tmp_path, monkeypatch, capsys):
    """--overwrite would discard the other tasks' chunks: refused with a shard from the
    command line or from the file, before anything is created."""
    from memjax.cli import main

    text = VALID if shard else _replace("csv = ", "shard = [0, 2]\ncsv = ")
    before = _workspace(tmp_path, text)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MEMJAX_CACHE_DIR", "off")
    assert main(["sweep", "bad.toml", "--overwrite", *shard]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["memjax sweep: error: --overwrite: not with a shard (it would discard the "
                     "chunks of the other tasks); run it once without a shard, or name a new "
                     "store"], lines
    assert _tree(tmp_path) == before


@pytest.mark.slow
@pytest.mark.fault
def test_changed_scenario_on_an_existing_store_is_refused(tmp_path, memjax_cli):
    """A store filled with duration 0.5 answers neither duration 1.0 nor another [params]
    value: one line naming the key, exit 2, the store untouched; --overwrite starts over,
    and the NetCDF's t_final is then the new duration."""
    (tmp_path / "s.toml").write_text(VALID)
    first = memjax_cli("sweep", "s.toml", "--no-progress", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    store = tmp_path / "store"
    before = {p.name: p.read_bytes() for p in store.iterdir()}
    for old, new, needle in (
            ("duration = 0.5", "duration = 1.0", "scenario key duration (stored 0.5, now 1.0)"),
            ("c4 = 4500.0", "c4 = 9000.0", "scenario key params.c4 (stored 4500.0, now 9000.0)")):
        (tmp_path / "s.toml").write_text(_replace(old, new))
        out = memjax_cli("sweep", "s.toml", "--no-progress", cwd=tmp_path)
        assert out.returncode == 2, (out.stdout, out.stderr)
        lines = out.stderr.strip().splitlines()
        assert len(lines) == 1 and needle in lines[0], out.stderr
        assert "memjax sweep --overwrite" in lines[0]
        assert {p.name: p.read_bytes() for p in store.iterdir()} == before
    (tmp_path / "s.toml").write_text(_replace("duration = 0.5", "duration = 1.0"))
    out = memjax_cli("sweep", "s.toml", "--no-progress", "--overwrite", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "(0 from the store)" in out.stdout
    ds = xr.open_dataset(tmp_path / "out.nc", engine="h5netcdf").load()
    assert ds.attrs["duration_s"] == 1.0 and ds["t_final"].values.tolist() == [[[[1.0]]]]


def test_missing_file_and_bad_shard_option(tmp_path, memjax_cli):
    out = memjax_cli("sweep", "nowhere.toml", cwd=tmp_path)
    assert out.returncode == 2
    assert out.stderr.strip() == ("memjax sweep: error: nowhere.toml: cannot read the file "
                                  "(No such file or directory)")
    (tmp_path / "ok.toml").write_text(VALID)
    out = memjax_cli("sweep", "ok.toml", "--shard", "3/2", cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.splitlines()[-1] == ("memjax sweep: error: argument --shard: must be I/N "
                                           "with integers N >= 1 and 0 <= I < N (got '3/2')")


def test_job_array_tasks_then_the_last_one_writes_the_files(tmp_path, memjax_cli):
    """Two tasks of a job array (--shard I/N) on one store: the first stores its chunk and
    says the sweep is incomplete; the second completes it and writes both files."""
    text = _replace("speed = [10.0]", "speed = [10.0, 20.0]")
    (tmp_path / "s.toml").write_text(text.replace("chunk_size = 2", "chunk_size = 1"))
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=1", "EQX_ON_ERROR": "nan"}
    first = memjax_cli("sweep", "s.toml", "--shard", "1/2", "--no-progress", cwd=tmp_path,
                       **env)
    assert first.returncode == 0, first.stderr
    assert "shard 1/2 done" in first.stdout and "not complete yet" in first.stdout
    assert sorted(p.name for p in (tmp_path / "store").glob("chunk_*")) == ["chunk_000001.npz"]
    assert not (tmp_path / "out.nc").exists()
    second = memjax_cli("sweep", "s.toml", "--shard", "0/2", "--no-progress", cwd=tmp_path,
                        **env)
    assert second.returncode == 0, second.stderr
    assert "2 members (0 failed) in 2 chunks (1 from the store) on 1 device," in second.stdout
    ds = xr.open_dataset(tmp_path / "out.nc", engine="h5netcdf").load()
    assert ds["speed"].values.tolist() == [10.0, 20.0] and np.all(ds["status"].values == 0)
    assert len((tmp_path / "out.csv").read_text().splitlines()) == 3
