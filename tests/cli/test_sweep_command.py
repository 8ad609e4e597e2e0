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
           "peak_stroke", "liftoff_L", "liftoff_R", "t_final", "status", "failed")


def test_example_runs_and_writes_both_files(tmp_path, memjax_cli):
    shutil.copy(EXAMPLE, tmp_path / "scenario.toml")
    out = memjax_cli("sweep", "scenario.toml", "--no-progress", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "8 members (0 failed)" in out.stdout and "(0 from the store)" in out.stdout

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
                          "duration: must be a number of seconds > 0"),
    "duration not on the road grid": (
        _replace("duration = 0.5", "duration = 2.5004"),
        "a multiple of 0.001 s (the road and save grid) (got 2.5004"),
    "road class Z": (_replace('["B"]', '["Z"]'),
                     "grid.road_class: must be ISO 8608 class letters 'A'..'H'"),
    "duration as a string": (_replace("duration = 0.5", 'duration = "0.5"'),
                             "duration: must be a number of seconds > 0"),
    "float seed": (_replace("seed = [0]", "seed = [0.5]"), "grid.seed: must be integers >= 0"),
    "load out of range": (_replace("load = [0.0]", "load = [0.0, 1.5]"),
                          "grid.load: must be numbers in [0, 1]"),
    "speed as a table": (_replace("speed = [10.0]", "speed = {v = 10.0}"),
                         "grid.speed: must be numbers > 0"),
    "chunk size 0": (_replace("chunk_size = 2", "chunk_size = 0"),
                     "chunk_size: must be an integer >= 1 (got 0"),
    "negative stiffness": (_replace("c4 = 4500.0", "k1 = -1.0"), "params: ShimmyParams: k1"),
    "boolean flag as a number": (_replace("c4 = 4500.0", "independent_tracks = 1"),
                                 "params.independent_tracks: must be true or false"),
    "impossible geometry": (_replace("seed = [0]", "seed = [0]\nd = [0.06]"),
                            "FluidMemInerter: d must satisfy 0 < d < D"),
    "bad shard": (_replace("csv = ", "shard = [2, 2]\ncsv = "), "shard: must be [i, n]"),
    "no grid": (VALID[:VALID.index("[grid]")], "grid: missing"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_scenario_is_one_line_and_exit_2(case, tmp_path, memjax_cli):
    text, needle = BAD[case]
    (tmp_path / "bad.toml").write_text(text)
    out = memjax_cli("sweep", "bad.toml", cwd=tmp_path)
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("memjax sweep: error: bad.toml: "), lines[0]
    assert needle in lines[0], lines[0]
    assert not (tmp_path / "store").exists()  # found before anything was computed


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
