"""The ULog reader on the real PX4 log (a VTOL on the bench, never flying): counts as pyulog
reads them, SI units, senses held to independent quantities in the same log, and derive saying
why the air data is undefined."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil
from pyulog import ULog

from mavframes import frames
from mavframes.derive import DeriveConfig, derive
from mavframes.ingest.align import align
from mavframes.ingest.inputs import to_si
from mavframes.ingest.logs.ulog import UlogError, is_ulog, read_ulog
from mavframes.tables import Undefined

from support.shared import PX4_BENCH_ULG, SHARED_ULOG, shared_log


@pytest.fixture(scope="module")
def bench_path() -> Path:
    return shared_log(SHARED_ULOG / PX4_BENCH_ULG)


@pytest.fixture(scope="module")
def bench(bench_path):
    return read_ulog(bench_path)


@pytest.fixture(scope="module")
def pyulog_bench(bench_path):
    return ULog(str(bench_path))


def test_counts_are_pyulogs_and_the_manifests(bench, pyulog_bench):
    counts = {(d.name, d.multi_id): len(d.data["timestamp"]) for d in pyulog_bench.data_list}
    assert counts[("vehicle_attitude", 0)] == 1298  # MANIFEST.md
    assert counts[("vehicle_local_position", 0)] == 636
    m = bench.messages
    assert len(m["ATTITUDE"]["t_boot_s"]) == 1298
    assert len(m["ATTITUDE_QUATERNION"]["t_boot_s"]) == 1298
    assert len(m["LOCAL_POSITION_NED"]["t_boot_s"]) == 636
    assert len(m["VFR_HUD"]["t_boot_s"]) == counts[("airspeed_validated", 0)] == 8
    assert len(m["WIND_COV"]["t_boot_s"]) == counts[("wind_estimate", 0)] == 8
    assert len(m["SCALED_PRESSURE"]["t_boot_s"]) == counts[("vehicle_air_data", 0)]
    assert len(m["HEARTBEAT"]["t_boot_s"]) == counts[("vehicle_status", 0)]
    assert len(m["STATUSTEXT"]["text"]) == len(pyulog_bench.logged_messages) == 3
    assert bench.topics["vehicle_attitude"] == 1298
    assert bench.topics["wind_estimate/1"] == 8
    assert bench.topics_read["VFR_HUD"] == "airspeed_validated.equivalent_airspeed_m_s"
    assert "GLOBAL_POSITION_INT" not in m  # PX4 had no global position on the bench


def test_same_keys_as_the_tlog_path(bench):
    """Each entry carries every key ``to_si`` gives for that message from a tlog."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    from mavframes.ingest.inputs import BY_NAME

    assert set(bench.messages) <= set(BY_NAME)
    for name, cols in bench.messages.items():
        if name not in BY_NAME:
            continue
        cls = mav.mavlink_map[getattr(mav, f"MAVLINK_MSG_ID_{name}")]
        raw = {f: np.zeros(2) for f in cls.fieldnames}
        raw.update({"t_unix_s": np.zeros(2), "sysid": np.ones(2), "compid": np.ones(2)})
        for f, n in zip(cls.ordered_fieldnames, cls.array_lengths, strict=True):  # wire order
            if n:
                raw[f] = np.zeros((2, n))
        assert set(to_si(name, raw)) <= set(cols), name


def test_clocks(bench, pyulog_bench):
    att = bench.messages["ATTITUDE"]
    ts = pyulog_bench.get_dataset("vehicle_attitude").data["timestamp"]
    np.testing.assert_array_equal(att["t_boot_s"], ts.astype(np.float64) / 1e6)
    assert 20.0 < att["t_boot_s"][0] < att["t_boot_s"][-1] < 27.0  # 6.5 s on the bench
    # Wall clock from the GPS: its own UTC time at its own samples, to a millisecond.
    gps = pyulog_bench.get_dataset("vehicle_gps_position").data
    g = bench.messages["GPS_RAW_INT"]
    np.testing.assert_allclose(g["t_unix_s"], gps["time_utc_usec"] * 1e-6, atol=1e-3)
    day = dt.datetime.fromtimestamp(att["t_unix_s"][0], dt.UTC).date()
    assert day == dt.date(2021, 4, 21)


