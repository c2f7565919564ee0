"""Sanity of the JSBSim flight itself: frames, wind sense, air data, plan, and its tlog."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from mavframes import frames

from support.jsbsim_flight import (
    HEARTBEAT_EVERY,
    RECORD_HZ,
    SCALED_PRESSURE_EVERY,
    WIND_EVERY,
    Leg,
    fly,
    standard_flight,
    write_tlog,
)


@pytest.fixture(scope="module")
def flight():
    return standard_flight()


@pytest.fixture(scope="module")
def calm_flight():
    """A short flight in still air: straight, then a quarter turn."""
    return fly(
        wind_speed_mps=0.0,
        legs=(Leg(duration_s=10.0), Leg(bank_deg=30.0, turn_deg=90.0)),
        run_in_s=10.0,
    )


def test_wind_is_what_was_set_and_psiw_points_toward(flight):
    # 8 m/s from 250 deg blows toward 70 deg: north +2.74, east +7.52 m/s.
    expected = 8.0 * np.array([np.cos(np.deg2rad(70.0)), np.sin(np.deg2rad(70.0)), 0.0])
    np.testing.assert_allclose(
        flight.wind_ned, np.broadcast_to(expected, flight.wind_ned.shape), atol=1e-9
    )
    np.testing.assert_allclose(flight.psiw_rad, np.deg2rad(70.0), atol=1e-9)


def test_air_velocity_is_ground_velocity_minus_wind(flight):
    # JSBSim's own air-relative body velocity, taken to NED with OUR attitude matrix from ITS
    # Euler angles, must equal its ground velocity minus the wind it applied: this holds the
    # rotation convention and the wind sense to an independent model.
    v_air_ned = frames.body_to_ned(flight.R_body_from_ned, flight.v_air_body)
    err = v_air_ned - (flight.v_ground_ned - flight.wind_ned)
    assert np.max(np.abs(err)) < 1e-3


def test_alpha_beta_tas_from_body_velocities(flight):
    v = flight.v_air_body
    np.testing.assert_allclose(frames.angle_of_attack(v), flight.alpha, atol=1e-9)
    np.testing.assert_allclose(frames.sideslip(v), flight.beta, atol=1e-9)
    np.testing.assert_allclose(frames.speed(v), flight.tas_mps, rtol=1e-9)


def test_eas_and_cas_agree_with_the_frames_atmosphere(flight):
    rho = frames.density(flight.press_abs_pa, flight.temperature_k)
    np.testing.assert_allclose(rho, flight.density_kgpm3, rtol=1e-3)
    np.testing.assert_allclose(frames.tas_from_eas(flight.eas_mps, rho), flight.tas_mps, rtol=1e-3)
    tas_cas = frames.tas_from_cas(flight.cas_mps, flight.press_abs_pa, flight.temperature_k)
    np.testing.assert_allclose(tas_cas, flight.tas_mps, rtol=2e-3)


def test_the_plan_was_flown(flight):
    psi = np.unwrap(flight.yaw)
    turning = np.abs(flight.bank_cmd) > np.deg2rad(29.0)
    right = turning & (flight.bank_cmd > 0)
    left = turning & (flight.bank_cmd < 0)
    # Two right turns then one left turn (within the roll-in / roll-out of a few degrees).
    assert np.ptp(psi[: np.flatnonzero(left)[0]]) == pytest.approx(2 * np.pi * 2, abs=0.4)
    assert psi[-1] - psi[np.flatnonzero(left)[0]] == pytest.approx(-2 * np.pi, abs=0.5)
    # Once the command has held its bank for 3 s, the bank follows it.
    lag = int(3 * RECORD_HZ)
    held = np.zeros_like(turning)
    held[lag:] = turning[lag:] & (flight.bank_cmd[lag:] == flight.bank_cmd[:-lag])
    assert held[right].sum() > 60 * RECORD_HZ and held[left].sum() > 30 * RECORD_HZ
    assert np.all(np.abs(flight.roll - flight.bank_cmd)[held] < np.deg2rad(4.0))
    assert np.ptp(flight.alt_amsl_m) < 20.0
    assert np.all(np.abs(flight.tas_mps - 40.0) < 2.5)
    assert np.max(np.abs(flight.beta)) < np.deg2rad(2.0)  # the rudder keeps it coordinated
    assert np.allclose(np.diff(flight.t_s), 1.0 / RECORD_HZ)


def test_position_is_the_integral_of_velocity(flight):
    dt = np.diff(flight.t_s)[:, None]
    v_mid = 0.5 * (flight.v_ground_ned[1:] + flight.v_ground_ned[:-1])
    dp = np.diff(flight.position_ned, axis=0)
    assert np.max(np.abs(dp / dt - v_mid)) < 0.05


def test_still_air_gives_the_zero_wind_identities(calm_flight):
    f = calm_flight
    np.testing.assert_allclose(f.wind_ned, 0.0, atol=1e-9)
    np.testing.assert_allclose(frames.speed(f.v_ground_ned), f.tas_mps, rtol=1e-5)
    v_air_ned = frames.body_to_ned(f.R_body_from_ned, f.v_air_body)
    assert np.max(np.abs(v_air_ned - f.v_ground_ned)) < 1e-3


def _read_tlog(path):
    """Records of a tlog as (t_unix_s, message), frames parsed by pymavlink's own parser."""
    from pymavlink.dialects.v20 import ardupilotmega as apm

    mav = apm.MAVLink(None)
    data = path.read_bytes()
    out, i = [], 0
    while i < len(data):
        (t_us,) = struct.unpack(">Q", data[i : i + 8])
        assert data[i + 8] == apm.PROTOCOL_MARKER_V2
        size = data[i + 9] + 12  # header 10 + payload + CRC 2 (unsigned)
        msgs = mav.parse_buffer(data[i + 8 : i + 8 + size])
        assert msgs is not None and len(msgs) == 1
        out.append((t_us * 1e-6, msgs[0]))
        i += 8 + size
    return out


