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
