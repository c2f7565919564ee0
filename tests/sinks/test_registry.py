"""The column registry: the export's schema and the plots' lines come from one table."""

from __future__ import annotations

import dataclasses

import numpy as np

from mavframes import frames
from mavframes.sinks import registry
from mavframes.sinks.export import COLUMNS, to_table
from mavframes.sinks.rerun_rows import scene_rows
from mavframes.sinks.rerun_scene import PLOT_SPECS, SceneStyle


def test_the_export_is_the_registry_in_order(flight1):
    d = flight1[0]
    table = to_table([d])
    # every column that is a formula of the table; the flight's modes only when given
    assert table.column_names == [c.name for c in registry.OUTPUT_COLUMNS if c.value is not None]
    assert table.column_names == [c.name for c in registry.TABLE_COLUMNS]
    modes = np.where(np.arange(len(d)) < 5, "", "AUTO")
    with_modes = to_table([d], [modes])
    assert with_modes.column_names == [c.name for c in registry.OUTPUT_COLUMNS]
    assert with_modes.column_names == table.column_names + ["mode"]  # as it was: last
    assert with_modes["mode"].type == "string" and with_modes["mode"].to_pylist() == list(modes)
    assert registry.BY_NAME["mode"].value is None and registry.BY_NAME["mode"].unit == ""
    # The documented columns (README, "Replay, export, info"), written out here: a public
    # interface, so they come first, in this order, under these names.
    documented = (
        "time_unix_s time_boot_s sysid compid roll_deg pitch_deg yaw_deg vn_mps ve_mps vd_mps"
        " groundspeed_mps wind_n_mps wind_e_mps wind_d_mps wind_speed_mps wind_from_deg"
        " wind_source u_mps v_mps w_mps ur_mps vr_mps wr_mps airspeed_mps airspeed_reported_mps"
        " alpha_deg beta_deg course_deg crab_deg flight_path_deg air_flight_path_deg"
        " aoa_autopilot_deg ssa_autopilot_deg"
    ).split()
    assert table.column_names[: len(documented)] == documented
    assert COLUMNS[: len(documented)] == tuple(documented)
    # Added columns agree with the ones they are computed beside (independent formula here).
    t = table.to_pydict()
    speed = np.hypot(t["wind_estimate_n_mps"], t["wind_estimate_e_mps"])
    ok = np.isfinite(speed) & (speed > 0.1)
    np.testing.assert_allclose(np.asarray(t["wind_estimate_speed_mps"])[ok], speed[ok])
    np.testing.assert_allclose(t["groundspeed_reported_mps"], d.aligned.groundspeed_reported)


def test_every_plot_line_is_a_registered_column(flight1):
    d = flight1[0]
    rows = scene_rows(d, SceneStyle())
    by_key = {p.key: p for p in PLOT_SPECS}
    assert [p.key for p in PLOT_SPECS] == [p.key for p in registry.PANELS]
    for panel in registry.PANELS:
        if panel.by_wind_source:
            continue
        cols = registry.panel_columns(panel.key)
        assert [s.name for s in by_key[panel.key].series] == [c.series.name for c in cols]
        assert rows.scalars[panel.key].shape == (len(d), len(cols))
    # The heading plot draws psi in (-180, 180] where the export gives [0, 360): one angle.
    (j,) = [i for i, s in enumerate(by_key["heading"].series) if s.name == "psi"]
    psi_plot = rows.scalars["heading"][:, j]
    yaw_export = np.asarray(to_table([d]).column("yaw_deg"))
    ok = np.isfinite(yaw_export)
    assert np.all((psi_plot[ok] > -180.0) & (psi_plot[ok] <= 180.0))
    np.testing.assert_allclose(frames.wrap_180_deg(psi_plot[ok] - yaw_export[ok]), 0.0, atol=1e-9)


def test_the_wind_sources_are_one_table_of_codes_names_and_colours(flight1):
    from mavframes.tables import WIND_SOURCE_CODE, WIND_SOURCE_ENTRIES, WIND_SOURCES

    # as they were written by hand in three places, worked out again here
    assert WIND_SOURCES == ("none", "WIND", "WIND_COV", "estimate")
    assert WIND_SOURCE_CODE == {"none": 0, "WIND": 1, "WIND_COV": 2, "estimate": 3}
    colours = {s.name: s.rgb for s in WIND_SOURCE_ENTRIES if s.rgb is not None}
    assert colours == {"WIND": (80, 170, 255), "WIND_COV": (170, 120, 255),
                       "estimate": (90, 220, 200)}  # fmt: skip
    assert registry.SERIES_SOURCES == ("WIND", "WIND_COV", "estimate")
    by_key = {p.key: p for p in PLOT_SPECS}
    for key, what in (("wind_speed", "wind speed"), ("wind_from", "wind from")):
        lines = [(s.name, s.rgb) for s in by_key[key].series]
        assert lines == [(f"{what} ({n})", rgb) for n, rgb in colours.items()]
    # the export writes the name of each row's code
    d = flight1[0]
    codes = (np.arange(len(d)) % 4).astype(np.int8)
    written = to_table([dataclasses.replace(d, wind_source=codes)])["wind_source"].to_pylist()
    assert written == [("none", "WIND", "WIND_COV", "estimate")[c] for c in codes]
