"""MAVLink fields to SI: pymavlink-encoded messages against values worked by hand."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.columns import boot_time_s, raw_from_messages
from mavframes.ingest.inputs import to_si

MAV = apm.MAVLink(None, srcSystem=7, srcComponent=1)


def si(msg):
    """Through the wire and back (pymavlink encode -> parse), then to SI columns."""
    parsed = apm.MAVLink(None).parse_char(msg.pack(MAV))
    return to_si(parsed.get_type(), raw_from_messages([parsed], [1.7e9], [1])), parsed


def test_global_position_int():
    cols, m = si(apm.MAVLink_global_position_int_message(
        12_345, 473_977_418, 85_455_939, 584_120, 100_020, -123, 456, -78, 65535))  # fmt: skip
    assert cols["t_boot_s"][0] == pytest.approx(12.345)
    assert cols["lat_deg"][0] == pytest.approx(47.3977418) and cols["lon_deg"][0] == pytest.approx(
        8.5455939
    )
    assert cols["alt_amsl_m"][0] == pytest.approx(584.12) and cols["alt_rel_m"][0] == pytest.approx(
        100.02
    )
    np.testing.assert_allclose(cols["v_ground_ned"][0], [-1.23, 4.56, -0.78])
    assert np.isnan(cols["heading"][0])  # 65535: unknown
    assert cols["sysid"][0] == 7 and boot_time_s(m) == pytest.approx(12.345)


def test_wind_from_degrees_and_its_3d_speed():
    cols, _ = si(apm.MAVLink_wind_message(-90.0, 10.0, 0.0))  # from the west (270 deg)
    np.testing.assert_allclose(cols["wind_ned"][0], [0.0, 10.0, 0.0], atol=1e-6)
    assert np.isnan(cols["t_boot_s"][0])  # WIND has no clock of its own
    # ArduPilot's speed is the 3D length: 5 m/s with 3 m/s down is 4 m/s horizontal.
    cols, _ = si(apm.MAVLink_wind_message(0.0, 5.0, 3.0))  # from the north
    np.testing.assert_allclose(cols["wind_ned"][0], [-4.0, 0.0, 3.0], atol=1e-6)


def test_wind_cov_is_toward_and_nan_stays_nan():
    cols, _ = si(
        apm.MAVLink_wind_cov_message(2_000_000, 1.5, -2.5, float("nan"), 0.1, 0.2, 0, 0, 0)
    )
    assert cols["t_boot_s"][0] == pytest.approx(2.0)
    np.testing.assert_allclose(cols["wind_ned"][0][:2], [1.5, -2.5])
    assert np.isnan(cols["wind_ned"][0][2])


def test_scaled_pressure_aoa_ssa_and_gps():
    cols, _ = si(apm.MAVLink_scaled_pressure_message(5_000, 1013.25, 0.5, 2000, 0))
    assert cols["press_abs_pa"][0] == pytest.approx(101325.0, rel=1e-6)
    assert cols["temperature_k"][0] == pytest.approx(293.15)
    cols, _ = si(apm.MAVLink_aoa_ssa_message(3_000_000, 4.0, -2.0))
    assert cols["aoa"][0] == pytest.approx(np.deg2rad(4.0)) and cols["ssa"][0] == pytest.approx(
        np.deg2rad(-2.0)
    )
    assert cols["t_boot_s"][0] == pytest.approx(3.0)
    # GPS_RAW_INT from ArduPilot stamps UNIX time: no boot time; 65535 is "unknown".
    cols, m = si(
        apm.MAVLink_gps_raw_int_message(
            1_700_000_000_000_000, 3, 0, 0, 0, 100, 100, 65535, 9000, 10
        )
    )
    assert np.isnan(cols["t_boot_s"][0]) and np.isnan(boot_time_s(m))
    assert np.isnan(cols["groundspeed_mps"][0]) and cols["course"][0] == pytest.approx(np.pi / 2)


def test_attitude_and_quaternion():
    cols, _ = si(apm.MAVLink_attitude_message(1_500, 0.1, -0.2, 3.0, 0.01, 0.02, 0.03))
    assert cols["t_boot_s"][0] == pytest.approx(1.5)
    assert cols["roll"][0] == pytest.approx(0.1) and cols["yaw"][0] == pytest.approx(3.0)
    np.testing.assert_allclose(cols["omega_body"][0], [0.01, 0.02, 0.03], rtol=1e-6)
    cols, _ = si(
        apm.MAVLink_attitude_quaternion_message(1_500, 0.5, 0.5, 0.5, 0.5, 0, 0, 0, [0, 0, 0, 0])
    )
    np.testing.assert_allclose(cols["q_wxyz"][0], [0.5, 0.5, 0.5, 0.5])