def test_attitude_is_si_and_sense_correct(bench, pyulog_bench):
    att, aq = bench.messages["ATTITUDE"], bench.messages["ATTITUDE_QUATERNION"]
    np.testing.assert_allclose(np.linalg.norm(aq["q_wxyz"], axis=-1), 1.0, atol=1e-6)
    # Euler angles and quaternion describe one rotation.
    R_q = frames.rot_body_from_ned_from_quat(aq["q_wxyz"])
    R_e = frames.rot_body_from_ned(att["roll"], att["pitch"], att["yaw"])
    np.testing.assert_allclose(R_q, R_e, atol=1e-9)
    # On the bench: nearly level. The yaw from q agrees with the estimator's heading (an
    # independent field of vehicle_local_position), so q is read as body -> NED, w first.
    assert np.all(np.abs(att["roll"]) < np.radians(5)) and np.all(np.abs(att["pitch"]) < 0.1)
    lp = pyulog_bench.get_dataset("vehicle_local_position").data
    heading = np.interp(att["t_boot_s"], lp["timestamp"] * 1e-6, np.unwrap(lp["heading"]))
    err = frames.wrap_pi(att["yaw"] - heading)
    assert np.max(np.abs(err)) < np.radians(1.0)
    # Body rates [rad/s] from vehicle_angular_velocity: the yaw rate follows the yaw's own
    # change (the heading still settles while the estimator learns the gyro bias, so the two
    # agree in sign and shape, not in size).
    yaw_rate = np.gradient(np.unwrap(att["yaw"]), att["t_boot_s"])
    assert np.corrcoef(yaw_rate, att["omega_body"][:, 2])[0, 1] > 0.8
    assert np.all(np.abs(att["omega_body"]) < 0.2)  # rad/s, not deg/s


def test_air_data_and_wind_are_si(bench, pyulog_bench):
    sp = bench.messages["SCALED_PRESSURE"]
    assert np.all((sp["press_abs_pa"] > 95_000) & (sp["press_abs_pa"] < 105_000))  # Pa, not hPa
    ad = pyulog_bench.get_dataset("vehicle_air_data").data
    np.testing.assert_allclose(sp["temperature_k"] - 273.15, ad["baro_temp_celcius"], atol=1e-4)
    hud = bench.messages["VFR_HUD"]
    av = pyulog_bench.get_dataset("airspeed_validated").data
    np.testing.assert_array_equal(hud["airspeed_mps"], av["equivalent_airspeed_m_s"])
    np.testing.assert_array_equal(hud["tas_autopilot_mps"], av["true_airspeed_m_s"])
    assert np.all(np.abs(hud["airspeed_mps"]) < 5)  # pitot noise on the bench, m/s
    assert np.all((hud["heading"] >= 0) & (hud["heading"] < 2 * np.pi))
    wind = bench.messages["WIND_COV"]["wind_ned"]
    assert wind.shape == (8, 3) and np.all(wind == 0)  # PX4 estimates no wind on the ground


def test_position_honours_px4s_validity(bench, pyulog_bench):
    lp = bench.messages["LOCAL_POSITION_NED"]
    raw = pyulog_bench.get_dataset("vehicle_local_position").data
    assert not raw["xy_valid"].any()  # no horizontal reference on the bench
    assert np.isnan(lp["position_ned"][:, :2]).all()
    np.testing.assert_array_equal(lp["position_ned"][:, 2], raw["z"])
    np.testing.assert_array_equal(lp["v_ground_ned"][:, 2], raw["vz"])
    assert not lp["v_xy_valid"].any() and lp["v_z_valid"].all()