def test_tlog_round_trip(flight, tmp_path):
    path = tmp_path / "jsbsim.tlog"
    counts = write_tlog(path, flight, with_wind=True, t0_unix_s=1.7e9, boot_s=100.0)
    records = _read_tlog(path)
    n = len(flight)
    assert sum(counts.values()) == len(records)
    by_type: dict[str, list] = {}
    for t, m in records:
        by_type.setdefault(m.get_type(), []).append((t, m))
    assert {k: len(v) for k, v in by_type.items()} == counts
    assert counts["ATTITUDE"] == n
    assert counts["HEARTBEAT"] == -(-n // HEARTBEAT_EVERY)
    assert counts["SCALED_PRESSURE"] == -(-n // SCALED_PRESSURE_EVERY)
    assert counts["WIND"] == -(-n // WIND_EVERY)
    assert all(m.get_header().srcSystem == 1 for _, m in records)
    seqs = np.array([m.get_seq() for _, m in records])
    assert np.all(np.diff(seqs) % 256 == 1)

    hb = by_type["HEARTBEAT"][0][1]
    assert (hb.type, hb.autopilot) == (1, 3)  # MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA

    att = by_type["ATTITUDE"]
    t_att = np.array([t for t, _ in att])
    np.testing.assert_allclose(t_att - 1.7e9, flight.t_s, atol=2e-6)
    boot = np.array([m.time_boot_ms for _, m in att]) * 1e-3
    np.testing.assert_allclose(boot - 100.0, flight.t_s, atol=1e-3)
    rpy = np.array([[m.roll, m.pitch, m.yaw] for _, m in att])
    np.testing.assert_allclose(
        rpy, np.stack([flight.roll, flight.pitch, flight.yaw], -1), atol=1e-6
    )

    gpi = by_type["GLOBAL_POSITION_INT"]
    v_cm = np.array([[m.vx, m.vy, m.vz] for _, m in gpi]) * 0.01
    assert np.max(np.abs(v_cm - flight.v_ground_ned)) <= 0.005 + 1e-9
    lat = np.array([m.lat for _, m in gpi]) * 1e-7
    assert np.max(np.abs(lat - flight.lat_deg)) <= 0.5e-7 + 1e-12
    hdg = np.array([m.hdg for _, m in gpi]) * 0.01
    err = frames.wrap_180_deg(hdg - np.rad2deg(flight.yaw))
    assert np.max(np.abs(err)) <= 0.005 + 1e-9

    hud = by_type["VFR_HUD"]
    np.testing.assert_allclose([m.airspeed for _, m in hud], flight.eas_mps, rtol=1e-6)
    np.testing.assert_allclose([m.climb for _, m in hud], -flight.v_ground_ned[:, 2], atol=1e-5)

    aoa = by_type["AOA_SSA"]
    np.testing.assert_allclose([m.AOA for _, m in aoa], np.rad2deg(flight.alpha), atol=1e-5)
    np.testing.assert_allclose([m.SSA for _, m in aoa], np.rad2deg(flight.beta), atol=1e-5)

    sp = by_type["SCALED_PRESSURE"]
    p_pa = np.array([m.press_abs for _, m in sp]) * 100.0
    np.testing.assert_allclose(p_pa, flight.press_abs_pa[::SCALED_PRESSURE_EVERY], rtol=1e-6)
    t_k = np.array([m.temperature for _, m in sp]) * 0.01 + 273.15
    assert np.max(np.abs(t_k - flight.temperature_k[::SCALED_PRESSURE_EVERY])) <= 0.005 + 1e-9

    # WIND: "from" direction in -180..180; converting back with the frames core gives the wind.
    wind = by_type["WIND"]
    direction = np.array([m.direction for _, m in wind])
    assert np.all((direction >= -180.0) & (direction <= 180.0))
    assert direction[0] == pytest.approx(-110.0, abs=1e-4)  # from 250 deg
    w = frames.wind_ned_from_meteo(
        [m.speed for _, m in wind], direction, [m.speed_z for _, m in wind]
    )
    np.testing.assert_allclose(w, flight.wind_ned[::WIND_EVERY], atol=1e-5)


def test_tlog_without_wind_has_no_wind_message(calm_flight, tmp_path):
    path = tmp_path / "no_wind.tlog"
    counts = write_tlog(path, calm_flight)
    assert "WIND" not in counts
    types = {m.get_type() for _, m in _read_tlog(path)}
    assert "WIND" not in types and "ATTITUDE" in types
