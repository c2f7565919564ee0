"""What every command shares: the version, help (its own, with an example, units and choices),
the parser's checks, bad input as one line and exit 2, settings files, time ranges and a clock
out of range."""

from __future__ import annotations

import importlib.metadata
import struct

import numpy as np
import pyarrow.parquet as pq
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.config import WIND_SOURCE_CHOICES
from mavframes.sim.plan import PLANS

from support.cli import json_of, mavframes, one_line_error


@pytest.mark.parametrize(
    "command", ["live", "replay", "export", "info", "batch", "simulate", "demo"]
)
def test_every_command_has_help_with_an_example(command):
    """Each command's own help (its module is loaded only when it is asked for)."""
    r = mavframes(command, "--help")
    assert r.returncode == 0
    assert f"Usage: mavframes {command} [OPTIONS]" in r.stdout
    assert "Example" in r.stdout and f"mavframes {command}" in r.stdout


def test_bad_tlogs_are_one_line_errors_with_status_2(tmp_path):
    assert "no such file" in one_line_error(mavframes("replay", tmp_path / "missing.tlog"))
    empty = tmp_path / "empty.tlog"
    empty.write_bytes(b"")
    assert "empty" in one_line_error(mavframes("info", empty)).lower()
    text = tmp_path / "notes.tlog"
    text.write_text("this is a flight report, not a telemetry log\n" * 20)
    msg = one_line_error(mavframes("export", text, "--out", tmp_path / "x.parquet"))
    assert "offset" in msg
    assert not (tmp_path / "x.parquet").exists()
    assert "--speed" in one_line_error(mavframes("replay", text, "--speed", "0"))


def test_config_file_is_read_and_unknown_keys_are_named(sim_log, tmp_path):
    path, _ = sim_log
    cfg = tmp_path / "strict.toml"
    cfg.write_text("[derive]\nmin_airspeed_mps = 30.0\n")  # above the flight's 22 m/s
    out = tmp_path / "strict.parquet"
    assert mavframes("export", path, "--out", out, "--config", cfg).returncode == 0
    assert np.isnan(pq.read_table(out).column("alpha_deg").to_numpy()).all()
    bad = tmp_path / "bad.toml"
    bad.write_text("[derive]\nmin_airspeed = 3.0\n")
    assert "derive.min_airspeed" in one_line_error(mavframes("info", path, "--config", bad))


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


def test_help_lists_every_command_though_they_are_loaded_on_demand():
    from mavframes.cli import COMMANDS

    assert set(COMMANDS) == {"replay", "live", "export", "info", "batch", "simulate", "demo"}
    listed = mavframes("--help", env={"COLUMNS": "200"}).stdout
    rows = [line.split()[0] for line in listed.split("Commands:")[1].splitlines() if line.strip()]
    assert rows == list(COMMANDS)
    typo = mavframes("inf")
    assert typo.returncode == 2 and "No such command 'inf'. Did you mean 'info'?" in typo.stderr


def test_start_and_end_cut_every_file_command(tmp_path, sim_log):
    path, _ = sim_log
    out = tmp_path / "cut.parquet"
    r = mavframes("export", path, "--out", out, "--start", "10", "--end", "20")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out).column("time_unix_s").to_numpy()
    full = tmp_path / "full.parquet"
    assert mavframes("export", path, "--out", full).returncode == 0
    tf = pq.read_table(full).column("time_unix_s").to_numpy()
    first = json_of(mavframes("info", path, "--json"))["logs"][0]["t_first_unix_s"]
    inside = tf[(tf >= first + 10) & (tf <= first + 20)]
    np.testing.assert_array_equal(t, inside)
    assert 90 <= len(t) <= 101  # 10 Hz attitude for 10 s
    doc = json_of(mavframes("info", path, "--json", "--start", "10", "--end", "20"))["logs"][0]
    assert doc["range_s"] == [10.0, 20.0] and doc["duration_s"] == pytest.approx(10, abs=0.2)
    rrd = tmp_path / "cut.rrd"
    assert mavframes("replay", path, "--rrd", rrd, "--start", "10", "--end", "20").returncode == 0
    assert rrd.is_file()
    bad = mavframes("export", path, "--out", tmp_path / "b.csv", "--start", "30", "--end", "20")
    assert bad.returncode == 2 and "--end (20 s) must be after --start (30 s)" in bad.stderr
    empty = mavframes("info", path, "--start", "5000")
    assert empty.returncode == 2 and "no data from 5000-end s" in empty.stderr


def test_out_of_range_timestamps_through_the_commands(tmp_path):
    link = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for i in range(300):
        for m in (
            mav2.MAVLink_attitude_message(i * 100, 0.0, 0.05, 1.0, 0, 0, 0),
            mav2.MAVLink_global_position_int_message(i * 100, 1, 1, 500_000, 0, 2000, 0, 0, 9000),
        ):
            out += struct.pack(">Q", 10**19) + m.pack(link)
    path = tmp_path / "bogus_clock.tlog"
    path.write_bytes(bytes(out))
    table = tmp_path / "bogus.parquet"
    r = mavframes("export", path, "--out", table)
    assert r.returncode == 0, r.stderr
    t = pq.read_table(table)
    assert t.num_rows == 300 and "boot clock" in r.stdout
    np.testing.assert_allclose(np.diff(t.column("time_unix_s").to_numpy()), 0.1, atol=1e-9)
    hud_only = bytearray()
    for _ in range(300):
        m = mav2.MAVLink_vfr_hud_message(20.0, 21.0, 90, 45, 100.0, 0)
        hud_only += struct.pack(">Q", 10**19) + m.pack(link)
    bad = tmp_path / "no_clock.tlog"
    bad.write_bytes(bytes(hud_only))
    r = mavframes("replay", bad, "--rrd", tmp_path / "x.rrd")
    assert r.returncode == 2 and "cannot be placed in time" in r.stderr
    assert not (tmp_path / "x.rrd").exists()
