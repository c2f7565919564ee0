"""The whole replay pipeline on real autopilot logs, held to what their recorders make true.

Facts come from ../shared/data/tlogs/MANIFEST.md (the simulator's own wind, zero-wind SITL,
bench logs that never fly) and from the autopilot's independent computation of the same angles.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes import frames
from mavframes.frames.wind_filter import WindEstimateMode
from mavframes.pipeline import read_log
from mavframes.tables import WIND_SOURCES, Undefined


@pytest.fixture(scope="module")
def flight(shared_tlog):
    cache: dict[str, object] = {}

    def get(name: str):
        if name not in cache:
            cache[name] = read_log(shared_tlog(name))
        return cache[name]

    return get


def test_plane47_wind_from_270_is_blowing_east(flight):
    fl = flight("ap_plane47_sitl_wind8_from270.tlog")
    (d,) = fl.vehicles
    a = d.aligned
    # ArduPilot sends the direction the wind comes from in -180..180: 270 arrives as -90.
    raw_dir = fl.messages["WIND"]["wind_ned"]
    assert np.nanmedian(raw_dir[:, 1]) > 5.0  # toward +east
    high = -a.position_ned[:, 2] > 60.0  # the simulator's wind is weaker below 60 m
    assert high.sum() > 3000
    wind_from = d.wind_from_deg[high]
    assert (d.wind_source[high] == WIND_SOURCES.index("WIND")).all()
    assert abs(np.nanmedian(wind_from) - 270.0) < 3.0
    assert 7.0 < np.nanmedian(d.wind_speed_horizontal[high]) < 8.5
    # The independent estimate (ground velocity, attitude, airspeed; no WIND message used)
    # recovers the simulator's 8 m/s from 270 deg (east +8 m/s, toward): RMS <= 0.3 m/s per
    # axis above 60 m (the goal; the simulator's wind is only known there), and closer
    # than ArduPilot's own WIND over the same rows. Measured: 0.15 / 0.13 m/s (north / east)
    # against ArduPilot's 0.41 / 0.72.
    truth = np.array([0.0, 8.0])
    est = d.wind_estimate.wind_ned[:, :2]
    ap = a.wind_autopilot_ned[:, :2]
    rows = high & np.isfinite(est).all(axis=1) & np.isfinite(ap).all(axis=1)
    assert rows.sum() > 0.99 * high.sum()  # the estimate starts 10 s after take-off
    rms_est = np.sqrt(np.mean((est[rows] - truth) ** 2, axis=0))
    rms_ap = np.sqrt(np.mean((ap[rows] - truth) ** 2, axis=0))
    assert np.all(rms_est <= 0.3), rms_est
    assert np.all(rms_est < rms_ap), (rms_est, rms_ap)
    assert (d.wind_estimate.mode[rows] == WindEstimateMode.SMOOTHED).mean() > 0.8


@pytest.mark.parametrize(
    "name", ["ap_plane47_sitl_wind8_from270.tlog", "ap_plane45_sitl_arspd.tlog"]
)
def test_alpha_beta_agree_with_the_autopilots_aoa_ssa(flight, name):
    (d,) = flight(name).vehicles
    a = d.aligned
    flying = d.airspeed_tas > 15.0
    da = np.rad2deg(np.abs(frames.wrap_pi(d.alpha - a.aoa_autopilot)))[flying]
    db = np.rad2deg(np.abs(frames.wrap_pi(d.beta - a.ssa_autopilot)))[flying]
    assert np.isfinite(da).mean() > 0.95
    # ArduPilot computes AOA/SSA from its own EKF attitude, velocity and wind: the same angles
    # by an independent implementation; alignment and float32 telemetry leave a small spread.
    assert np.nanpercentile(da, 50) < 0.1 and np.nanpercentile(da, 95) < 0.5
    assert np.nanpercentile(db, 50) < 0.1 and np.nanpercentile(db, 95) < 0.5


def test_quadplane_zero_wind_identities(flight):
    (d,) = flight("ap_quadplane310_sitl_uavlogviewer.tlog").vehicles
    rows = d.wind_source == WIND_SOURCES.index("WIND")
    assert rows.mean() > 0.95
    assert np.all(d.wind_ned[rows] == 0.0)
    # V_w = 0: V_a = V_g exactly, the body velocities coincide, gamma = gamma_a.
    np.testing.assert_allclose(d.airspeed_tas[rows], d.groundspeed_3d[rows], rtol=1e-12)
    np.testing.assert_array_equal(d.v_air_body[rows], d.v_ground_body[rows])
    both = rows & np.isfinite(d.flight_path) & np.isfinite(d.air_flight_path)
    assert both.sum() > 100
    np.testing.assert_allclose(d.flight_path[both], d.air_flight_path[both], atol=1e-12)


@pytest.mark.parametrize(
    "name", ["real_plane_bench_rbunge.tlog", "real_plane_bench_dronekit2014.tlog"]
)
def test_bench_logs_report_no_angles_from_noise(flight, name):
    (d,) = flight(name).vehicles
    a = d.aligned
    assert np.nanmax(a.airspeed_reported) > 0.5 or name.endswith("2014.tlog")
    assert np.isnan(d.alpha).all() and np.isnan(d.beta).all()
    # Each row says why: the airspeed is below the threshold (or no velocity / wind).
    assert np.all(
        d.undefined & (Undefined.LOW_AIRSPEED | Undefined.NO_VELOCITY | Undefined.STALE_VELOCITY)
    )


def test_tiltrotor_at_rest_has_no_alpha_where_the_autopilot_says_minus_89(flight):
    (d,) = flight("ap_tiltrotor46_sitl_ground.tlog").vehicles
    assert d.vehicle.sysid == 2 and d.vehicle.type_name == "VTOL_TILTROTOR"
    aoa = np.rad2deg(d.aligned.aoa_autopilot)
    assert np.nanmin(aoa) < -80.0  # the autopilot's own AOA at zero airspeed
    assert np.isnan(d.alpha).all()


@pytest.mark.parametrize("name", ["real_sub_badframes.tlog", "real_sub_small.tlog"])
def test_submarine_gets_no_air_data_and_says_why(flight, name):
    fl = flight(name)
    (d,) = fl.vehicles
    assert d.vehicle.type_name == "SUBMARINE" and not d.vehicle.flies
    assert np.all(d.undefined & Undefined.NOT_AIRCRAFT)
    for col in (d.airspeed_tas, d.alpha, d.beta, d.air_flight_path):
        assert np.isnan(col).all()
    assert len(d) > 5000  # every attitude sample still has a row (attitude, course...)
    assert np.isfinite(d.R_body_from_ned).all()


def test_rover_in_wind_keeps_the_wind_but_no_air_data(flight):
    (d,) = flight("rover_sitl_wind3_speedup.tlog").vehicles
    assert not d.vehicle.flies
    assert 2.5 < np.nanmedian(d.wind_speed_horizontal) < 3.5
    assert np.isnan(d.alpha).all()
    # The tlog clock is sped up (12 s) while the boot clock spans ~300 s: the velocity aligns on
    # the boot clock, so it is fresh at nearly every row.
    assert np.ptp(d.aligned.t_unix_s) < 20 and np.ptp(d.aligned.t_boot_s) > 250
    assert np.isfinite(d.aligned.v_ground_ned).all(axis=-1).mean() > 0.95


def test_copter_without_wind_message_gets_no_made_up_wind(flight):
    """A multirotor's VFR_HUD airspeed (a ground-speed figure, below 5 m/s for 90 % of this
    flight) never keeps the wind filter's airspeed valid for its 10 s airborne confirmation: no
    estimate, and the wind is undefined with its reason rather than guessed."""
    (d,) = flight("real_copter_dronekit_flight.tlog").vehicles
    names = {WIND_SOURCES[i] for i in np.unique(d.wind_source)}
    assert names == {"none"}
    assert (d.wind_estimate.mode == 0).all()
    assert np.all(d.undefined & Undefined.NO_WIND)
    assert np.isnan(d.wind_speed_horizontal).all()
