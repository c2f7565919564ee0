"""The wind filter through the whole pipeline (tlog -> ingest -> align -> derive), on flights
whose wind is known by construction, without any wind message.

Two independent flight models:

* the built-in simulator (kinematic, exact attitude and air data, ArduPlane-like MAVLink with
  the EAS in VFR_HUD), 20-minute flights at 1,100 m AMSL (TAS about 5 % above EAS);
* JSBSim's c172x flown by a small autopilot (``tests/support/jsbsim_flight.py``): two laps of
  a survey box (60-90 s legs, 90 deg turns) at 40 m/s TAS and 1,100 m, written as an ArduPlane
  tlog (EAS in VFR_HUD, SCALED_PRESSURE from JSBSim's atmosphere, no WIND).

Goals (the issue's), after the first 120 s, per horizontal axis: replay (RTS-smoothed) RMS
<= 0.3 m/s, live (causal) RMS <= 0.5 m/s, airspeed scale within 0.5 % of the truth. The
truth includes the turbulence, so what is left is gusts faster than the filter can follow,
the causal lag behind a veering wind, and, causally, the drift of the wind across the track
during a slip (the sideslip cannot be fused there; the smoother bridges it from both sides).
The airspeed scale is seen only in turns, whose number limits it (see
``tests/frames/test_wind_filter.py``); 20-minute simulator flights and the two JSBSim laps give
it to 0.1-0.4 %.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from pymavlink import mavutil

from mavframes import derive as dv
from mavframes.calibration import airspeed_calibration, params_of
from mavframes.config import Config
from mavframes.frames import wind_filter as wf
from mavframes.live import LiveMonitor
from mavframes.pipeline import enum_names, read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.sim.flight import Flight
from mavframes.tables import WIND_SOURCES, Undefined, concat_rows

from support.jsbsim_flight import box_legs, fly
from support.jsbsim_flight import write_tlog as write_jsbsim_tlog

SKIP_S = 120.0
NO_WIND = {"WIND": 0}
SIM_FLIGHTS = {
    "sim_box": dict(plan="box", wind_speed_mps=12.0, wind_from_deg=240.0),
    "sim_veer": dict(
        plan="box",
        wind_speed_mps=9.0,
        wind_veer_deg_per_min=22.0,
        wind_swing_mps=2.0,
        wind_swing_period_s=240.0,
        turbulence_mps=0.3,
    ),
    "sim_slips": dict(
        plan="box_slips",
        wind_speed_mps=9.0,
        wind_veer_deg_per_min=-22.0,
        wind_swing_mps=2.0,
        wind_swing_period_s=240.0,
        turbulence_mps=0.3,
    ),
}
JSBSIM_FLIGHTS = {
    "jsbsim_box": dict(wind_speed_mps=12.0, wind_from_deg=240.0, legs=box_legs(laps=2)),
    "jsbsim_veer": dict(
        wind_speed_mps=9.0,
        wind_from_deg=200.0,
        wind_veer_deg_per_min=22.0,
        wind_swing_mps=2.0,
        wind_swing_period_s=240.0,
        turbulence_mps=0.3,
        legs=box_legs(laps=2),
    ),
    "jsbsim_slips": dict(
        wind_speed_mps=10.0,
        wind_from_deg=300.0,
        turbulence_mps=0.3,
        legs=box_legs(slips_deg=(6.0, -8.0, 5.0), skid_beta_deg=-5.0, laps=2),
    ),
}
#: The JSBSim slip flight's log has RAW_IMU (the lateral specific force shows the slips too).
IMU = {"jsbsim_slips"}
#: The JSBSim box's pitot reads 2 % high, and the log carries ARSPD_RATIO = 2.0.
PITOT_SCALE = {"jsbsim_box": 1.02}
ARSPD_RATIO = 2.0


def _causal(d):
    """The live path's numbers on the same rows: the causal filter over the aligned table."""
    cfg = dv.filter_config(dv.DeriveConfig())
    args = dv.filter_inputs(d.aligned, d.airspeed_reported_tas, slice(None))
    return wf.filter_wind(*args, smooth=False, config=cfg)


def _errors(d, truth_wind_ned, t_s, truth_scale):
    keep = t_s >= SKIP_S
    smooth = d.wind_estimate.wind_ned[keep, :2] - truth_wind_ned[keep, :2]
    causal = _causal(d).wind_ned[keep, :2] - truth_wind_ned[keep, :2]
    k = d.wind_estimate.airspeed_scale[-1]
    return {
        "smoothed_rms": np.sqrt(np.mean(smooth**2, axis=0)),
        "causal_rms": np.sqrt(np.mean(causal**2, axis=0)),
        "scale_error": k / truth_scale - 1.0,
    }


