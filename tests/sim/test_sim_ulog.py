"""The simulator's ``.ulg``: read by pyulog (topics, counts, values), and the same flight as its
``.tlog``: both give the same derived table, and both match the simulator's truth."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from pyulog import ULog

from mavframes import frames
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.sim.ulog import TOPICS, Topic, UlogWriter, write_ulog

DURATION_S = 120.0
#: Wind 8 m/s from 300 deg; the tour's first 360-degree turn starts after a minute.
CONFIG = SimConfig(duration_s=DURATION_S, wind_speed_mps=8.0, wind_from_deg=300.0)


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sim_ulog")
    tlog = write_tlog(folder / "f.tlog", config=CONFIG, extra_streams=False)
    ulog = write_ulog(folder / "f.ulg", config=CONFIG)
    return tlog, ulog


@pytest.fixture(scope="module")
def parsed(both):
    return ULog(str(both[1].path))


def test_header_and_flag_bits(both):
    raw = both[1].path.read_bytes()
    assert raw[:7] == b"ULog\x01\x12\x35" and raw[7] == 1
    (start_us,) = struct.unpack("<Q", raw[8:16])
    assert start_us == CONFIG.boot_offset_ms * 1000
    size, kind = struct.unpack("<HB", raw[16:19])
    assert (size, chr(kind)) == (40, "B") and raw[19:59] == bytes(40)  # no appended data


def test_pyulog_reads_every_topic_with_the_counts_written(both, parsed):
    _, ulog = both
    assert not parsed.file_corruption
    counts = {d.name: len(d.data["timestamp"]) for d in parsed.data_list}
    assert set(counts) == set(TOPICS)
    assert counts == ulog.counts[1]
    # 10 Hz attitude and positions, 4 Hz wind/baro/GPS, 1 Hz status, as the tlog's streams.
    assert counts["vehicle_attitude"] == counts["vehicle_local_position"] == 10 * DURATION_S
    assert counts["wind"] == counts["vehicle_air_data"] == 4 * DURATION_S
    assert counts["vehicle_status"] == DURATION_S
    assert parsed.msg_info_dict["ver_hw"] == "SITL"
    assert parsed.initial_parameters["MAV_SYS_ID"] == 1
    assert parsed.initial_parameters["FW_AIRSPD_TRIM"] == pytest.approx(CONFIG.airspeed_mps)
    levels = [m.log_level_str() for m in parsed.logged_messages]
    assert levels == ["INFO", "NOTICE", "INFO"]
    assert "8 m/s from 300 deg" in parsed.logged_messages[2].message


def test_values_are_the_truth_in_px4s_units(both, parsed):
    _, ulog = both
    truth = ulog.truth[1]
    att = parsed.get_dataset("vehicle_attitude").data
    # Timestamps: microseconds since boot, at the tlog's ATTITUDE times.
    np.testing.assert_allclose(att["timestamp"] * 1e-6, truth.t_boot_s, atol=1e-9)
    q = np.stack([att[f"q[{k}]"] for k in range(4)], -1)
    np.testing.assert_allclose(q, truth.q_wxyz, atol=1e-7)  # float32
    flight = ulog.flights[1]

    def truth_at(data):  # the truth at a topic's own sample times
        return flight.truth(data["timestamp"] * 1e-6 - CONFIG.boot_offset_s)

    lp = parsed.get_dataset("vehicle_local_position").data
    tr = truth_at(lp)
    np.testing.assert_allclose(lp["vx"], tr.v_ground_ned[:, 0], atol=1e-5)
    np.testing.assert_allclose(lp["z"], tr.position_ned[:, 2], rtol=1e-7)
    av = parsed.get_dataset("airspeed_validated").data
    tr = truth_at(av)
    np.testing.assert_allclose(av["true_airspeed_m_s"], tr.airspeed, rtol=1e-7)
    # CAS below TAS at 100 m above a 584 m home (less dense air); EAS a hair below CAS.
    assert np.all(av["calibrated_airspeed_m_s"] < av["true_airspeed_m_s"])
    assert np.all(tr.eas < av["calibrated_airspeed_m_s"] + 1e-9)
    w = parsed.get_dataset("wind").data
    # From 300 deg (west-north-west): the air moves toward east-south-east.
    assert np.all(w["windspeed_east"] > 0) and np.all(w["windspeed_north"] < 0)
    np.testing.assert_allclose(np.hypot(w["windspeed_north"], w["windspeed_east"]), 8.0, 1e-6)
    gps = parsed.get_dataset("vehicle_gps_position").data
    unix = gps["time_utc_usec"] - gps["timestamp"]
    assert set(unix) == {CONFIG.start_unix_us}


def test_same_derived_table_as_the_tlog_and_both_match_the_truth(both, tmp_path):
    tlog, ulog = both
    ft, fu = read_log(tlog.path), read_log(ulog.path)
    assert (ft.source.format, fu.source.format) == ("tlog", "ulog")
    (dt,), (du,) = ft.vehicles, fu.vehicles
    assert du.vehicle.autopilot_name == "PX4" and dt.vehicle.autopilot_name == "ARDUPILOTMEGA"
    assert len(dt.alpha) == len(du.alpha) == 10 * DURATION_S
    np.testing.assert_allclose(du.aligned.t_boot_s, dt.aligned.t_boot_s, atol=1e-9)
    np.testing.assert_allclose(du.aligned.t_unix_s, dt.aligned.t_unix_s, atol=1e-6)
    truth = tlog.truth[1]
    angles = ("alpha", "beta", "course", "crab", "flight_path", "air_flight_path")
    for name in angles:
        a, b = getattr(dt, name), getattr(du, name)
        # float32 attitude (Euler angles in the tlog, q in the ulog): ~1e-7 rad apart
        assert np.max(np.abs(frames.wrap_pi(a - b))) < 1e-6, name
        # off the truth by the velocity's interpolation to the attitude times (both formats)
        assert np.max(np.abs(frames.wrap_pi(b - getattr(truth, name)))) < 1e-4, name
    vectors = ("v_ground_body", "v_air_body", "wind_body", "v_air_ned")
    for name in vectors + ("airspeed_tas", "groundspeed_3d", "wind_speed_horizontal"):
        np.testing.assert_allclose(getattr(du, name), getattr(dt, name), atol=1e-5, err_msg=name)
    np.testing.assert_allclose(du.airspeed_tas, truth.airspeed, atol=5e-3)
    np.testing.assert_allclose(du.wind_from_deg, dt.wind_from_deg, atol=1e-4)
    # The reported airspeed: EAS from ArduPilot, CAS from PX4, each turned into the same TAS.
    tas_t, tas_u = dt.airspeed_reported_tas, du.airspeed_reported_tas
    np.testing.assert_allclose(tas_u, tas_t, rtol=2e-7)
    # (both off the truth by the baro's 0.01 degC resolution and the interpolation in time)
    np.testing.assert_allclose(tas_u, truth.airspeed, atol=5e-3)
    np.testing.assert_allclose(
        du.residuals.airspeed_minus_tas_mps, dt.residuals.airspeed_minus_tas_mps, atol=1e-5
    )
    # The independent wind estimate (and its quality) is the same from both.
    et, eu = dt.wind_estimate, du.wind_estimate
    np.testing.assert_array_equal(eu.mode, et.mode)
    np.testing.assert_array_equal(eu.coordinated, et.coordinated)
    np.testing.assert_allclose(eu.wind_ned, et.wind_ned, atol=1e-5)
    np.testing.assert_allclose(eu.wind_sigma_ned, et.wind_sigma_ned, atol=1e-6)
    np.testing.assert_allclose(eu.airspeed_scale, et.airspeed_scale, atol=1e-6)
    # What only one format has: AOA_SSA (ArduPilot's tlog), the simulator's truth (the ulog).
    assert np.isnan(du.residuals.alpha_minus_aoa).all()
    assert np.isfinite(dt.residuals.alpha_minus_aoa).all()
    np.testing.assert_allclose(du.aligned.sim_roll, truth.roll, atol=1e-6)
    assert np.all(dt.undefined == 0) and np.all(du.undefined == du.undefined[0])


def test_reader_columns_of_the_simulated_log(both):
    from mavframes.ingest.logs.ulog import read_ulog

    tlog, ulog = both
    log = read_ulog(ulog.path)
    m = log.messages
    assert log.topics_read["VFR_HUD"] == "airspeed_validated.calibrated_airspeed_m_s"
    assert log.topics_read["WIND_COV"] == "wind"
    flight = ulog.flights[1]
    hud = m["VFR_HUD"]
    truth = flight.truth(hud["t_boot_s"] - CONFIG.boot_offset_s)
    np.testing.assert_allclose(hud["tas_autopilot_mps"], truth.airspeed, rtol=1e-7)
    gpi = m["GLOBAL_POSITION_INT"]
    truth = flight.truth(gpi["t_boot_s"] - CONFIG.boot_offset_s)
    np.testing.assert_allclose(gpi["lat_deg"], truth.lat_deg, atol=1e-12)
    np.testing.assert_allclose(gpi["alt_rel_m"], truth.alt_amsl_m - CONFIG.home_alt_amsl_m, 1e-6)
    hb = m["HEARTBEAT"]
    assert set(hb["custom_mode"]) == {(4 << 16) | (4 << 24)}  # AUTO / MISSION
    assert hb["armed"].all()


def test_one_vehicle_per_file_and_topic_rules(tmp_path):
    with pytest.raises(ValueError, match="one vehicle"):
        write_ulog(tmp_path / "x.ulg", config=[SimConfig(sysid=1), SimConfig(sysid=2)])
    with pytest.raises(ValueError, match="timestamp"):
        Topic("bad", (("float", "x"),))


def test_writer_interleaves_topics_in_time_order(tmp_path):
    a = Topic("a", (("uint64_t", "timestamp"), ("float", "v")))
    b = Topic("b", (("uint64_t", "timestamp"), ("int16_t", "k"), ("uint8_t[3]", "_padding0")))
    ra = np.zeros(3, dtype=a.dtype)
    ra["timestamp"], ra["v"] = [10, 30, 50], [1.5, 2.5, 3.5]
    rb = np.zeros(2, dtype=b.dtype)
    rb["timestamp"], rb["k"] = [20, 40], [-7, 8]
    path = tmp_path / "t.ulg"
    with open(path, "wb") as f:
        w = UlogWriter(f, 5)
        w.write_data([(a, ra), (b, rb)], [(ord("4"), 35, "between")])
    raw = path.read_bytes()
    # Walk the data section: message types and timestamps must come out in time order.
    pos, seen = 16, []
    while pos < len(raw):
        size, kind = struct.unpack_from("<HB", raw, pos)
        body = raw[pos + 3 : pos + 3 + size]
        if chr(kind) == "D":
            seen.append(struct.unpack_from("<Q", body, 2)[0])
        elif chr(kind) == "L":
            seen.append(struct.unpack_from("<Q", body, 1)[0])
        pos += 3 + size
    assert pos == len(raw) and seen == [10, 20, 30, 35, 40, 50]
    u = ULog(str(path))
    np.testing.assert_array_equal(u.get_dataset("a").data["v"], [1.5, 2.5, 3.5])
    np.testing.assert_array_equal(u.get_dataset("b").data["k"], [-7, 8])
    assert [m.message for m in u.logged_messages] == ["between"]
