"""The wind "from" convention and the wind triangle, held to hand-worked cases and to each other."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavframes import frames as fr


@pytest.mark.parametrize(
    "from_deg,expected_ned",
    [
        (270.0, [0.0, 10.0, 0.0]),  # a westerly blows toward the east
        (-90.0, [0.0, 10.0, 0.0]),  # ArduPilot's WIND sends 270 deg as -90 deg: the same wind
        (0.0, [-10.0, 0.0, 0.0]),  # a northerly blows toward the south
        (90.0, [0.0, -10.0, 0.0]),
        (180.0, [10.0, 0.0, 0.0]),
        (225.0, [10.0 / np.sqrt(2), 10.0 / np.sqrt(2), 0.0]),  # from the south-west, toward NE
    ],
)
def test_wind_from_degrees_to_ned(from_deg, expected_ned):
    np.testing.assert_allclose(fr.wind_ned_from_meteo(10.0, from_deg), expected_ned, atol=1e-12)


def test_wind_ned_back_to_meteo_and_the_down_component():
    speed, from_deg = fr.meteo_from_wind_ned(np.array([[0.0, 10.0, 0.0], [3.0, -4.0, 1.0]]))
    np.testing.assert_allclose(speed, [10.0, 5.0])
    # North +3, east -4: the air moves toward the north-west, so it comes from the south-east,
    # 180 - atan(4/3) = 126.87 deg.
    np.testing.assert_allclose(from_deg, [270.0, 180.0 - np.rad2deg(np.arctan2(4.0, 3.0))])
    assert fr.wind_ned_from_meteo(2.0, 0.0, down_mps=-0.5)[2] == -0.5
    # Calm: no direction.
    assert np.isnan(fr.meteo_from_wind_ned(np.zeros(3))[1])


@settings(max_examples=300)
@given(st.floats(0.2, 40.0), st.floats(-180.0, 540.0))
def test_meteo_round_trip(speed, from_deg):
    s, d = fr.meteo_from_wind_ned(fr.wind_ned_from_meteo(speed, from_deg))
    assert s == pytest.approx(speed)
    assert 0.0 <= d < 360.0
    assert fr.wrap_180_deg(d - from_deg) == pytest.approx(0.0, abs=1e-9)


@settings(max_examples=300)
@given(
    st.floats(12.0, 40.0),
    st.floats(-np.pi, np.pi),
    st.floats(-0.3, 0.3),
    st.floats(-8.0, 8.0),
    st.floats(-8.0, 8.0),
    st.floats(-1.0, 1.0),
)
def test_forward_triangle_and_the_textbook_solution_agree(va, psi, gamma_a, wn, we, wd):
    wind = np.array([wn, we, wd])
    vg, chi, gamma = fr.ground_from_air(va, psi, gamma_a, wind)
    # The ground vector closes the triangle: V_g = V_a + V_w.
    vg_ned = fr.v_air_ned_along_heading(va, psi, gamma_a) + wind
    assert vg == pytest.approx(np.linalg.norm(vg_ned))
    # Solving from the course and flight path gives back the ground speed, heading and gamma_a.
    vg2, psi2, gamma_a2 = fr.solve_wind_triangle(va, chi, gamma, wind)
    assert vg2 == pytest.approx(vg, abs=1e-9)
    assert fr.wrap_pi(psi2 - psi) == pytest.approx(0.0, abs=1e-9)
    assert gamma_a2 == pytest.approx(gamma_a, abs=1e-9)


def test_textbook_triangle_hand_worked():
    # 20 m/s airspeed, wind from 270 at 10 m/s, north course, level: psi = -30 deg, V_g = 17.32.
    wind = fr.wind_ned_from_meteo(10.0, 270.0)
    vg, psi, gamma_a = fr.solve_wind_triangle(20.0, 0.0, 0.0, wind)
    assert vg == pytest.approx(np.sqrt(300.0))
    assert np.rad2deg(psi) == pytest.approx(-30.0)
    assert gamma_a == pytest.approx(0.0, abs=1e-12)
    # A 25 m/s headwind outruns 20 m/s of airspeed: no positive ground speed along a north course.
    assert np.isnan(fr.solve_wind_triangle(20.0, 0.0, 0.0, fr.wind_ned_from_meteo(25.0, 0.0))[0])
    # Climbing into still air at gamma = 5 deg: gamma_a equals gamma and V_g equals V_a.
    vg, psi, gamma_a = fr.solve_wind_triangle(20.0, 1.0, np.deg2rad(5.0), np.zeros(3))
    assert (vg, psi, gamma_a) == pytest.approx((20.0, 1.0, np.deg2rad(5.0)))
    # Rising air (w_d = -1 m/s) lifts the ground path: gamma_a < gamma for the same climb.
    _, _, gamma_a = fr.solve_wind_triangle(20.0, 1.0, np.deg2rad(5.0), np.array([0, 0, -1.0]))
    assert gamma_a < np.deg2rad(5.0)
