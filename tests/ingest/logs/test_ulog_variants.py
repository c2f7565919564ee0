"""The ULog reader on the topic layouts of other PX4 releases (written with the project's ULog
writer, hand-set values) and on logs without GPS or global position."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavframes.ingest.logs.sources import read_source
from mavframes.ingest.logs.ulog import read_ulog
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig
from mavframes.sim.ulog import Topic, UlogWriter, write_ulog

T_US = np.array([1_000_000, 1_100_000, 1_200_000], dtype=np.uint64)


def _write(path, topics: dict[Topic, dict]) -> None:
    records = []
    for topic, values in topics.items():
        arr = np.zeros(len(T_US), dtype=topic.dtype)
        arr["timestamp"] = T_US
        for k, v in values.items():
            arr[k] = v
        records.append((topic, arr))
    with open(path, "wb") as f:
        w = UlogWriter(f, int(T_US[0]))
        w.parameter("MAV_SYS_ID", 7)
        w.write_data(records, [(ord("4"), int(T_US[1]), "[ekf2] something")])


def _t(*fields: str, kind: str = "float") -> tuple[tuple[str, str], ...]:
    return (("uint64_t", "timestamp"),) + tuple((kind, f) for f in fields)


# Yaw +90 deg (nose east), level: q = (cos 45, 0, 0, sin 45), body -> NED.
Q_EAST = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))


def test_an_old_px4_layout(tmp_path):
    """Before v1.10: rates in vehicle_attitude, yaw (not heading) in the local position,
    vel_n/e/d in the global position, only the indicated and true airspeed, wind_estimate."""
    att = Topic(
        "vehicle_attitude",
        _t("rollspeed", "pitchspeed", "yawspeed") + (("float[4]", "q"),),
    )
    lp = Topic(
        "vehicle_local_position",
        _t("x", "y", "z", "vx", "vy", "vz", "yaw", "ref_alt")
        + (("double", "ref_lat"), ("double", "ref_lon"))
        + _t("xy_valid", "z_valid", "xy_global", kind="bool")[1:],
    )
    gp = Topic(
        "vehicle_global_position",
        _t("vel_n", "vel_e", "vel_d", "yaw", "alt") + (("double", "lat"), ("double", "lon")),
    )
    asp = Topic("airspeed_validated", _t("indicated_airspeed_m_s", "true_airspeed_m_s"))
    wind = Topic("wind_estimate", _t("windspeed_north", "windspeed_east"))
    path = tmp_path / "old.ulg"
    _write(
        path,
        {
            att: {"rollspeed": 0.1, "pitchspeed": -0.2, "yawspeed": 0.3, "q": Q_EAST},
            lp: {"vx": 1.0, "vy": 20.0, "vz": -2.0, "z": -50.0, "yaw": math.pi / 2, "ref_alt": 10},
            gp: {"vel_n": 1.5, "vel_e": 19.0, "vel_d": -2.5, "yaw": math.pi / 2, "alt": 60.0},
            asp: {"indicated_airspeed_m_s": 18.0, "true_airspeed_m_s": 18.5},
            wind: {"windspeed_north": -3.0, "windspeed_east": 4.0},
        },
    )
    log = read_ulog(path)
    m = log.messages
    att_si = m["ATTITUDE"]
    np.testing.assert_allclose(att_si["yaw"], math.pi / 2, atol=1e-7)  # nose east
    np.testing.assert_allclose(att_si["roll"], 0.0, atol=1e-7)
    np.testing.assert_allclose(att_si["omega_body"], [[0.1, -0.2, 0.3]] * 3, atol=1e-7)
    np.testing.assert_allclose(m["ATTITUDE"]["t_boot_s"], [1.0, 1.1, 1.2])
    assert set(m["ATTITUDE"]["sysid"]) == {7}
    gpi = m["GLOBAL_POSITION_INT"]
    np.testing.assert_allclose(gpi["v_ground_ned"], [[1.5, 19.0, -2.5]] * 3, atol=1e-6)
    np.testing.assert_allclose(gpi["heading"], math.pi / 2, atol=1e-7)
    np.testing.assert_allclose(gpi["alt_rel_m"], 50.0, atol=1e-6)  # above the local origin
    hud = m["VFR_HUD"]
    assert log.topics_read["VFR_HUD"] == "airspeed_validated.indicated_airspeed_m_s"
    np.testing.assert_allclose(hud["airspeed_mps"], 18.0)
    np.testing.assert_allclose(hud["tas_autopilot_mps"], 18.5)
    np.testing.assert_allclose(hud["groundspeed_mps"], math.hypot(1.0, 20.0), rtol=1e-6)
    np.testing.assert_allclose(hud["climb_mps"], 2.0, rtol=1e-6)  # up positive
    np.testing.assert_allclose(m["WIND_COV"]["wind_ned"], [[-3.0, 4.0, 0.0]] * 3)
    assert "HEARTBEAT" not in m  # no vehicle_status: the vehicle is of unknown type
    assert list(m["STATUSTEXT"]["severity"]) == [4]  # WARNING


def test_the_newest_px4_layout(tmp_path):
    """PX4 main: no indicated airspeed, the ``wind`` topic, GPS in ``sensor_gps``."""
    att = Topic("vehicle_attitude", _t() + (("float[4]", "q"),))
    asp = Topic("airspeed_validated", _t("calibrated_airspeed_m_s", "true_airspeed_m_s"))
    wind = Topic("wind", _t("windspeed_north", "windspeed_east", "variance_north"))
    gps = Topic(
        "sensor_gps",
        (("uint64_t", "timestamp"), ("uint64_t", "time_utc_usec"))
        + _t("vel_m_s", "cog_rad")[1:]
        + (("uint8_t", "fix_type"),),
    )
    path = tmp_path / "new.ulg"
    utc0 = 1_700_000_000_000_000
    _write(
        path,
        {
            att: {"q": Q_EAST},
            asp: {"calibrated_airspeed_m_s": 21.0, "true_airspeed_m_s": 23.0},
            wind: {"windspeed_north": 2.0, "windspeed_east": 0.0, "variance_north": 0.5},
            gps: {"time_utc_usec": utc0 + T_US.astype(np.int64), "vel_m_s": 20.0, "cog_rad": 0.5},
        },
    )
    log = read_ulog(path)
    m = log.messages
    assert log.topics_read["VFR_HUD"] == "airspeed_validated.calibrated_airspeed_m_s"
    assert np.isnan(m["VFR_HUD"]["ias_autopilot_mps"]).all()
    assert log.topics_read["WIND_COV"] == "wind"
    assert log.topics_read["GPS_RAW_INT"] == "sensor_gps"
    np.testing.assert_allclose(m["ATTITUDE"]["t_unix_s"], (utc0 + T_US) * 1e-6)
    np.testing.assert_allclose(m["GPS_RAW_INT"]["groundspeed_mps"], 20.0)
    assert np.isnan(m["WIND_COV"]["var_horiz"]).all()  # variance_east missing: unknown


def test_without_gps_or_global_position(tmp_path):
    cfg = SimConfig(duration_s=30.0, wind_speed_mps=6.0, wind_from_deg=90.0)
    path = tmp_path / "nogps.ulg"
    res = write_ulog(path, config=cfg, without=("vehicle_gps_position", "vehicle_global_position"))
    log = read_ulog(path)
    # Global position from the local one and its reference, with PX4's projection (R 6371 km;
    # the simulator's lat/lon use ArduPilot's scale, 0.1 % apart over the distance flown).
    gpi = log.messages["GLOBAL_POSITION_INT"]
    assert log.topics_read["GLOBAL_POSITION_INT"] == "vehicle_local_position (ref_lat/ref_lon)"
    truth = res.flights[1].truth(gpi["t_boot_s"] - cfg.boot_offset_s)
    dist_m = np.linalg.norm(truth.position_ned[:, :2], axis=-1)
    err_m = np.hypot(
        np.deg2rad(gpi["lat_deg"] - truth.lat_deg) * 6.371e6,
        np.deg2rad(gpi["lon_deg"] - truth.lon_deg) * 6.371e6 * np.cos(np.deg2rad(truth.lat_deg)),
    )
    assert np.all(err_m <= 2e-3 * dist_m + 1e-3)
    np.testing.assert_allclose(gpi["alt_amsl_m"], truth.alt_amsl_m, atol=1e-3)
    # No GPS: no wall clock; the log is placed on the boot clock and still replays.
    assert np.isnan(log.unix_offset_s)
    src = read_source(path)
    assert src.clock == "t_boot_s" and "no GPS" in src.clock_note
    assert src.duration_s == pytest.approx(30.0, abs=0.2)
    flight = read_log(path)
    (d,) = flight.vehicles
    assert np.isnan(d.aligned.t_unix_s).all()
    np.testing.assert_allclose(d.wind_from_deg, 90.0, atol=1e-4)  # from the east
    assert np.isfinite(d.alpha).all()


def test_unknown_topic_to_leave_out(tmp_path):
    with pytest.raises(ValueError, match="unknown topics"):
        write_ulog(tmp_path / "x.ulg", config=SimConfig(duration_s=5), without=("nope",))
