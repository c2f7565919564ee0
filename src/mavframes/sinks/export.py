"""The derived table as Parquet or CSV (pyarrow): one row per attitude sample per vehicle.

Its columns, their units and formulas are the registry's (:mod:`mavframes.sinks.registry`).

Angles in degrees, speeds in m/s, NaN where undefined (the ``undefined`` column names why).
``yaw_deg``, ``course_deg`` and ``wind_from_deg`` are in [0, 360); ``crab_deg`` in (-180, 180];
``wind_*_mps`` is the NED vector the air moves toward; ``airspeed_mps`` is |V_g - V_w|;
``wind_source`` names the message the wind came from, or ``none``. After these: theta - alpha,
the TAS of the reported airspeed, the cross-check residuals (alpha - AOA, beta - SSA,
|V_g - V_w| - TAS, |estimate - autopilot wind|), the independent wind estimate with its mode and
quality figures, ``undefined``, and (from the log's HEARTBEATs, names from pymavlink's mode
tables) the flight ``mode``.

The estimate's columns: ``wind_estimate_n_mps`` / ``_e_mps``; ``wind_estimate_mode`` (the
filter's ``filter`` live, ``smoothed`` in replay, ``coasting`` where a measurement has not been
fused for a while, ``none`` before it starts; the window estimator's ``fit``,
``heading_approx``, ``held_scale``); ``wind_estimate_heading_spread_deg`` (the window
estimator's quality figure; NaN with the filter, which has no window: its sigmas replace it);
``wind_estimate_residual_mps`` (``|V_g - V_w,estimate| - k TAS`` of the row, for both
estimators; it was the window's RMS fit residual before the filter);
``wind_estimate_airspeed_scale`` ``k``; then, after ``wind_estimate_minus_autopilot_mps``, the
filter's: ``wind_estimate_sigma_n_mps`` / ``_sigma_e_mps`` (1 sigma per axis from its
covariance; NaN with the window estimator), ``wind_estimate_airspeed_scale_sigma``, and
``wind_estimate_coordinated`` (the sideslip could be fused: no slip, skid or roll seen).
After ``undefined``: ``groundspeed_reported_mps`` (VFR_HUD's), ``wind_estimate_speed_mps`` and
``wind_estimate_from_deg`` (the estimate as speed and direction from, as plotted).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from mavframes.sinks.registry import OUTPUT_COLUMNS
from mavframes.tables import Derived

_NAMES = [c.name for c in OUTPUT_COLUMNS]
#: The export's documented leading columns, in order (more follow: see the registry).
COLUMNS: tuple[str, ...] = tuple(_NAMES[: _NAMES.index("ssa_autopilot_deg") + 1])


def _columns(d: Derived) -> dict[str, np.ndarray]:
    """Every column of one vehicle's table, in registry order."""
    return {c.name: c.value(d) for c in OUTPUT_COLUMNS}


def to_table(derived: Sequence[Derived], modes: Sequence[np.ndarray] | None = None) -> pa.Table:
    """One pyarrow table of every vehicle's rows, vehicle after vehicle.

    ``modes``: per vehicle, the flight mode at each row (a ``mode`` column after the others;
    :meth:`mavframes.pipeline.Flight.modes`).
    """
    parts = []
    for i, d in enumerate(derived):
        cols = _columns(d)
        if modes is not None:
            cols["mode"] = np.asarray(modes[i], dtype=object)
        parts.append(pa.table({k: pa.array(v) for k, v in cols.items()}))
    if not parts:
        return pa.table({k: pa.array([], type=pa.float64()) for k in _NAMES})
    return pa.concat_tables(parts)


def write_table(
    derived: Sequence[Derived], path: str | Path, modes: Sequence[np.ndarray] | None = None
) -> pa.Table:
    """Write the export to ``path`` (``.parquet`` or ``.csv``, by its suffix); returns the table."""
    path = Path(path)
    table = to_table(derived, modes)
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        pq.write_table(table, path)
    elif suffix == ".csv":
        pacsv.write_csv(table, path)
    else:
        raise ValueError(f"cannot export to {path.name!r}: use a .parquet or .csv file name")
    return table
