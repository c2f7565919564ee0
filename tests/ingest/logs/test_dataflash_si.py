"""The DataFlash mapping into MAVLink's SI vocabulary, on the real ArduPlane logs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mavframes import frames
from mavframes.ingest.align import align
from mavframes.ingest.dialect import load_dialect
from mavframes.ingest.inputs import BY_NAME, to_si
from mavframes.ingest.logs import sources
from mavframes.ingest.logs.dataflash import read_dataflash
from mavframes.ingest.logs.dataflash_si import TYPES, messages_from_dataflash, sitl_wind_ned
from mavframes.ingest.story import flight_events
from mavframes.sim import SimConfig
from mavframes.sim.dataflash import write_bin

from support.dataflash import shared_bin
from support.shared import PLANE45_BIN, PLANE47_WIND_BIN


def _to_si_keys(name: str) -> set[str]:
    """The keys to_si gives a one-row message of ``name`` (fields from the dialect)."""
    mav = load_dialect("ardupilotmega")
    cls = mav.mavlink_map[getattr(mav, f"MAVLINK_MSG_ID_{name}")]
    raw = {"t_unix_s": np.zeros(1), "sysid": np.ones(1), "compid": np.ones(1)}
    raw["file_order"] = np.zeros(1, np.int64)
    for f, t in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        raw[f] = np.array(["x"]) if t == "char" else np.zeros(1)
    return set(to_si(name, raw))


@pytest.fixture(scope="module")
def plane45():
    log = read_dataflash(shared_bin(PLANE45_BIN), types=TYPES)
    return log, *messages_from_dataflash(log)


def test_every_mavlink_message_has_exactly_the_keys_to_si_gives(plane45):
    _, messages, provenance = plane45
    mavlink_names = [n for n in messages if n in BY_NAME]
    assert {"ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "GLOBAL_POSITION_INT",
            "VFR_HUD", "WIND_COV", "AOA_SSA", "SCALED_PRESSURE", "SIMSTATE", "HEARTBEAT",
            "STATUSTEXT", "GPS_RAW_INT"} <= set(mavlink_names)  # fmt: skip
    for name in mavlink_names:
        assert set(messages[name]) == _to_si_keys(name), name
        n = len(messages[name]["t_boot_s"])
        assert all(len(v) == n for v in messages[name].values()), name
        assert np.isfinite(messages[name]["t_boot_s"]).all(), name
    assert "PARAM_VALUE" in mavlink_names  # PARM as a ground station reads parameters
    assert set(messages) - set(mavlink_names) == {"SIM_TRUTH", "AIRSPEED_SENSOR"}
    assert set(provenance) == set(messages)


def test_units_and_senses_against_the_raw_records(plane45):
    log, m, _ = plane45
    att = m["ATTITUDE"]
    np.testing.assert_allclose(np.rad2deg(att["roll"]), log.column("ATT", "Roll"), atol=1e-9)
    yaw_deg = np.rad2deg(att["yaw"])  # (-180, 180] from ArduPilot's 0..360 heading
    assert yaw_deg.min() > -180 and yaw_deg.max() <= 180
    np.testing.assert_allclose(np.mod(yaw_deg, 360), log.column("ATT", "Yaw") % 360, atol=1e-9)
    # the quaternion is body -> NED: its Euler angles are ATT's (0.01 deg resolution in 4.5)
    q = m["ATTITUDE_QUATERNION"]
    roll_q = frames.euler_from_quat(q["q_wxyz"])[0]
    roll_att = np.interp(q["t_boot_s"], att["t_boot_s"], att["roll"])
    flying = m["VFR_HUD"]["airspeed_mps"].max() > 10
    assert flying and np.percentile(np.abs(np.rad2deg(roll_q - roll_att)), 99) < 1.0
    # TimeUS -> seconds; GPS week/ms -> UNIX time (the autotest log is from 2023)
    assert 1.6e9 < m["ATTITUDE"]["t_unix_s"][0] < 1.8e9
    np.testing.assert_allclose(att["t_boot_s"], log.records["ATT"]["TimeUS"] * 1e-6)
    # BARO Pa, degC -> Pa, K; AOA degrees -> rad
    sp = m["SCALED_PRESSURE"]
    assert 9.0e4 < np.median(sp["press_abs_pa"]) < 1.05e5
    assert 273.15 < np.median(sp["temperature_k"]) < 330.0
    np.testing.assert_allclose(np.rad2deg(m["AOA_SSA"]["aoa"]), log.column("AOA", "AOA"))


def test_the_primary_core_of_the_selected_ekf(plane45):
    """This log runs EKF2 and EKF3 with two cores each; AHRS_EKF_TYPE = 3 and XKF4 PI = 0."""
    log, m, provenance = plane45
    assert log.params()["AHRS_EKF_TYPE"] == 3 and "NKF1" in log and "XKF1" in log
    assert provenance["LOCAL_POSITION_NED"] == "DataFlash XKF1 (EKF3 primary core)"
    x = log.records["XKF1"]
    core0 = x["C"] == 0
    assert np.count_nonzero(~core0) > 0  # a second core is there to be left out
    lpn = m["LOCAL_POSITION_NED"]
    np.testing.assert_array_equal(lpn["v_ground_ned"][:, 0], x["VN"][core0])
    np.testing.assert_array_equal(lpn["file_order"], log.file_order["XKF1"][core0])
    wind = m["WIND_COV"]
    np.testing.assert_array_equal(
        wind["wind_ned"][:, 0], log.column("XKF2", "VWN")[core0[: len(log.records["XKF2"])]]
    )


def test_modes_arming_and_messages_tell_the_story(plane45):
    _, m, _ = plane45
    hb = m["HEARTBEAT"]
    assert set(hb["type"].tolist()) == {1} and set(hb["autopilot"].tolist()) == {3}
    events = flight_events(m)
    kinds = events.kind.tolist()
    assert "arm" in kinds and "mode" in kinds and "text" in kinds
    assert any(t.startswith("ArduPlane V4.5.0") for t in events.text.tolist())
    modes = [t for k, t in zip(kinds, events.text.tolist(), strict=True) if k == "mode"]
    assert "AUTO" in modes or "TAKEOFF" in modes


def test_sitl_wind_profile():
    params = {"SIM_WIND_SPD": 8.0, "SIM_WIND_DIR": 270.0, "SIM_WIND_T": 0, "SIM_WIND_T_ALT": 60}
    w = sitl_wind_ned(params, np.array([0.0, 15.0, 60.0, 200.0]))
    # from the west: toward the east; sqrt(h / 60) below 60 m (ArduPilot's WIND_TYPE_SQRT)
    np.testing.assert_allclose(w[:, 1], [0.0, 4.0, 8.0, 8.0], atol=1e-12)
    np.testing.assert_allclose(w[:, [0, 2]], 0.0, atol=1e-12)
    assert np.isnan(sitl_wind_ned({**params, "SIM_WIND_TURB": 2.0}, np.ones(2))).all()
    assert np.isnan(sitl_wind_ned({}, np.ones(2))).all()


def test_registered_and_sniffed_by_content(tmp_path):
    for name in (PLANE45_BIN, PLANE47_WIND_BIN):
        fmt = sources.sniff(shared_bin(name))
        assert fmt is not None and fmt.name == "dataflash"
    renamed = tmp_path / "flight.tlog"
    renamed.write_bytes(shared_bin(PLANE45_BIN).read_bytes()[:200_000])
    log = sources.read_source(renamed)
    assert log.format == "dataflash" and log.clock == "t_unix_s"
    assert log.records["ATT"] > 0 and log.damage.truncated_bytes > 0
    assert sources.sniff(tmp_path / "flight.tlog") is not None
    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\xa3\x95\x80" + bytes(200))
    with pytest.raises(sources.SourceError):
        sources.read_source(junk)


def _without(log, *names):
    """The log as if it had no records of ``names``."""
    return dataclasses.replace(
        log,
        records={k: v for k, v in log.records.items() if k not in names},
        file_order={k: v for k, v in log.file_order.items() if k not in names},
    )


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    path = tmp_path_factory.mktemp("df") / "sim.bin"
    res = write_bin(path, SimConfig(duration_s=20.0, wind_speed_mps=7.0, wind_from_deg=250.0))
    return res, read_dataflash(path, types=TYPES)


def test_without_ekf_the_velocity_comes_from_gps(simulated):
    res, log = simulated
    m, provenance = messages_from_dataflash(_without(log, "XKF1", "XKF2", "XKQ", "XKF4"))
    assert "LOCAL_POSITION_NED" not in m and "WIND_COV" not in m
    gpi = m["GLOBAL_POSITION_INT"]
    truth = res.flight.truth(gpi["t_boot_s"] - res.flight.config.boot_offset_s)
    # GPS at 5 Hz, resampled linearly at POS times: the turn's curvature over 0.2 s
    inner = slice(5, -5)
    err = np.abs(gpi["v_ground_ned"] - truth.v_ground_ned)[inner]
    assert err.max() < 0.05
    (a,) = align(m)
    assert np.isfinite(a.v_ground_ned).all(axis=1).mean() > 0.95


def test_without_gps_the_log_runs_on_the_boot_clock(simulated, tmp_path):
    _, log = simulated
    m, _ = messages_from_dataflash(_without(log, "GPS"))
    assert np.isnan(m["ATTITUDE"]["t_unix_s"]).all()
    assert np.isfinite(m["ATTITUDE"]["t_boot_s"]).all()
    (a,) = align(m)  # every message carries the boot clock: alignment needs nothing else
    assert np.isfinite(a.v_ground_ned).all() and np.isfinite(a.wind_autopilot_ned).all()


def test_without_airspeed_sensor_ctun_is_the_reported_airspeed(simulated):
    res, log = simulated
    m, provenance = messages_from_dataflash(_without(log, "ARSP"))
    assert provenance["VFR_HUD"] == "DataFlash CTUN" and "AIRSPEED_SENSOR" not in m
    hud = m["VFR_HUD"]
    truth = res.flight.truth(hud["t_boot_s"] - res.flight.config.boot_offset_s)
    np.testing.assert_allclose(hud["airspeed_mps"], truth.eas, atol=1e-5)  # EAS, float32


def test_ekf2_when_ahrs_says_so(plane45):
    log, _, _ = plane45
    parm = log.records["PARM"].copy()
    parm["Value"][parm["Name"] == b"AHRS_EKF_TYPE"] = 2.0
    ekf2 = dataclasses.replace(log, records={**log.records, "PARM": parm})
    m, provenance = messages_from_dataflash(ekf2)
    assert provenance["WIND_COV"] == "DataFlash NKF2 (EKF2 primary core)"
    nk = log.records["NKF1"]
    np.testing.assert_array_equal(
        m["LOCAL_POSITION_NED"]["v_ground_ned"][:, 1], nk["VE"][nk["C"] == 0]
    )


def test_a_log_that_starts_at_arming_is_armed_until_its_disarm():
    # LOG_DISARMED 0 (the default): logging starts at arming, so the log's only ARM record is
    # the disarm at the end; its MSG records say when the throttle was armed and disarmed.
    log = read_dataflash(shared_bin(PLANE47_WIND_BIN), types=TYPES)
    m, _ = messages_from_dataflash(log)
    msg_t = log.t_boot_s("MSG")
    text = [bytes(b).decode() for b in log.records["MSG"]["Message"]]
    t_disarm = msg_t[text.index("Throttle disarmed")]
    hb = m["HEARTBEAT"]
    armed = (hb["base_mode"] & 128) != 0  # MAV_MODE_FLAG_SAFETY_ARMED
    assert armed[hb["t_boot_s"] < t_disarm - 0.5].all()
    assert not armed[hb["t_boot_s"] > t_disarm + 0.5].any()
    kinds = flight_events(m).kind.tolist()
    assert kinds.count("disarm") == 1


def test_ardupilot_47_system_id_and_a_level_trim(plane45):
    log, _, _ = plane45
    parm = log.records["PARM"].copy()
    parm["Name"][parm["Name"] == b"SYSID_THISMAV"] = b"MAV_SYSID"  # the 4.7 name
    parm["Value"][parm["Name"] == b"MAV_SYSID"] = 7.0
    parm["Value"][parm["Name"] == b"AHRS_TRIM_Y"] = 0.05
    renamed = dataclasses.replace(log, records={**log.records, "PARM": parm})
    m, _ = messages_from_dataflash(renamed)
    assert set(m["ATTITUDE"]["sysid"].tolist()) == {7}
    # XKQ is the EKF's attitude before the AHRS's level trim: with a trim, ATT is the attitude
    assert m.get("ATTITUDE_QUATERNION") is None


def test_a_varying_simulated_wind_states_no_steady_sitl_wind(tmp_path):
    from mavframes.sim.dataflash import sim_params

    steady = sim_params(SimConfig(wind_speed_mps=8.0))
    assert steady["SIM_WIND_SPD"] == 8.0
    for varying in (SimConfig(wind_swing_mps=3.0), SimConfig(turbulence_mps=1.0)):
        assert "SIM_WIND_SPD" not in sim_params(varying)