def test_modes_arming_and_messages(bench):
    hb = bench.messages["HEARTBEAT"]
    assert set(hb["autopilot"]) == {mavutil.mavlink.MAV_AUTOPILOT_PX4}
    assert set(hb["type"]) == {22}  # the MAV_TYPE parameter: VTOL
    modes = zip(hb["base_mode"], hb["custom_mode"], strict=True)
    names = {mavutil.interpret_px4_mode(b, c) for b, c in modes}
    assert names == {"MANUAL"}
    armed = (hb["base_mode"] & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED) != 0
    assert armed[0] and not armed[-1]  # "Disarmed by landing" at the end
    st = bench.messages["STATUSTEXT"]
    assert list(st["text"]) == [
        "[commander] Takeoff detected",
        "[commander] Landing detected",
        "[commander] Disarmed by landing",
    ]
    assert set(st["severity"]) == {mavutil.mavlink.MAV_SEVERITY_INFO}
    disarm_t = st["t_boot_s"][2]
    assert hb["t_boot_s"][armed][-1] < disarm_t < hb["t_boot_s"][~armed][0] + 1.0


def test_derive_says_why_air_data_is_undefined(bench):
    (aligned,) = align(bench.messages)
    assert aligned.vehicle.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
    d = derive(aligned, DeriveConfig())
    assert len(d.alpha) == 1298
    assert np.isnan(d.alpha).all() and np.isnan(d.beta).all()
    # Not flying: the air-relative speed is far below the threshold on every row, and that
    # (not a missing wind or velocity) is the reason given.
    assert np.nanmax(d.airspeed_tas) < 1.0
    assert np.all(d.undefined & Undefined.LOW_AIRSPEED)
    assert not np.any(d.undefined & (Undefined.NO_WIND | Undefined.NO_VELOCITY))


def test_sniffing_and_bad_files(tmp_path, bench_path):
    assert is_ulog(bench_path.read_bytes()[:16])
    assert not is_ulog(b"\xfe\x09\x00\x01")
    text = tmp_path / "notes.ulg"
    text.write_text("not a log\n")
    with pytest.raises(UlogError, match="not a ULog"):
        read_ulog(text)
    short = tmp_path / "short.ulg"
    short.write_bytes(bench_path.read_bytes()[:10])
    with pytest.raises(UlogError, match="cut short"):
        read_ulog(short)
    with pytest.raises(UlogError, match="cannot read"):
        read_ulog(tmp_path / "missing.ulg")


def test_registered_by_content(tmp_path, bench_path):
    from mavframes.ingest.logs.sources import read_source, sniff

    misnamed = tmp_path / "flight.tlog"
    misnamed.symlink_to(bench_path)  # the name says tlog; the content is a ULog
    assert sniff(misnamed).name == "ulog"
    whole = read_source(misnamed)
    log = read_source(misnamed, start_s=1.0, end_s=3.0)
    assert log.format == "ulog" and log.clock == "t_unix_s"
    assert log.provenance["ATTITUDE"] == "ULog vehicle_attitude"
    assert log.records["vehicle_attitude"] == 1298
    t = log.messages["ATTITUDE"]["t_unix_s"]
    assert 1.0 <= t[0] - whole.t_first_s < 1.01 and 2.99 < t[-1] - whole.t_first_s <= 3.0
    assert any("dropout" in w for w in log.damage.warnings)


def test_the_flights_story_reads_the_ulog_columns(bench):
    from mavframes.ingest.story import flight_events

    ev = flight_events(bench.messages)
    rows = list(zip(ev.kind.tolist(), ev.text.tolist(), strict=True))
    assert rows[:2] == [("mode", "MANUAL"), ("arm", "ARMED")]
    assert rows[-1] == ("disarm", "DISARMED")
    said = ev.t_boot_s[list(ev.text).index("[commander] Disarmed by landing")]
    assert abs(ev.t_boot_s[-1] - said) < 0.1  # vehicle_status follows the message at once
    assert np.isfinite(ev.t_unix_s).all() and np.isfinite(ev.t_boot_s).all()


def _records(raw: bytes):
    """(offset, type, payload) of every ULog message after the header."""
    import struct

    pos = 16
    while pos + 3 <= len(raw):
        size, kind = struct.unpack_from("<HB", raw, pos)
        yield pos, chr(kind), raw[pos + 3 : pos + 3 + size]
        pos += 3 + size


