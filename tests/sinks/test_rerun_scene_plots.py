"""Plots that read right: angles break at a wrap, titles carry units, legends stay out of the way.

Truth: the synthetic flights' heading (which turns through +-180 deg) and the layout read back.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_open import open_recording
from mavframes.sinks.rerun_rows import wrap_breaks
from mavframes.sinks.rerun_scene import PLOT_SPECS, paths

from support.rrd import Recording


@pytest.fixture(scope="module")
def replay(tmp_path_factory, flight1):
    path = tmp_path_factory.mktemp("plots") / "plots.rrd"
    opened = open_recording("mavframes-test", rrd_path=path)
    log_columns(opened.rec, [flight1[0]])
    opened.close()
    return Recording(path)


def test_wrap_breaks_by_hand():
    v = np.array([[170.0, 10.0], [-175.0, 12.0], [-170.0, np.nan], [175.0, 20.0]])
    assert wrap_breaks(v, None).tolist() == [[False, False], [True, False], [False, False],
                                             [True, False]]  # fmt: skip
    assert wrap_breaks(v[:1], np.array([-179.0, 0.0])).tolist() == [[True, False]]


def test_heading_lines_never_cross_the_panel(replay, flight1):
    d, truth = flight1
    psi_deg = np.rad2deg(truth.heading)
    assert np.abs(np.diff(psi_deg)).max() > 300  # the flight does wrap at +-180 deg
    col = replay.column(paths(d.vehicle).plots["heading"], "Scalars:scalars")
    values = np.array([c for c in col.cells], dtype=np.float64)  # (rows, psi chi chi_c)
    for k, name in enumerate(("psi", "chi", "chi_c")):
        v = values[:, k]
        both = np.isfinite(v[1:]) & np.isfinite(v[:-1])
        assert (np.abs(np.diff(v))[both] <= 180.0).all(), name  # no line across the panel
    # One NaN row 1 ns before each wrap, and no other extra row.
    wraps = int(np.count_nonzero(np.abs(np.diff(psi_deg)) > 180.0))
    chi = np.rad2deg(d.course)
    wraps_chi = np.abs(np.diff(chi)) > 180.0
    extra = len(col) - len(d)
    assert extra >= wraps and extra <= wraps + int(wraps_chi.sum()) + 2
    gaps = np.flatnonzero(np.isnan(values[:, 0]))
    assert len(gaps) >= wraps
    for g in gaps[:5]:
        assert col.log_time_ns[g + 1] - col.log_time_ns[g] == 1  # just before its sample


def test_every_panel_title_carries_its_unit_and_fits(replay):
    titles = [v["name"] for v in replay.views() if v["class"] == "TimeSeries"]
    assert len(titles) == sum(1 for s in PLOT_SPECS if s.view is None)
    for title in titles:
        unit = title[title.rindex("[") + 1 : title.rindex("]")]
        assert unit in ("m/s", "deg"), title
        assert len(title) <= 34, title  # shown whole in a 300-pixel panel header


def test_legends_do_not_cover_the_plots(replay):
    for v in replay.views():
        if v["class"] != "TimeSeries":
            continue
        legend = v["store"][f"{v['entity']}/PlotLegend"]
        assert legend["PlotLegend:visible"] == [False], v["name"]