@pytest.fixture(scope="module")
def sim_results(tmp_path_factory):
    out = {}
    for name, kw in SIM_FLIGHTS.items():
        cfg = SimConfig(duration_s=1200.0, home_alt_amsl_m=1100.0, rates_hz=NO_WIND, **kw)
        path = tmp_path_factory.mktemp("wind") / f"{name}.tlog"
        write_tlog(path, config=cfg, extra_streams=False)
        (d,) = read_log(path).vehicles
        t = d.aligned.t_boot_s - cfg.boot_offset_s
        truth = Flight(cfg).truth(t)
        out[name] = (d, _errors(d, truth.wind_ned, t, 1.0))
    return out


@pytest.fixture(scope="module")
def jsbsim_flights():
    """Each JSBSim flight, flown once for the module."""
    return {name: fly(alt_m=1100.0, **kw) for name, kw in JSBSIM_FLIGHTS.items()}


@pytest.fixture(scope="module")
def jsbsim_results(tmp_path_factory, jsbsim_flights):
    out = {}
    for name, f in jsbsim_flights.items():
        path = tmp_path_factory.mktemp("wind") / f"{name}.tlog"
        scale = PITOT_SCALE.get(name, 1.0)
        write_jsbsim_tlog(
            path, f, eas_scale=scale, params={"ARSPD_RATIO": ARSPD_RATIO}, with_imu=name in IMU
        )
        fl = read_log(path)
        (d,) = fl.vehicles
        assert len(d) == len(f)  # one row per recorded sample: the truth lines up by index
        out[name] = (fl, d, _errors(d, f.wind_ned, f.t_s, 1.0 / scale))
    return out


@pytest.mark.parametrize("name", SIM_FLIGHTS)
def test_sim_flights_meet_the_goals(name, sim_results):
    d, e = sim_results[name]
    assert (d.wind_source == WIND_SOURCES.index("estimate")).mean() > 0.95
    assert np.all(e["smoothed_rms"] <= 0.3), e
    assert np.all(e["causal_rms"] <= 0.5), e
    assert abs(e["scale_error"]) <= 0.005, e


@pytest.mark.parametrize("name", JSBSIM_FLIGHTS)
def test_jsbsim_flights_meet_the_goals(name, jsbsim_results):
    _, d, e = jsbsim_results[name]
    assert d.aligned.sources.imu == ("RAW_IMU" if name in IMU else "none")
    assert np.all(e["smoothed_rms"] <= 0.3), e
    assert np.all(e["causal_rms"] <= 0.5), e
    assert abs(e["scale_error"]) <= 0.005, e


