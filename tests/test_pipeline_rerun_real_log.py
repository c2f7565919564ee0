"""A real ArduPlane log through the whole replay path into a recording, read back.

``ap_plane47_sitl_wind8_from270.tlog``: simulator wind 8 m/s from 270 deg; ArduPilot's own WIND
averaged 270.2 deg / 7.8 m/s in flight (``../shared/data/tlogs/MANIFEST.md``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_open import open_recording
from mavframes.sinks.rerun_scene import paths

LOG = "ap_plane47_sitl_wind8_from270.tlog"


@pytest.fixture(scope="module")
def real(shared_tlog, tmp_path_factory, read_rrd):
    from mavframes.pipeline import read_log

    flight = read_log(shared_tlog(LOG))
    path = tmp_path_factory.mktemp("real") / "plane.rrd"
    with open_recording("mavframes-test", rrd_path=path) as opened:
        log_columns(opened.rec, flight.vehicles)
    return flight.vehicles, read_rrd(path)


def test_real_flight_scene(real):
    vehicles, rec = real
    assert [d.vehicle.key for d in vehicles] == ["sys1_comp1"]
    d = vehicles[0]
    p = paths(d.vehicle)
    cols = [rec.column(p.frame_paths[f], "Transform3D:quaternion") for f in ("v1", "v2", "body")]
    defined = np.isfinite(d.R_body_from_ned).all(axis=(1, 2))
    assert [len(c) for c in cols] == [int(defined.sum())] * 3
    R = np.eye(3)
    for c in cols:
        R = R @ Rotation.from_quat(c.values()).as_matrix()
    np.testing.assert_allclose(R, np.swapaxes(d.R_body_from_ned[defined], 1, 2), atol=2e-6)


def test_real_wind_is_shown_as_the_autopilot_reported_it(real):
    vehicles, rec = real
    d = vehicles[0]
    p = paths(d.vehicle)
    speed_col = rec.column(p.source_plots["wind_speed"][0], "Scalars:scalars")
    speed = np.array([c[0] for c in speed_col.cells])
    direction = np.array(
        [c[0] for c in rec.column(p.source_plots["wind_from"][0], "Scalars:scalars").cells]
    )
    assert rec.static[p.source_plots["wind_speed"][0]]["SeriesLines:names"] == [
        "sys1_comp1 wind speed (WIND)"
    ]
    # the table rows of the plotted points, by their log time; airborne = above 60 m, flying
    row = np.searchsorted(
        np.round(d.aligned.t_unix_s * 1e9).astype(np.int64), speed_col.log_time_ns
    )
    airborne = (d.aligned.position_ned[row, 2] < -60.0) & (d.airspeed_tas[row] > 15.0)
    assert airborne.sum() > 1000
    assert 265.0 < np.nanmedian(direction[airborne]) < 275.0
    assert 7.0 < np.nanmedian(speed[airborne]) < 8.6
