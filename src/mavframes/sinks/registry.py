"""The column registry: every output column once, from which the export and the plots are made.

Each :class:`OutputColumn` is one column of the exported table (its public name, unit, frame,
meaning and formula over a :class:`~mavframes.tables.Derived` table) and, if it is plotted, one
line of a plot panel (:class:`Series`). The export (:mod:`mavframes.sinks.export`) writes
:data:`OUTPUT_COLUMNS` in order; the plot layout (:data:`PANELS`, turned into
``rerun_scene.PLOT_SPECS``) and every row's plotted values (``rerun_rows.scene_rows``) are
generated from the same entries. Adding a derived column is one entry here (plus its formula,
in :mod:`mavframes.derive` when it is a new quantity).

The export's documented columns are a public interface: entries are added, never renamed or
dropped. No rerun import here (the export and tests read it without the viewer's SDK).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mavframes import frames
from mavframes.frames.wind_filter import WIND_ESTIMATE_MODES
from mavframes.tables import RGB, WIND_SOURCE_ENTRIES, WIND_SOURCES, Derived, Undefined

Formula = Callable[[Derived], np.ndarray]

deg = np.rad2deg

#: Line widths: derived values, and the autopilot's own (thinner, under the derived ones).
_DERIVED_W, _REPORTED_W = 2.0, 1.0
_CHECK_RGB: RGB = (255, 255, 255)


@dataclass(frozen=True)
class Series:
    """A column's line in a plot panel: the panel's key, the legend name and the look.

    ``value`` is what is plotted when it differs from the exported value (e.g. a heading in
    (-180, 180] where the export gives [0, 360)); None plots the exported value.
    """

    panel: str
    name: str
    rgb: RGB
    width: float = 1.5
    value: Formula | None = None


@dataclass(frozen=True)
class OutputColumn:
    """One exported column (and, with ``series``, one plotted line).

    ``value`` None: not a formula of the table but a column of the flight given beside it
    (``mode``: :func:`mavframes.sinks.export.to_table`'s ``modes``), written only when given.
    """

    name: str  # the export's column name (public)
    unit: str  # "deg", "m/s", "s", "1" (dimensionless), "" (a name or an id)
    frame: str  # "NED", "body", "wind", "" (a scalar not in a frame)
    doc: str
    value: Formula | None  # its value in the export's unit, one per row
    series: Series | None = None

    def plotted(self, d: Derived) -> np.ndarray:
        """The plotted value of each row (the series' own formula, else the exported one)."""
        f = self.series.value if self.series is not None and self.series.value else self.value
        if f is None:
            raise ValueError(f"{self.name} is given beside the table, not plotted")
        return np.asarray(f(d), dtype=np.float64)


@dataclass(frozen=True)
class Panel:
    """A time-series panel, in layout order. Its lines are the columns that name it.

    A key ``"<panel>/<name>"`` is drawn inside the panel ``<panel>``. ``by_wind_source``: one
    line per wind source (all but "none"), of ``source_column`` on the rows that source is in
    use (the legend lists the sources the flight really had).
    """

    key: str
    title: str
    by_wind_source: bool = False
    source_column: str | None = None
    wraps: bool = False  # angles that wrap: a line is broken where it jumps across the panel


def _locked(d: Derived) -> np.ndarray:
    return (d.undefined & np.uint32(Undefined.GIMBAL_LOCK)) != 0


def _names(names: tuple[str, ...], codes: np.ndarray) -> np.ndarray:
    return np.asarray(names, dtype=object)[codes]


#: ``undefined`` of a row where everything is defined: a word, not an empty field, so that
#: every CSV reader reads what the Parquet file holds (an empty CSV field becomes NaN or None).
NOTHING_UNDEFINED = "none"


def _describe_masks(masks: np.ndarray) -> np.ndarray:
    uniq, inv = np.unique(masks, return_inverse=True)
    names = [Undefined.describe(m) or NOTHING_UNDEFINED for m in uniq]
    return np.asarray(names, dtype=object)[inv]


def _estimate_meteo(d: Derived) -> tuple[np.ndarray, np.ndarray]:
    return frames.meteo_from_wind_ned(d.wind_estimate.wind_ned)


C = OutputColumn
S = Series

#: Every exported column in order (the first :data:`~mavframes.sinks.export.COLUMNS` are the
#: documented leading ones), each with its plot line if it has one; the last, ``mode``, is
#: given beside the table.
OUTPUT_COLUMNS: tuple[OutputColumn, ...] = (
    C("time_unix_s", "s", "", "tlog / receive wall clock, seconds since 1970",
      lambda d: d.aligned.t_unix_s),
    C("time_boot_s", "s", "", "autopilot boot clock (NaN where unknown)",
      lambda d: d.aligned.t_boot_s),
    C("sysid", "", "", "MAVLink system id", lambda d: np.full(len(d), d.vehicle.sysid, np.uint8)),
    C("compid", "", "", "MAVLink component id",
      lambda d: np.full(len(d), d.vehicle.compid, np.uint8)),
    C("roll_deg", "deg", "body", "roll phi (NaN at gimbal lock)",
      lambda d: np.where(_locked(d), np.nan, deg(d.aligned.roll))),
    C("pitch_deg", "deg", "body", "pitch theta", lambda d: deg(d.aligned.pitch)),
    C("yaw_deg", "deg", "body", "yaw psi in [0, 360) (NaN at gimbal lock)",
      lambda d: np.where(_locked(d), np.nan, frames.wrap_360_deg(deg(d.aligned.yaw))),
      S("heading", "psi", (235, 235, 235), 1.5, lambda d: deg(d.aligned.yaw))),
    C("vn_mps", "m/s", "NED", "ground velocity north", lambda d: d.aligned.v_ground_ned[:, 0]),
    C("ve_mps", "m/s", "NED", "ground velocity east", lambda d: d.aligned.v_ground_ned[:, 1]),
    C("vd_mps", "m/s", "NED", "ground velocity down", lambda d: d.aligned.v_ground_ned[:, 2]),
    C("groundspeed_mps", "m/s", "NED", "ground speed |V_g| (3D)", lambda d: d.groundspeed_3d,
      S("groundspeed", "V_g", (80, 200, 120), _DERIVED_W)),
    C("wind_n_mps", "m/s", "NED", "wind used, toward north", lambda d: d.wind_ned[:, 0]),
    C("wind_e_mps", "m/s", "NED", "wind used, toward east", lambda d: d.wind_ned[:, 1]),
    C("wind_d_mps", "m/s", "NED", "wind used, toward down", lambda d: d.wind_ned[:, 2]),
    C("wind_speed_mps", "m/s", "NED", "horizontal wind speed", lambda d: d.wind_speed_horizontal),
    C("wind_from_deg", "deg", "NED", "direction the wind comes from, [0, 360)",
      lambda d: d.wind_from_deg),
    C("wind_source", "", "", "where the wind came from (WIND, WIND_COV, estimate, ...) or none",
      lambda d: _names(WIND_SOURCES, d.wind_source)),
    C("u_mps", "m/s", "body", "ground velocity along x", lambda d: d.v_ground_body[:, 0]),
    C("v_mps", "m/s", "body", "ground velocity along y", lambda d: d.v_ground_body[:, 1]),
    C("w_mps", "m/s", "body", "ground velocity along z", lambda d: d.v_ground_body[:, 2]),
    C("ur_mps", "m/s", "body", "air velocity along x", lambda d: d.v_air_body[:, 0]),
    C("vr_mps", "m/s", "body", "air velocity along y", lambda d: d.v_air_body[:, 1]),
    C("wr_mps", "m/s", "body", "air velocity along z", lambda d: d.v_air_body[:, 2]),
    C("airspeed_mps", "m/s", "wind", "V_a = |V_g - V_w| (a true airspeed)",
      lambda d: d.airspeed_tas, S("airspeed", "V_a", (255, 200, 60), _DERIVED_W)),
    C("airspeed_reported_mps", "m/s", "", "the autopilot's airspeed (VFR_HUD; EAS or CAS)",
      lambda d: d.aligned.airspeed_reported,
      S("airspeed", "V_a VFR_HUD", (200, 200, 200), _REPORTED_W)),
    C("alpha_deg", "deg", "body", "angle of attack alpha", lambda d: deg(d.alpha),
      S("alpha_beta", "alpha", (255, 120, 60), _DERIVED_W)),
    C("beta_deg", "deg", "body", "sideslip beta", lambda d: deg(d.beta),
      S("alpha_beta", "beta", (90, 160, 255), _DERIVED_W)),
    C("course_deg", "deg", "NED", "course chi in [0, 360)",
      lambda d: frames.wrap_360_deg(deg(d.course)),
      S("heading", "chi", (80, 200, 120), _DERIVED_W, lambda d: deg(d.course))),
    C("crab_deg", "deg", "NED", "crab chi_c = chi - psi in (-180, 180]",
      lambda d: frames.wrap_180_deg(deg(d.crab)), S("heading", "chi_c", (255, 120, 200), 1.5)),
    C("flight_path_deg", "deg", "NED", "flight path gamma", lambda d: deg(d.flight_path),
      S("flight_path", "gamma", (80, 200, 120), _DERIVED_W)),
    C("air_flight_path_deg", "deg", "NED", "air-mass flight path gamma_a",
      lambda d: deg(d.air_flight_path), S("flight_path", "gamma_a", (255, 200, 60), _DERIVED_W)),
    C("aoa_autopilot_deg", "deg", "body", "the autopilot's alpha (AOA_SSA)",
      lambda d: deg(d.aligned.aoa_autopilot),
      S("alpha_beta", "alpha AOA_SSA", (255, 190, 150), _REPORTED_W)),
    C("ssa_autopilot_deg", "deg", "body", "the autopilot's beta (AOA_SSA)",
      lambda d: deg(d.aligned.ssa_autopilot),
      S("alpha_beta", "beta AOA_SSA", (170, 210, 255), _REPORTED_W)),
    # -- after the documented leading columns --------------------------------------------------
    C("theta_minus_alpha_deg", "deg", "", "theta - alpha (gamma_a wings level)",
      lambda d: deg(d.air_flight_path_wings_level),
      S("flight_path", "theta - alpha", (200, 200, 200), _REPORTED_W)),
    C("airspeed_tas_mps", "m/s", "", "the reported airspeed converted to TAS",
      lambda d: d.airspeed_reported_tas,
      S("airspeed", "TAS from VFR_HUD", (255, 120, 60), _REPORTED_W)),
    C("alpha_minus_aoa_deg", "deg", "", "alpha - AOA_SSA.AOA",
      lambda d: deg(d.residuals.alpha_minus_aoa)),
    C("beta_minus_ssa_deg", "deg", "", "beta - AOA_SSA.SSA",
      lambda d: deg(d.residuals.beta_minus_ssa)),
    C("airspeed_residual_mps", "m/s", "", "|V_g - V_w| - TAS of the reported airspeed",
      lambda d: d.residuals.airspeed_minus_tas_mps,
      S("checks", "|V_g - V_w| - TAS", (255, 200, 60), 1.5)),
    C("wind_estimate_n_mps", "m/s", "NED", "the independent wind estimate, toward north",
      lambda d: d.wind_estimate.wind_ned[:, 0]),
    C("wind_estimate_e_mps", "m/s", "NED", "the independent wind estimate, toward east",
      lambda d: d.wind_estimate.wind_ned[:, 1]),
    C("wind_estimate_mode", "", "", "the estimate's mode (none, filter, smoothed, coasting)",
      lambda d: _names(WIND_ESTIMATE_MODES, d.wind_estimate.mode)),
    C("wind_estimate_residual_mps", "m/s", "", "|V_g - V_w,estimate| - k TAS",
      lambda d: d.wind_estimate.residual_mps,
      S("checks", "estimate |V_g - V_w| - k TAS", (200, 200, 200), _REPORTED_W)),
    C("wind_estimate_airspeed_scale", "1", "", "the estimate's airspeed scale k",
      lambda d: d.wind_estimate.airspeed_scale),
    C("wind_estimate_minus_autopilot_mps", "m/s", "", "|V_w estimate - V_w autopilot| (horiz.)",
      lambda d: d.residuals.wind_estimate_minus_autopilot_mps,
      S("checks", "|V_w estimate - V_w autopilot|", _CHECK_RGB, 1.5)),
    C("wind_estimate_sigma_n_mps", "m/s", "NED", "the filter's 1-sigma, north",
      lambda d: d.wind_estimate.wind_sigma_ned[:, 0],
      S("estimate", "sigma north", _CHECK_RGB, 1.5)),
    C("wind_estimate_sigma_e_mps", "m/s", "NED", "the filter's 1-sigma, east",
      lambda d: d.wind_estimate.wind_sigma_ned[:, 1],
      S("estimate", "sigma east", (200, 200, 200), 1.5)),
    C("wind_estimate_airspeed_scale_sigma", "1", "", "the filter's 1-sigma of k",
      lambda d: d.wind_estimate.airspeed_scale_sigma),
    C("wind_estimate_coordinated", "", "", "the sideslip could be fused (no slip, skid, roll)",
      lambda d: d.wind_estimate.coordinated),
    C("undefined", "", "", "why values of the row are NaN (Undefined flags)",
      lambda d: _describe_masks(d.undefined)),
    C("groundspeed_reported_mps", "m/s", "", "the autopilot's ground speed (VFR_HUD)",
      lambda d: d.aligned.groundspeed_reported,
      S("groundspeed", "V_g VFR_HUD", (200, 200, 200), _REPORTED_W)),
    C("wind_estimate_speed_mps", "m/s", "NED", "the estimate's horizontal speed",
      lambda d: _estimate_meteo(d)[0],
      S("wind_speed/check", "wind speed (estimate, check)", _CHECK_RGB, _REPORTED_W)),
    C("wind_estimate_from_deg", "deg", "NED", "the estimate's direction from, [0, 360)",
      lambda d: _estimate_meteo(d)[1],
      S("wind_from/check", "wind from (estimate, check)", _CHECK_RGB, _REPORTED_W)),
    C("mode", "", "", "the autopilot's flight mode at the row (its HEARTBEATs; empty before one)",
      None),
)  # fmt: skip

#: The plot panels in layout order. Angles in degrees, speeds in m/s.
PANELS: tuple[Panel, ...] = (
    Panel("airspeed", "Airspeed V_a, VFR_HUD, TAS [m/s]"),
    Panel("groundspeed", "Ground speed V_g, VFR_HUD [m/s]"),
    Panel("alpha_beta", "α, β (and AOA_SSA) [deg]"),
    Panel("heading", "ψ, χ, χ_c [deg]", wraps=True),
    Panel("flight_path", "γ, γ_a, θ − α [deg]"),
    Panel("wind_speed", "Wind speed by source [m/s]", True, "wind_speed_mps"),
    Panel("wind_from", "Wind from by source [deg]", True, "wind_from_deg", wraps=True),
    # The independent wind estimate drawn beside whichever source is in use: the cross-check.
    Panel("wind_speed/check", ""),
    Panel("wind_from/check", "", wraps=True),
    Panel("estimate", "Wind estimate σ north, east [m/s]"),
    Panel("checks", "Cross-checks [m/s]"),
)

#: The wind sources that have a line in a by-source panel (those with a colour: all but
#: "none"), in order.
SERIES_SOURCES: tuple[str, ...] = tuple(s.name for s in WIND_SOURCE_ENTRIES if s.rgb is not None)

BY_NAME: dict[str, OutputColumn] = {c.name: c for c in OUTPUT_COLUMNS}
#: The columns that are formulas of the table (all but those given beside it), in order.
TABLE_COLUMNS: tuple[OutputColumn, ...] = tuple(c for c in OUTPUT_COLUMNS if c.value is not None)
#: The panels of angles that wrap.
WRAPPING_PANELS: tuple[str, ...] = tuple(p.key for p in PANELS if p.wraps)


def panel_columns(key: str) -> tuple[OutputColumn, ...]:
    """The columns plotted in panel ``key``, in registry order."""
    return tuple(c for c in OUTPUT_COLUMNS if c.series is not None and c.series.panel == key)


def source_series(panel: Panel) -> tuple[tuple[str, RGB], ...]:
    """A by-source panel's lines: (legend name, colour) per :data:`SERIES_SOURCES`."""
    what = panel.key.replace("_", " ")
    return tuple((f"{what} ({s.name})", s.rgb) for s in WIND_SOURCE_ENTRIES if s.rgb is not None)


def _check() -> None:
    """The registry is consistent (run at import: a mistyped entry fails at once)."""
    if len(BY_NAME) != len(OUTPUT_COLUMNS):
        raise ValueError("duplicate output column name")
    keys = {p.key for p in PANELS}
    for c in OUTPUT_COLUMNS:
        if c.series is not None and c.series.panel not in keys:
            raise ValueError(f"{c.name}: unknown panel {c.series.panel!r}")
        if c.value is None and c.series is not None:
            raise ValueError(f"{c.name}: a column given beside the table is not plotted")
    for p in PANELS:
        if p.source_column is not None and p.source_column not in BY_NAME:
            raise ValueError(f"{p.key}: unknown column {p.source_column!r}")


_check()
