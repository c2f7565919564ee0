"""The small things users trip over: version, help that keeps its brackets, choices and ranges
checked by the parser, one read for replay + export, the spawn fallback's name, and an export
that says its units and reads the same from CSV and Parquet."""

from __future__ import annotations

import csv
import importlib.metadata
import re

import numpy as np
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

from mavframes.config import WIND_SOURCE_CHOICES
from mavframes.sim.plan import PLANS

from support.cli import mavframes


def test_version():
    r = mavframes("--version")
    assert r.returncode == 0
    assert r.stdout.strip() == f"mavframes {importlib.metadata.version('mavframes')}"


def _help(*command: str) -> str:
    """A command's help with its line wrapping undone."""
    return " ".join(mavframes(*command, "--help").stdout.split())


def test_help_keeps_units_and_section_names():
    sim = _help("simulate")
    assert "Flight time [s]" in sim and "Wind speed [m/s]" in sim
    assert "[deg, 0 = north]" in sim
    live = _help("live")
    assert "Stop after this long [s]" in live
    assert "[link]" in live and "[align]" in live and "[align]" in _help("replay")


def test_choices_are_listed_and_checked():
    replay = _help("replay")
    assert "|".join(WIND_SOURCE_CHOICES) in replay
    sim = _help("simulate")
    assert "|".join(PLANS) in sim
    for args in (("export", "x.tlog", "--wind-source", "wind"), ("simulate", "--plan", "loop")):
        r = mavframes(*args)
        assert r.returncode == 2 and "Invalid value" in r.stderr, r.stderr
        assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "args",
    [
        ("simulate", "--wind-from", "400"),
        ("simulate", "--wind-speed", "-1"),
        ("simulate", "--duration", "0"),
        ("simulate", "--sysid", "0"),
        ("simulate", "--sysid", "256"),
        ("replay", "x.tlog", "--speed", "-2"),
        ("live", "udpin:127.0.0.1:1", "--max-vehicles", "0"),
        ("live", "udpin:127.0.0.1:1", "--baud", "0"),
    ],
)
def test_numeric_ranges_are_checked_by_the_parser(args):
    r = mavframes(*args)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert "not in the range" in r.stderr or "Invalid value" in r.stderr, r.stderr


def test_replay_with_export_reads_the_log_once(sim_log, tmp_path, monkeypatch):
    """``replay --export`` records and exports the same tables from one read of the log."""
    import mavframes.pipeline as pipeline
    from mavframes.cli import main

    path, _ = sim_log
    reads = []
    real = pipeline.read_log

    def counted(*args, **kwargs):
        reads.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "read_log", counted)
    out = tmp_path / "t.parquet"
    with pytest.raises(SystemExit) as done:
        main(["replay", str(path), "--rrd", str(tmp_path / "r.rrd"), "--export", str(out)])
    assert done.value.code in (0, None)
    assert len(reads) == 1
    separate = tmp_path / "separate.parquet"
    assert mavframes("export", path, "--out", separate).returncode == 0
    a, b = pq.read_table(out), pq.read_table(separate)
    assert a.schema == b.schema and a.num_rows == b.num_rows
    for name in a.column_names:  # NaN equal to NaN (pyarrow's equals says NaN != NaN)
        x, y = a[name].to_numpy(zero_copy_only=False), b[name].to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x.tolist() == y.tolist(), name


def test_spawn_without_a_display_records_to_the_log_name(sim_log, tmp_path):
    path, _ = sim_log
    r = mavframes(
        "replay", path, "--spawn", cwd=tmp_path, env={"DISPLAY": None, "WAYLAND_DISPLAY": None}
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / f"{path.stem}.rrd").is_file()
    assert [p.name for p in tmp_path.iterdir()] == [f"{path.stem}.rrd"]  # no dated file
    assert f"{path.stem}.rrd" in r.stderr


def test_export_units_and_the_same_table_in_csv_and_parquet(sim_log, tmp_path):
    path, _ = sim_log
    pq_path, csv_path = tmp_path / "t.parquet", tmp_path / "t.csv"
    assert mavframes("export", path, "--out", pq_path).returncode == 0
    assert mavframes("export", path, "--out", csv_path).returncode == 0
    schema = pq.read_schema(pq_path)
    meta = {f.name: {k.decode(): v.decode() for k, v in (f.metadata or {}).items()} for f in schema}
    assert meta["alpha_deg"] == {"unit": "deg", "frame": "body"}
    assert meta["airspeed_mps"]["unit"] == "m/s"
    assert meta["time_boot_s"] == {"unit": "s"}
    assert meta["vn_mps"] == {"unit": "m/s", "frame": "NED"}
    assert meta["wind_n_mps"]["frame"] == "NED" and meta["u_mps"]["frame"] == "body"
    assert meta["sysid"] == {}
    from mavframes.sinks.registry import OUTPUT_COLUMNS

    for c in OUTPUT_COLUMNS:  # every column says what the registry says
        assert meta[c.name].get("unit", "") == c.unit and meta[c.name].get("frame", "") == c.frame
    # `undefined`: the same words in both, with a word (not an empty field) where nothing is.
    p = pq.read_table(pq_path)
    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    undefined = [r["undefined"] for r in rows]
    assert undefined == p["undefined"].to_pylist()
    assert "" not in undefined and "none" in undefined
    assert pacsv.read_csv(csv_path)["undefined"].to_pylist() == undefined
    # CSV numbers: at most 6 decimals (never the 17 digits of a binary double's full repr).
    number = re.compile(r"^-?\d+(\.(\d+))?(e-?\d+)?$")
    for r in rows[:: max(len(rows) // 50, 1)]:
        for v in r.values():
            m = number.match(v)
            if m and m.group(2):
                assert len(m.group(2)) <= 6, v
    np.testing.assert_allclose(
        [float(r["time_unix_s"]) for r in rows], p["time_unix_s"].to_numpy(), rtol=0, atol=5e-7
    )
