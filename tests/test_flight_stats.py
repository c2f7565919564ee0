"""Per-vehicle statistics (:mod:`mavframes.flight_stats`): hand-worked residuals, and a simulated
flight whose wind and length are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.checks import check
from mavframes.flight_stats import Residual, vehicle_stats
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.tables import FLAG_KINDS, Flag


def test_residual_statistics_by_hand():
    r = Residual.of(np.array([-3.0, 1.0, np.nan, 2.0, -0.5]))
    assert r.samples == 4
    assert r.median == pytest.approx(0.25)  # of -3, -0.5, 1, 2
    assert r.median_abs == pytest.approx(1.5)  # of 0.5, 1, 2, 3
    assert r.p95_abs == pytest.approx(2.85)  # linear between 2 and 3 at 0.95 * 3 = 2.85
    assert Residual.of(np.array([np.nan])).samples == 0 and np.isnan(Residual.of(None).median)


def test_a_simulated_flight_gives_its_wind_length_and_flag_totals(tmp_path):
    sim = SimConfig(duration_s=150.0, wind_speed_mps=6.0, wind_from_deg=45.0, sysid=4)
    write_tlog(tmp_path / "f.tlog", config=sim, extra_streams=False)
    (d,) = read_log(tmp_path / "f.tlog").vehicles
    assert check(d) == []
    fake = [
        Flag("STALE", 4, 1, 0, 10, 100.0, 107.5, ""),
        Flag("STALE", 4, 1, 20, 30, 120.0, 121.0, ""),
    ]
    st = vehicle_stats(d, fake)
    assert (st.sysid, st.compid, st.rows) == (4, 1, 1500)
    assert st.duration_s == pytest.approx(149.9)  # 1500 samples at 10 Hz
    assert st.start_unix_s == pytest.approx(sim.start_unix_s + sim.boot_offset_s + 0.001)
    # from 45 deg: the air moves toward 225 deg, (-6 cos 45, -6 sin 45) NED
    assert st.wind_mean_n_mps == pytest.approx(-6 * np.cos(np.pi / 4), abs=0.01)
    assert st.wind_mean_e_mps == pytest.approx(-6 * np.sin(np.pi / 4), abs=0.01)
    assert st.wind_mean_from_deg == pytest.approx(45.0, abs=0.1)
    assert st.wind_max_mps == pytest.approx(6.0, abs=0.01) and st.wind_source == "WIND"
    assert set(st.flags) == set(FLAG_KINDS)
    assert st.flags["STALE"].spans == 2 and st.flags["STALE"].total_s == pytest.approx(8.5)
    assert st.flags["DEAD_PITOT"].spans == 0 and st.flags["DEAD_PITOT"].total_s == 0.0
    # the simulator's airspeed is exact, so the wind triangle closes and alpha matches AOA_SSA
    assert st.airspeed_residual_mps.p95_abs < 0.05 and st.alpha_minus_aoa_deg.p95_abs < 0.01
    assert st.airspeed_scale_samples > 0 and st.airspeed_scale == pytest.approx(1.0, abs=0.01)


#: The flights table as it was written by hand (name:type, in order, types as pyarrow names
#: them without spaces), worked out again here.
FLIGHTS = """
log_id:string log_path:string log_bytes:int64 log_format:string mavframes_version:string
sysid:int32 compid:int32 vehicle_type:string autopilot:string flies:bool firmware:string
start_time:timestamp[us,tz=UTC] duration_s:double airborne_s:double distance_m:double rows:int64
wind_mean_n_mps:double wind_mean_e_mps:double wind_mean_speed_mps:double
wind_mean_from_deg:double wind_max_mps:double wind_source:string airspeed_scale:double
airspeed_scale_sigma:double airspeed_scale_samples:int64 airspeed_calibration:string
airspeed_param:string airspeed_param_old:double airspeed_param_new:double
alpha_minus_aoa_median_deg:double alpha_minus_aoa_median_abs_deg:double
alpha_minus_aoa_p95_abs_deg:double alpha_minus_aoa_samples:int64
beta_minus_ssa_median_deg:double beta_minus_ssa_median_abs_deg:double
beta_minus_ssa_p95_abs_deg:double beta_minus_ssa_samples:int64
airspeed_residual_median_mps:double airspeed_residual_median_abs_mps:double
airspeed_residual_p95_abs_mps:double airspeed_residual_samples:int64
wind_estimate_minus_autopilot_median_mps:double wind_estimate_minus_autopilot_median_abs_mps:double
wind_estimate_minus_autopilot_p95_abs_mps:double wind_estimate_minus_autopilot_samples:int64
flag_dead_pitot_spans:int64 flag_dead_pitot_s:double flag_triangle_open_spans:int64
flag_triangle_open_s:double flag_wind_reversed_spans:int64 flag_wind_reversed_s:double
flag_velocity_mismatch_spans:int64 flag_velocity_mismatch_s:double flag_stale_spans:int64
flag_stale_s:double flag_wind_coasting_spans:int64 flag_wind_coasting_s:double
records_kept:int64 records_damaged:int64 bad_crc:int64 bad_flags:int64 unknown_id:int64
bytes_skipped:int64 truncated_bytes:int64 sender_damaged:int64 sender_lost:int64 note:string
"""


def test_the_flights_columns_of_the_statistics_come_from_their_definitions(tmp_path):
    from mavframes.fleet.work import FLIGHT_COLUMNS, FLIGHTS_SCHEMA
    from mavframes.flight_stats import STAT_COLUMNS, stat_values

    names = [c.split(":")[0] for c in FLIGHTS.split()]
    assert [f"{n}:{str(t).replace(' ', '')}" for n, t, _ in FLIGHT_COLUMNS] == FLIGHTS.split()
    assert FLIGHTS_SCHEMA.names == names and not FLIGHTS_SCHEMA.metadata
    docs = {n: doc for n, _, doc in FLIGHT_COLUMNS}
    assert docs["sysid"] == "MAVLink system id of the vehicle (null: no vehicle in the log)"
    assert docs["beta_minus_ssa_p95_abs_deg"] == "beta_minus_ssa: 95th percentile of |.| [deg]"
    assert docs["flag_stale_s"] == "STALE: total duration [s]"
    # every statistic's value fills its columns (and only those)
    write_tlog(tmp_path / "f.tlog", config=SimConfig(duration_s=60.0), extra_streams=False)
    (d,) = read_log(tmp_path / "f.tlog").vehicles
    st = vehicle_stats(d, [Flag("STALE", 1, 1, 0, 10, 100.0, 102.5, "")])
    values = stat_values(st)
    assert list(values) == [c.name for columns in STAT_COLUMNS.values() for c in columns]
    assert values["start_time"] == int(st.start_unix_s * 1e6) and values["rows"] == st.rows
    assert values["flag_stale_spans"] == 1 and values["flag_stale_s"] == pytest.approx(2.5)
    assert values["alpha_minus_aoa_samples"] == st.alpha_minus_aoa_deg.samples
    assert "airspeed_scale" not in values  # the flights table has the calibration's