def test_slips_coast_and_are_flagged(sim_results):
    from mavframes.checks import check

    d, _ = sim_results["sim_slips"]
    flags = [f for f in check(d) if f.kind == "WIND_COASTING"]
    cfg = SimConfig(duration_s=1200.0, plan="box_slips")
    flight = Flight(cfg)
    period = flight.profile.period_s
    slips = [
        (float(a) + lap * period, float(a + s.duration_s) + lap * period)
        for lap in range(int(cfg.duration_s // period) + 1)
        for s, a in zip(flight.segments, flight.profile.starts, strict=True)
        if s.name.startswith(("sideslip", "skid")) and a + lap * period + s.duration_s < 1200.0
    ]
    starts = np.array([f.t_start_s - cfg.boot_offset_s for f in flags])
    for a, b in slips:  # every slip and skid has its coasting span, starting inside it
        assert np.any((starts > a) & (starts < b)), (a, b, starts)
    assert all("the wind in use" in f.detail for f in flags)  # no WIND message: it is in use
    coasting = d.undefined & Undefined.WIND_COASTING
    assert 0.05 < np.mean(coasting != 0) < 0.4


def test_the_imu_lateral_force_is_aligned_and_sees_the_slips(jsbsim_results, jsbsim_flights):
    """RAW_IMU's y acceleration reaches the aligned table in m/s^2 (JSBSim's own specific
    force, to the mG rounding), and it is large where JSBSim slips."""
    _, d, _ = jsbsim_results["jsbsim_slips"]
    a = d.aligned
    f = jsbsim_flights["jsbsim_slips"]
    np.testing.assert_allclose(a.lateral_accel_mps2, f.accel_body_mps2[:, 1], atol=0.006)
    slipping = np.abs(np.rad2deg(f.beta)) > 4.0
    assert np.median(np.abs(a.lateral_accel_mps2[slipping])) > 0.3
    assert np.median(np.abs(a.lateral_accel_mps2[~slipping])) < 0.1


def test_calibration_turns_the_scale_into_arspd_ratio(jsbsim_results):
    """The JSBSim box's pitot reads 2 % high: k = 1/1.02 and ARSPD_RATIO 2.0 -> 2.0 k^2."""
    fl, d, e = jsbsim_results["jsbsim_box"]
    cal = airspeed_calibration(d, params_of(fl.messages, 1, 1))
    assert cal is not None and cal.well_determined and cal.change
    assert cal.param == "ARSPD_RATIO" and cal.old_value == pytest.approx(ARSPD_RATIO)
    expected = ARSPD_RATIO / PITOT_SCALE["jsbsim_box"] ** 2
    assert cal.new_value == pytest.approx(expected, rel=0.01)  # k within 0.5 %: k^2 within 1 %
    assert "ARSPD_RATIO 2 -> " in cal.text
    # a pitot that is right: no change suggested
    _, d_ok, _ = jsbsim_results["jsbsim_veer"]
    ok = airspeed_calibration(d_ok, {"ARSPD_RATIO": ARSPD_RATIO})
    assert ok is not None and ok.well_determined and not ok.change


def test_calibration_of_a_px4_pitot_scales_its_airspeed(jsbsim_results):
    """The same 2 %-high pitot on a PX4 vehicle: PX4 scales the airspeed, so ASPD_SCALE_1 (or
    ASPD_SCALE, its name before PX4 1.13) becomes old x k."""
    _, d, _ = jsbsim_results["jsbsim_box"]
    vehicle = dataclasses.replace(d.vehicle, autopilot=12)  # MAV_AUTOPILOT_PX4
    px4 = dataclasses.replace(d, aligned=dataclasses.replace(d.aligned, vehicle=vehicle))
    k = 1.0 / PITOT_SCALE["jsbsim_box"]
    for name in ("ASPD_SCALE_1", "ASPD_SCALE"):
        cal = airspeed_calibration(px4, {name: 1.0})
        assert cal is not None and cal.change and cal.param == name
        assert cal.new_value == pytest.approx(k, rel=0.005)
        assert f"{name} 1 -> " in cal.text
    unknown = airspeed_calibration(px4, {})
    assert unknown.param == "ASPD_SCALE_1" and unknown.old_value is None
    assert "(not in the log)" in unknown.text


def test_live_numbers_equal_the_filters_batch_run(tmp_path):
    """A real LiveMonitor fed the tlog's messages one by one (pymavlink parsing, as received)
    gives, row for row, the numbers of the causal filter run once over the same rows."""
    cfg = SimConfig(duration_s=240.0, plan="box_slips", rates_hz=NO_WIND, wind_speed_mps=9.0)
    path = tmp_path / "live.tlog"
    write_tlog(path, config=cfg, extra_streams=False)
    config = Config()
    mon = LiveMonitor(config, config.derive, enum_names("ardupilotmega"))
    rows = []
    log = mavutil.mavlink_connection(str(path), dialect="ardupilotmega")
    while (msg := log.recv_match()) is not None:
        rows += mon.feed(msg._timestamp, msg)
    rows += mon.flush()
    (d,) = [concat_rows([r for r in rows if r.vehicle.sysid == 1])]
    assert len(d) > 2000
    batch = _causal(d)
    live = d.wind_estimate.wind_ned
    assert np.isfinite(live[300:]).all()
    np.testing.assert_allclose(live, batch.wind_ned, rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        d.wind_estimate.wind_sigma_ned, batch.wind_sigma_ned, rtol=0, atol=1e-9
    )
    np.testing.assert_array_equal(d.wind_estimate.mode, batch.mode)


def test_plane47_bin_against_the_simulators_own_wind():
    """ArduPlane SITL's DataFlash log carries SITL's true wind per sample (SIM_TRUTH): above
    60 m (SIM_WIND_T_ALT; the wind is weaker below) the estimate is within 0.3 m/s RMS per axis
    and better than ArduPilot's own (EKF3) wind on the same rows. Measured: 0.15 / 0.12 m/s
    (north / east) against the EKF's 0.41 / 0.72."""
    from mavframes.ingest.resample import sample_interp
    from mavframes.pipeline import read_log

    from support.dataflash import shared_bin
    from support.shared import PLANE47_WIND_BIN

    flight = read_log(shared_bin(PLANE47_WIND_BIN))
    (d,) = flight.vehicles
    a, m = d.aligned, flight.source.messages
    truth = m["SIM_TRUTH"]
    w_true = sample_interp(truth["t_boot_s"], truth["wind_ned"], a.t_boot_s, 0.1)
    pos = m["GLOBAL_POSITION_INT"]
    height = sample_interp(pos["t_boot_s"], pos["alt_rel_m"], a.t_boot_s, 1.0)
    est, ap = d.wind_estimate.wind_ned[:, :2], a.wind_autopilot_ned[:, :2]
    rows = (height > 60.0) & np.isfinite(w_true[:, :2]).all(axis=1)
    rows &= np.isfinite(est).all(axis=1) & np.isfinite(ap).all(axis=1)
    assert rows.sum() > 3000
    rms_est = np.sqrt(np.mean((est[rows] - w_true[rows, :2]) ** 2, axis=0))
    rms_ap = np.sqrt(np.mean((ap[rows] - w_true[rows, :2]) ** 2, axis=0))
    assert np.all(rms_est <= 0.3), rms_est
    assert np.all(rms_est < rms_ap), (rms_est, rms_ap)
