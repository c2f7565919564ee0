"""Generated tlogs, read back with pymavlink's own parser and held to the flight's truth."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from mavframes import frames
from mavframes.sim import (
    DEFAULT_RATES_HZ,
    PRIMARY_MESSAGES,
    REPLAY_LOGS,
    Autopilot,
    SimConfig,
    write_replay_logs,
    write_tlog,
)

from support.sim import read_tlog

DURATION_S = 60.0


@pytest.fixture(scope="module")
def full_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "full.tlog"
    cfg = SimConfig(wind_speed_mps=8.0, wind_from_deg=270.0, start_heading_deg=20.0)
    result = write_tlog(path, duration_s=DURATION_S, config=cfg)
    return result, read_tlog(path)


def _by_type(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def test_counts_per_type_follow_the_rates(full_log):
    result, msgs = full_log
    counts = Counter(m.get_type() for m in msgs)
    assert "BAD_DATA" not in counts
    expected = {name: round(hz * DURATION_S) for name, hz in DEFAULT_RATES_HZ.items() if hz > 0}
    assert dict(counts) == expected
    assert counts["ATTITUDE"] == 600 and counts["WIND"] == 240 and counts["HEARTBEAT"] == 60
    assert result.frames == len(msgs) == sum(expected.values())
    assert result.counts[1] == expected
    assert result.bytes == result.path.stat().st_size
    # about 147 frames per second, like ArduPlane's stream mix
    assert 140 <= len(msgs) / DURATION_S <= 155
    assert all(m.get_msgbuf()[0] == 253 for m in msgs)  # MAVLink 2
    assert {(m.get_srcSystem(), m.get_srcComponent()) for m in msgs} == {(1, 1)}


def test_sequence_numbers_count_up_without_gaps(full_log):
    _, msgs = full_log
    seq = np.array([m.get_seq() for m in msgs])
    assert np.all(np.diff(seq) % 256 == 1)


def test_clocks_agree(full_log):
    result, msgs = full_log
    cfg = result.flights[1].config
    stamps = np.array([m._timestamp for m in msgs])
    assert np.all(np.diff(stamps) >= 0)
    for m in msgs:
        if hasattr(m, "time_boot_ms"):
            # tlog wall clock = start epoch + boot clock, to the microsecond
            boot_us = m.time_boot_ms * 1000
            assert round(m._timestamp * 1e6) == round(cfg.start_unix_s * 1e6) + boot_us
    st = _by_type(msgs, "SYSTEM_TIME")
    assert all(s.time_unix_usec == round(s._timestamp * 1e6) for s in st)
    assert all(s.time_unix_usec - s.time_boot_ms * 1000 == 1_717_243_200_000_000 for s in st)
    att = _by_type(msgs, "ATTITUDE")
    assert att[0].time_boot_ms == 90_000 + 1 and att[-1].time_boot_ms < 90_000 + 60_000


def test_attitude_and_position_match_the_truth(full_log):
    result, msgs = full_log
    flight = result.flights[1]
    att = _by_type(msgs, "ATTITUDE")
    t = (np.array([m.time_boot_ms for m in att]) - 90_000) / 1000.0
    tr = flight.truth(t)
    got = np.array([[m.roll, m.pitch, m.yaw, m.rollspeed, m.pitchspeed, m.yawspeed] for m in att])
    want = np.column_stack([tr.roll, tr.pitch, tr.yaw, tr.omega_body])
    np.testing.assert_allclose(got, want, atol=1e-6)  # float32
    np.testing.assert_allclose(result.truth[1].roll, tr.roll)

    gpi = _by_type(msgs, "GLOBAL_POSITION_INT")
    tr = flight.truth((np.array([m.time_boot_ms for m in gpi]) - 90_000) / 1000.0)
    np.testing.assert_allclose([m.lat / 1e7 for m in gpi], tr.lat_deg, atol=1e-7)
    np.testing.assert_allclose([m.lon / 1e7 for m in gpi], tr.lon_deg, atol=1e-7)
    np.testing.assert_allclose([m.alt / 1000 for m in gpi], tr.alt_amsl_m, atol=1e-3)
    np.testing.assert_allclose([m.relative_alt / 1000 for m in gpi], tr.alt_amsl_m - 584, atol=1e-3)
    v = np.array([[m.vx, m.vy, m.vz] for m in gpi]) / 100.0
    np.testing.assert_allclose(v, tr.v_ground_ned, atol=0.005)
    hdg = np.array([m.hdg for m in gpi]) / 100.0
    np.testing.assert_allclose(frames.wrap_180_deg(hdg - np.degrees(tr.yaw)), 0, atol=0.011)

    lpn = _by_type(msgs, "LOCAL_POSITION_NED")
    tr = flight.truth((np.array([m.time_boot_ms for m in lpn]) - 90_000) / 1000.0)
    np.testing.assert_allclose([[m.x, m.y, m.z] for m in lpn], tr.position_ned, atol=1e-3)
    np.testing.assert_allclose([[m.vx, m.vy, m.vz] for m in lpn], tr.v_ground_ned, atol=1e-5)


def test_vfr_hud_sends_equivalent_airspeed_and_an_integer_heading(full_log):
    result, msgs = full_log
    flight = result.flights[1]
    hud = _by_type(msgs, "VFR_HUD")
    gpi = _by_type(msgs, "GLOBAL_POSITION_INT")
    # VFR_HUD has no time field: it goes out at its own fixed offset in every 100 ms burst
    offset_ms = Autopilot(flight.config).anchors["VFR_HUD"]
    assert [round(m._timestamp * 1000) % 100 for m in hud[:3]] == [offset_ms] * 3
    tr = flight.truth((np.arange(len(hud)) * 100 + offset_ms) / 1000.0)
    eas = np.array([m.airspeed for m in hud])
    # ISA density at 684 m is 1.14657 kg/m^3: EAS = 22 sqrt(1.14657 / 1.225) = 21.284 m/s
    np.testing.assert_allclose(eas, 22.0 * math.sqrt(1.14657 / 1.225), atol=2e-3)
    assert np.all(np.abs(eas - 22.0) > 0.5)  # not the true airspeed
    np.testing.assert_allclose(eas, tr.eas, atol=1e-5)
    heading = np.array([m.heading for m in hud])
    assert heading.dtype.kind == "i" and heading.min() >= 0 and heading.max() <= 359
    # ArduPilot: yaw_sensor = int(degrees(yaw) * 100) (+36000 if negative); heading = it / 100
    yaw_sensor = [int(math.degrees(y) * 100) for y in tr.yaw]
    want = [(c + 36000 if c < 0 else c) // 100 for c in yaw_sensor]
    assert heading.tolist() == want
    assert len(set(want)) > 30
    np.testing.assert_allclose(
        [m.groundspeed for m in hud],
        np.hypot(tr.v_ground_ned[:, 0], tr.v_ground_ned[:, 1]),
        atol=1e-5,
    )
    np.testing.assert_allclose([m.climb for m in hud], -tr.v_ground_ned[:, 2], atol=1e-5)
    assert len(gpi) == len(hud)


def test_wind_is_sent_from_direction_in_plus_minus_180(full_log):
    _, msgs = full_log
    wind = _by_type(msgs, "WIND")
    # a westerly (from 270 deg) is sent as -90, as ArduPilot does
    assert {m.direction for m in wind} == {-90.0}
    assert {m.speed for m in wind} == {8.0}
    assert {m.speed_z for m in wind} == {0.0}
    # converted with the frames core it blows toward the east
    w = frames.wind_ned_from_meteo(wind[0].speed, wind[0].direction, wind[0].speed_z)
    np.testing.assert_allclose(w, [0.0, 8.0, 0.0], atol=1e-6)


@pytest.mark.parametrize(
    ("from_deg", "sent"), [(45.0, 45.0), (180.0, 180.0), (300.0, -60.0), (90.0, 90.0)]
)
def test_wind_direction_by_hand(tmp_path: Path, from_deg: float, sent: float):
    cfg = SimConfig(
        wind_speed_mps=4.0, wind_from_deg=from_deg, wind_down_mps=-0.5, rates_hz={"WIND": 1.0}
    )
    write_tlog(tmp_path / "w.tlog", duration_s=2.0, config=cfg, extra_streams=False)
    wind = read_tlog(tmp_path / "w.tlog", type="WIND")
    assert len(wind) == 2
    assert abs(frames.wrap_180_deg(wind[0].direction - sent)) < 1e-4
    assert -180.0 <= wind[0].direction <= 180.0
    # ArduPilot sends the length of the 3-D wind vector and its down component
    assert wind[0].speed == pytest.approx(math.hypot(4.0, 0.5), abs=1e-6)
    assert wind[0].speed_z == pytest.approx(-0.5)


def test_aoa_ssa_and_pressure_match_the_truth(full_log):
    result, msgs = full_log
    flight = result.flights[1]
    aoa = _by_type(msgs, "AOA_SSA")
    tr = flight.truth((np.array([m.time_usec for m in aoa]) / 1000 - 90_000) / 1000.0)
    np.testing.assert_allclose([m.AOA for m in aoa], np.degrees(tr.alpha), atol=1e-5)
    np.testing.assert_allclose([m.SSA for m in aoa], np.degrees(tr.beta), atol=1e-5)
    assert np.degrees(tr.alpha).min() == pytest.approx(4.0)
    sp = _by_type(msgs, "SCALED_PRESSURE")
    # ISA at 684 m: 93373 Pa, 10.55 degC
    assert {round(m.press_abs, 1) for m in sp} == {933.7}
    assert {m.temperature for m in sp} == {1055}
    tr = flight.truth((np.array([m.time_boot_ms for m in sp]) - 90_000) / 1000.0)
    rho = frames.density(
        np.array([m.press_abs for m in sp]) * 100.0,
        np.array([m.temperature for m in sp]) / 100.0 + 273.15,
    )
    # EAS -> TAS with the density of the pressure and temperature sent gives back V_a
    eas = np.sqrt(2 * np.array([m.press_diff for m in sp]) * 100.0 / 1.225)
    np.testing.assert_allclose(frames.tas_from_eas(eas, rho), 22.0, rtol=2e-4)


def test_gps_raw_int(full_log):
    result, msgs = full_log
    gps = _by_type(msgs, "GPS_RAW_INT")
    cfg = result.flights[1].config
    t = (np.array([m.time_usec for m in gps]) - cfg.start_unix_us) / 1e6 - 90.0
    tr = result.flights[1].truth(t)
    np.testing.assert_allclose(
        [m.vel / 100 for m in gps],
        np.hypot(tr.v_ground_ned[:, 0], tr.v_ground_ned[:, 1]),
        atol=0.006,
    )
    cog = np.array([m.cog for m in gps]) / 100.0
    np.testing.assert_allclose(frames.wrap_180_deg(cog - np.degrees(tr.course)), 0, atol=0.011)
    assert {m.fix_type for m in gps} == {3}


def test_heartbeat_says_armed_fixed_wing_ardupilot(full_log):
    _, msgs = full_log
    hb = _by_type(msgs, "HEARTBEAT")[0]
    assert (hb.type, hb.autopilot, hb.custom_mode) == (1, 3, 10)  # FIXED_WING, APM, AUTO
    assert hb.base_mode & 128 and hb.base_mode & 1  # armed, custom mode


def test_imu_measures_specific_force(full_log):
    result, msgs = full_log
    imu = _by_type(msgs, "RAW_IMU")
    tr = result.flights[1].truth((np.array([m.time_usec for m in imu]) / 1000 - 90_000) / 1000)
    acc = np.array([[m.xacc, m.yacc, m.zacc] for m in imu]) / 1000.0 * 9.80665
    f = frames.ned_to_body(tr.R_body_from_ned, tr.accel_ned - [0, 0, 9.80665])
    assert np.abs(acc - f).max() < 0.2  # mG quantisation plus a few mG of noise
    # straight and level: 1 g up, that is -1000 mG along the body z axis (belly)
    assert abs(np.median([m.zacc for m in imu]) + 1000 * math.cos(math.radians(4))) < 20


def test_primary_messages_only_without_extra_streams(tmp_path: Path):
    r = write_tlog(tmp_path / "p.tlog", duration_s=10.0, extra_streams=False)
    kinds = {m.get_type() for m in read_tlog(r.path)}
    assert kinds <= set(PRIMARY_MESSAGES)
    assert kinds == {n for n in PRIMARY_MESSAGES if DEFAULT_RATES_HZ[n] > 0}
    assert "SYS_STATUS" not in kinds and "ATTITUDE_QUATERNION" not in kinds


def test_attitude_quaternion_can_be_switched_on(tmp_path: Path):
    cfg = SimConfig(rates_hz={"ATTITUDE_QUATERNION": 5.0, "VFR_HUD": 0.0})
    r = write_tlog(tmp_path / "q.tlog", duration_s=4.0, config=cfg, extra_streams=False)
    msgs = read_tlog(r.path)
    q = _by_type(msgs, "ATTITUDE_QUATERNION")
    assert len(q) == 20 and not _by_type(msgs, "VFR_HUD")
    tr = r.flights[1].truth((np.array([m.time_boot_ms for m in q]) - 90_000) / 1000.0)
    np.testing.assert_allclose([[m.q1, m.q2, m.q3, m.q4] for m in q], tr.q_wxyz, atol=1e-7)


def test_unknown_message_rate_is_refused():
    with pytest.raises(ValueError, match="unknown message 'ATTITUDES'"):
        write_tlog(
            "/nonexistent/never.tlog", duration_s=1.0, config=SimConfig(rates_hz={"ATTITUDES": 1.0})
        )


def test_two_vehicles_interleaved_in_time_order(tmp_path: Path):
    a = SimConfig(sysid=1, plan="tour")
    b = SimConfig(
        sysid=2,
        plan="orbits",
        boot_offset_s=30.0,
        start_unix_s=a.start_unix_s + 65.5,
        wind_speed_mps=3.0,
    )
    r = write_tlog(tmp_path / "two.tlog", duration_s=20.0, config=[a, b], extra_streams=False)
    msgs = read_tlog(r.path)
    stamps = np.array([m._timestamp for m in msgs])
    assert np.all(np.diff(stamps) >= 0)
    by_sys = Counter(m.get_srcSystem() for m in msgs)
    assert by_sys == {1: sum(r.counts[1].values()), 2: sum(r.counts[2].values())}
    assert r.counts[1]["ATTITUDE"] == r.counts[2]["ATTITUDE"] == 200
    # vehicle 2 booted 65.5 s after vehicle 1 and started flying 30 s after its boot: it joins
    # 5.5 s into vehicle 1's flight
    first2 = next(m for m in msgs if m.get_srcSystem() == 2)
    assert first2._timestamp - msgs[0]._timestamp == pytest.approx(5.5, abs=1e-6)
    for sysid in (1, 2):
        mine = [m for m in msgs if m.get_srcSystem() == sysid]
        assert np.all(np.diff([m.get_seq() for m in mine]) % 256 == 1)
        att = [m for m in mine if m.get_type() == "ATTITUDE"]
        cfg = r.flights[sysid].config
        tr = r.flights[sysid].truth(
            (np.array([m.time_boot_ms for m in att]) - cfg.boot_offset_ms) / 1000.0
        )
        np.testing.assert_allclose([m.yaw for m in att], tr.yaw, atol=1e-6)
    with pytest.raises(ValueError, match="own sysid"):
        write_tlog(tmp_path / "dup.tlog", duration_s=1.0, config=[a, a])


def test_same_config_same_bytes_and_progress_reported(tmp_path: Path):
    calls = []
    r1 = write_tlog(
        tmp_path / "a.tlog",
        duration_s=130.0,
        progress=lambda done, total: calls.append((done, total)),
    )
    r2 = write_tlog(tmp_path / "b.tlog", duration_s=130.0)
    assert r1.path.read_bytes() == r2.path.read_bytes()
    assert calls == [(60.0, 130.0), (120.0, 130.0), (130.0, 130.0)]
    r3 = write_tlog(tmp_path / "c.tlog", duration_s=130.0, seed=5)
    assert r3.path.read_bytes() != r1.path.read_bytes()  # the sensor noise differs


def test_crosswind_replay_log_crabs_by_the_hand_worked_angle(tmp_path: Path):
    results = write_replay_logs(tmp_path)
    assert set(results) == set(REPLAY_LOGS) == {"calm", "crosswind", "turns"}
    sizes = {name: r.path.stat().st_size for name, r in results.items()}
    assert sum(sizes.values()) < 2_000_000
    assert all(
        p.suffix == ".tlog" and p.parent == tmp_path for p in (r.path for r in results.values())
    )
    # nose north at 22 m/s through air moving east at 8 m/s (wind from the west): the track
    # is atan(8/22) = 19.98 deg right of the nose, so crab = course - heading = +19.98 deg
    gpi = read_tlog(results["crosswind"].path, type="GLOBAL_POSITION_INT")
    course = np.degrees(np.arctan2([m.vy for m in gpi], [m.vx for m in gpi]))
    heading = np.array([m.hdg for m in gpi]) / 100.0
    crab = frames.wrap_180_deg(course - heading)
    np.testing.assert_allclose(crab, math.degrees(math.atan(8 / 22)), atol=0.05)
    np.testing.assert_allclose(heading, 0.0, atol=0.011)
    calm_wind = read_tlog(results["calm"].path, type="WIND")
    assert {m.speed for m in calm_wind} == {0.0}
    kinds = {m.get_type() for m in read_tlog(results["turns"].path)}
    assert "SYS_STATUS" not in kinds and "ATTITUDE" in kinds
