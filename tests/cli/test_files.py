"""Several logs per command, time ranges, the flight's story, damage per sender, info as JSON,
info without Rerun."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.dialect import layouts
from mavframes.sinks.export import COLUMNS

from support.cli import mavframes
from support.rrd import Recording

T0_US = 1_700_000_000_000_000
PLANE_MODES = {v: k for k, v in mavutil.mode_mapping_apm.items()}  # name -> custom_mode


def _json(r) -> dict:
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _mode_log(path, plan, n=600):
    """A plane flying at 10 Hz for n/10 s; its HEARTBEAT (1 Hz) in mode ``plan(t_s)``."""
    link = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    out = bytearray()
    for i in range(n):
        t_us = T0_US + i * 100_000
        msgs = [mav2.MAVLink_attitude_message(i * 100, 0.0, 0.05, 1.0, 0, 0, 0)]
        msgs.append(mav2.MAVLink_global_position_int_message(
            i * 100, 473_977_000 + 50 * i, 85_455_000, 500_000 + 40 * i, 40 * i, 2000, 0, -40, 9000
        ))  # fmt: skip
        if i % 10 == 0:
            armed = mav2.MAV_MODE_FLAG_SAFETY_ARMED if i >= 100 else 0
            msgs.append(mav2.MAVLink_heartbeat_message(
                mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                mav2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed, PLANE_MODES[plan(i / 10)], 4, 3,
            ))  # fmt: skip
        if i == 3:
            msgs.append(mav2.MAVLink_statustext_message(6, b"ArduPlane V4.5.7 (1b2c3d4e)"))
        for m in msgs:
            out += struct.pack(">Q", t_us) + m.pack(link)
    path.write_bytes(bytes(out))
    return path


def _plan(t_s: float) -> str:
    return "MANUAL" if t_s < 20 else ("AUTO" if t_s < 45 else "RTL")


def test_export_of_several_logs_is_a_folder_of_tables_named_after_them(tmp_path, sim_log):
    a, _ = sim_log
    b = _mode_log(tmp_path / "b.tlog", _plan)
    r = mavframes("export", a, b, "--out", tmp_path / "tables")
    assert r.returncode == 0, r.stderr
    files = sorted(p.name for p in (tmp_path / "tables").iterdir())
    assert files == ["b.tlog.parquet", "flight.tlog.parquet"]
    one = tmp_path / "one.parquet"
    assert mavframes("export", a, "--out", one).returncode == 0
    got, alone = pq.read_table(tmp_path / "tables" / "flight.tlog.parquet"), pq.read_table(one)
    assert got.schema.equals(alone.schema) and got.num_rows == alone.num_rows
    for name in got.column_names:  # value by value, NaN equal to NaN (Table.equals is not)
        x = got.column(name).to_numpy(zero_copy_only=False)
        y = alone.column(name).to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x.tolist() == y.tolist(), name
    r = mavframes("export", a, b, "--out", tmp_path / "csv", "--format", "csv")
    assert r.returncode == 0 and (tmp_path / "csv" / "b.tlog.csv").is_file()
    (tmp_path / "file.parquet").write_bytes(b"")
    r = mavframes("export", a, b, "--out", tmp_path / "file.parquet")
    assert r.returncode == 2 and "--out is a folder" in r.stderr
    twin = tmp_path / "twin"
    twin.mkdir()
    shutil.copy(b, twin / "b.tlog")
    r = mavframes("export", b, twin / "b.tlog", "--out", tmp_path / "t2")
    assert r.returncode == 2 and "two inputs are named b.tlog" in r.stderr


def test_export_mode_column_follows_the_heartbeats(tmp_path):
    path = _mode_log(tmp_path / "modes.tlog", _plan)
    out = tmp_path / "modes.parquet"
    r = mavframes("export", path, "--out", out)
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out)
    assert tuple(t.column_names[: len(COLUMNS)]) == COLUMNS  # existing columns unchanged
    assert t.column_names[-1] == "mode"
    rel = t.column("time_unix_s").to_numpy() - T0_US * 1e-6
    heartbeat_t = np.floor(rel + 1e-9)  # the mode holds from the heartbeat that announced it
    want = [_plan(x) for x in heartbeat_t]
    assert t.column("mode").to_pylist() == want
    assert set(want) == {"MANUAL", "AUTO", "RTL"}


def test_start_and_end_cut_every_file_command(tmp_path, sim_log):
    path, _ = sim_log
    out = tmp_path / "cut.parquet"
    r = mavframes("export", path, "--out", out, "--start", "10", "--end", "20")
    assert r.returncode == 0, r.stderr
    t = pq.read_table(out).column("time_unix_s").to_numpy()
    full = tmp_path / "full.parquet"
    assert mavframes("export", path, "--out", full).returncode == 0
    tf = pq.read_table(full).column("time_unix_s").to_numpy()
    first = _json(mavframes("info", path, "--json"))["logs"][0]["t_first_unix_s"]
    inside = tf[(tf >= first + 10) & (tf <= first + 20)]
    np.testing.assert_array_equal(t, inside)
    assert 90 <= len(t) <= 101  # 10 Hz attitude for 10 s
    doc = _json(mavframes("info", path, "--json", "--start", "10", "--end", "20"))["logs"][0]
    assert doc["range_s"] == [10.0, 20.0] and doc["duration_s"] == pytest.approx(10, abs=0.2)
    rrd = tmp_path / "cut.rrd"
    assert mavframes("replay", path, "--rrd", rrd, "--start", "10", "--end", "20").returncode == 0
    assert rrd.is_file()
    bad = mavframes("export", path, "--out", tmp_path / "b.csv", "--start", "30", "--end", "20")
    assert bad.returncode == 2 and "--end (20 s) must be after --start (30 s)" in bad.stderr
    empty = mavframes("info", path, "--start", "5000")
    assert empty.returncode == 2 and "no data from 5000-end s" in empty.stderr


def test_replay_of_several_logs_gives_one_subtree_per_log(tmp_path, sim_log):
    a, _ = sim_log
    b = _mode_log(tmp_path / "b.tlog", _plan)
    rrd = tmp_path / "two.rrd"
    r = mavframes("replay", a, b, "--rrd", rrd)
    assert r.returncode == 0, r.stderr
    ents = Recording(rrd).entities
    roots = {e.split("/")[2] for e in ents if e.startswith("/logs/")}
    assert roots == {"flight.tlog", "b.tlog"}
    assert not [e for e in ents if not e.startswith(("/logs/", "/__properties")) and e != "/"]
    assert "plays one log at a time" in mavframes("replay", a, b, "--speed", "50").stderr


def test_info_tells_the_flights_story(tmp_path):
    path = _mode_log(tmp_path / "story.tlog", _plan)
    r = mavframes("info", path, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    assert "start 2023-11-14 22:13:20 UTC, firmware ArduPlane 4.5.7 (1b2c3d4e)" in r.stdout
    assert "modes: MANUAL at 0 s, AUTO at 20 s, RTL at 45 s" in r.stdout
    assert "arming: ARMED at 10 s" in r.stdout
    story = _json(mavframes("info", path, "--json"))["logs"][0]["story"]
    (v,) = story["vehicles"]
    # climbing 0.4 m/s from 0 m: above 3 m from t = 7.5 s (the first fix above: 7.6 s) to 59.9 s
    assert v["airborne_s"] == pytest.approx(59.9 - 7.6, abs=1e-6)
    # 50e-7 deg of latitude per 0.1 s: 0.55597 m per step
    step_m = np.deg2rad(50e-7) * 6_378_137.0
    assert v["distance_m"] == pytest.approx(step_m * 523, rel=1e-6)
    assert [m["text"] for m in story["modes"]] == ["MANUAL", "AUTO", "RTL"]


def test_info_damage_per_sender_of_the_copter_log(shared_tlog):
    path = shared_tlog("real_copter_dronekit_flight.tlog")
    doc = _json(mavframes("info", path, "--json"))["logs"][0]
    dmg = doc["damage"]["damaged"]
    assert sum(d["count"] for d in dmg) == 1314
    assert {(d["kind"], d["sysid"], d["record"]) for d in dmg} == {
        ("bad_crc", 255, layouts()[142].name)
    }
    seq = {(s["sysid"], s["compid"]): s for s in doc["damage"]["sequence"]}
    assert seq[(255, 0)]["lost"] == 1314  # every damaged frame of the GCS is a lost sequence number
    text = mavframes("info", path, env={"COLUMNS": "200"}).stdout
    assert "Damaged records" in text and "Sequence loss per sender" in text
    assert "1314" in text


def test_info_of_several_logs_and_formats(tmp_path, sim_log, shared_tlog):
    a, _ = sim_log
    b = shared_tlog("real_sub_small.tlog")
    docs = _json(mavframes("info", a, b, "--json"))["logs"]
    assert [d["path"] for d in docs] == [str(a), str(b)]
    assert all(d["format"] == "tlog" for d in docs)
    text = mavframes("info", a, b).stdout
    assert text.index("flight.tlog") < text.index("real_sub_small.tlog")


def test_info_imports_none_of_the_heavy_modules(sim_log):
    """``info`` loads neither Rerun, pyarrow, typer's pydantic path, pyulog, the simulator, the
    live loop nor the fleet batches (``INFO_DOES_NOT_IMPORT``): counted in a fresh interpreter,
    not timed. The same run's output is a real report."""
    from mavframes.cli import INFO_DOES_NOT_IMPORT

    assert {"rerun", "pyarrow", "pydantic", "mavframes.sim"} <= set(INFO_DOES_NOT_IMPORT)
    path, _ = sim_log
    code = (
        "import json, sys\n"
        "from mavframes.cli import INFO_DOES_NOT_IMPORT, main\n"
        "try:\n"
        f"    main(['info', {str(path)!r}])\n"
        "except SystemExit as e:\n"
        "    assert e.code in (0, None), e.code\n"
        "heavy = sorted(m for m in sys.modules if any(m == h or m.startswith(h + '.')"
        " for h in INFO_DOES_NOT_IMPORT))\n"
        "print(json.dumps(heavy), file=sys.stderr)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    heavy = json.loads(r.stderr.strip().splitlines()[-1])
    import typer

    assert heavy == [], (
        f"info imported {heavy} with typer {typer.__version__} (pyproject.toml pins typer <0.29,"
        " whose parameters need no pydantic: reinstall with pip install -e .)"
    )
    assert "Senders (HEARTBEAT)" in r.stdout and "flight.tlog" in r.stdout


def test_help_lists_every_command_though_they_are_loaded_on_demand():
    from mavframes.cli import COMMANDS

    assert set(COMMANDS) == {"replay", "live", "export", "info", "batch", "simulate", "demo"}
    listed = mavframes("--help", env={"COLUMNS": "200"}).stdout
    rows = [line.split()[0] for line in listed.split("Commands:")[1].splitlines() if line.strip()]
    assert rows == list(COMMANDS)
    typo = mavframes("inf")
    assert typo.returncode == 2 and "No such command 'inf'. Did you mean 'info'?" in typo.stderr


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


#: Columns every format derives from float32 inputs: held to float32 precision (ten ulps of
#: their magnitudes, as the pairwise .bin / .ulg tests explain), in degrees or m/s.
THREE_WAY = {
    "roll_deg": 5e-5, "pitch_deg": 5e-5, "yaw_deg": 5e-5, "vn_mps": 2e-5, "ve_mps": 2e-5,
    "vd_mps": 2e-5, "groundspeed_mps": 2e-5, "wind_n_mps": 2e-5, "wind_e_mps": 2e-5,
    "wind_speed_mps": 2e-5, "wind_from_deg": 1e-4, "u_mps": 2e-5, "v_mps": 2e-5, "w_mps": 2e-5,
    "ur_mps": 2e-5, "vr_mps": 2e-5, "wr_mps": 2e-5, "airspeed_mps": 2e-5, "alpha_deg": 1e-4,
    "beta_deg": 1e-4, "course_deg": 5e-5, "crab_deg": 5e-5, "flight_path_deg": 5e-5,
    "air_flight_path_deg": 1e-4, "theta_minus_alpha_deg": 1e-4,
}  # fmt: skip


def test_the_simulators_three_files_give_the_same_derived_table(tmp_path):
    """One simulated flight written as .tlog, .bin (records at the tlog's message times) and
    .ulg; ``export`` of the three in one command (each read by content) gives the same derived
    table to float32 precision."""
    from mavframes.sim import SimConfig, write_tlog
    from mavframes.sim.dataflash import tlog_rates, write_bin
    from mavframes.sim.ulog import write_ulog

    cfg = SimConfig(duration_s=90.0, wind_speed_mps=8.0, wind_from_deg=300.0)
    write_tlog(tmp_path / "f.tlog", config=cfg, extra_streams=False)
    write_bin(tmp_path / "f.bin", cfg, rates_hz=tlog_rates(cfg))
    write_ulog(tmp_path / "f.ulg", config=cfg)
    names = ("f.tlog", "f.bin", "f.ulg")
    r = mavframes("export", *(tmp_path / n for n in names), "--out", tmp_path / "t")
    assert r.returncode == 0, r.stderr
    tables = {n: pq.read_table(tmp_path / "t" / f"{n}.parquet") for n in names}
    ref = tables["f.tlog"]
    assert ref.num_rows == 900
    for n in names[1:]:
        other = tables[n]
        assert other.column_names == ref.column_names and other.num_rows == ref.num_rows, n
        np.testing.assert_allclose(
            other.column("time_boot_s").to_numpy(), ref.column("time_boot_s").to_numpy(),
            atol=1e-9,
        )  # fmt: skip
        for name, tol in THREE_WAY.items():
            x = ref.column(name).to_numpy().astype(np.float64)
            y = other.column(name).to_numpy().astype(np.float64)
            assert np.array_equal(np.isnan(x), np.isnan(y)), (n, name)
            diff = x - y
            if name in ("yaw_deg", "course_deg", "wind_from_deg"):
                diff = (diff + 180.0) % 360.0 - 180.0
            assert np.nanmax(np.abs(diff), initial=0.0) <= tol, (n, name, np.nanmax(diff))