def test_damaged_timestamps_are_dropped_and_counted(tmp_path):
    """A log with known damage: the high byte of three vehicle_attitude timestamps flipped."""
    from mavframes.ingest.logs.sources import read_source
    from mavframes.sim import SimConfig
    from mavframes.sim.ulog import TOPICS, write_ulog

    path = tmp_path / "sim.ulg"
    write_ulog(path, config=SimConfig(duration_s=20.0))
    raw = bytearray(path.read_bytes())
    att_id = list(TOPICS).index("vehicle_attitude")
    att = [
        pos for pos, kind, body in _records(bytes(raw))
        if kind == "D" and int.from_bytes(body[:2], "little") == att_id
    ]  # fmt: skip
    assert len(att) == 200
    for k in (0, 57, 199):  # first, middle, last sample
        raw[att[k] + 3 + 2 + 5] ^= 0x40  # byte 5 of the uint64 timestamp: +-2^46 us
    damaged = tmp_path / "damaged.ulg"
    damaged.write_bytes(bytes(raw))
    log = read_ulog(damaged)
    assert log.out_of_order == {"vehicle_attitude": 3}
    clean = read_ulog(path)
    keep = np.ones(200, dtype=bool)
    keep[[0, 57, 199]] = False
    np.testing.assert_array_equal(
        log.messages["ATTITUDE"]["t_boot_s"], clean.messages["ATTITUDE"]["t_boot_s"][keep]
    )
    for name in set(clean.messages) - {"ATTITUDE", "ATTITUDE_QUATERNION"}:  # nothing else lost
        assert len(log.messages[name]["t_boot_s"]) == len(clean.messages[name]["t_boot_s"])
    src = read_source(damaged)
    assert src.damage.records_damaged == 3 and src.damage.total("bad_timestamp") == 3
    assert src.duration_s < 21.0  # the damaged times do not stretch the log


def test_cut_and_broken_files(tmp_path, bench_path):
    raw = bench_path.read_bytes()
    cut = tmp_path / "cut.ulg"
    cut.write_bytes(raw[: len(raw) // 2])  # as when the logger lost power
    log = read_ulog(cut)
    n = len(ULog(str(cut)).get_dataset("vehicle_attitude").data["timestamp"])
    assert 0 < len(log.messages["ATTITUDE"]["t_boot_s"]) == n < 1298
    broken = bytearray(raw)
    first_data = next(pos for pos, kind, _ in _records(raw) if kind in "AL")
    broken[16:first_data] = bytes(first_data - 16)  # every definition overwritten
    bad = tmp_path / "broken.ulg"
    bad.write_bytes(bytes(broken))
    with pytest.raises(UlogError, match="no readable data") as exc:
        read_ulog(bad)
    assert "\n" not in str(exc.value)


def test_firmware_from_the_version_info(bench, bench_path):
    from mavframes.flight_story import flight_story
    from mavframes.ingest.logs.sources import read_source

    av = bench.messages["AUTOPILOT_VERSION"]
    # ver_sw_release 0x010B0200: v1.11.2, release type 0 (dev: the log's branch is
    # "v1.11.2_w_rc_sysid", not the release tag); ver_sw 8583f1da... sent as PX4 does over
    # MAVLink, the first 16 hex digits as a little-endian number.
    assert av["flight_sw_version"].tolist() == [0x010B0200]
    assert bytes(av["flight_custom_version"][0])[::-1].hex() == bench.info["ver_sw"][:16]
    assert bench.info["ver_sw"].startswith("8583f1da")
    assert bench.info["ver_sw_branch"].startswith("v1.11.2")
    story = flight_story(read_source(bench_path), [(1, 1)])
    assert story.firmware == "PX4 1.11.2-dev (8583f1da)"
    assert story.firmware_source == "AUTOPILOT_VERSION of 1:1 (ULog info ver_sw_release, ver_sw)"
    assert story.start_utc == "2021-04-21 06:30:58 UTC"


def test_parameters_are_read_as_a_ground_station_reads_them(bench, pyulog_bench):
    pv = bench.messages["PARAM_VALUE"]
    got = dict(zip(pv["param_id"].tolist(), pv["param_value"].tolist(), strict=True))
    assert got == pytest.approx(dict(pyulog_bench.initial_parameters))
    assert got["ASPD_SCALE"] == 1.0  # the airspeed scale a calibration would change
