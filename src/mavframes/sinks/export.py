"""The derived table as Parquet or CSV (pyarrow): one row per attitude sample per vehicle.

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
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from mavframes import frames
from mavframes.frames.wind_estimate import WIND_ESTIMATE_MODES
from mavframes.tables import WIND_SOURCES, Derived, Undefined

#: The export's leading columns, in order (more may follow).
COLUMNS: tuple[str, ...] = (
    "time_unix_s", "time_boot_s", "sysid", "compid", "roll_deg", "pitch_deg", "yaw_deg",
    "vn_mps", "ve_mps", "vd_mps", "groundspeed_mps", "wind_n_mps", "wind_e_mps", "wind_d_mps",
    "wind_speed_mps", "wind_from_deg", "wind_source", "u_mps", "v_mps", "w_mps", "ur_mps",
    "vr_mps", "wr_mps", "airspeed_mps", "airspeed_reported_mps", "alpha_deg", "beta_deg",
    "course_deg", "crab_deg", "flight_path_deg", "air_flight_path_deg", "aoa_autopilot_deg",
    "ssa_autopilot_deg",
)  # fmt: skip

deg = np.rad2deg


def _columns(d: Derived) -> dict[str, np.ndarray]:
    a = d.aligned
    n = len(d)
    locked = (d.undefined & np.uint32(Undefined.GIMBAL_LOCK)) != 0
    cols: dict[str, np.ndarray] = {
        "time_unix_s": a.t_unix_s,
        "time_boot_s": a.t_boot_s,
        "sysid": np.full(n, a.vehicle.sysid, np.uint8),
        "compid": np.full(n, a.vehicle.compid, np.uint8),
        "roll_deg": np.where(locked, np.nan, deg(a.roll)),
        "pitch_deg": deg(a.pitch),
        "yaw_deg": np.where(locked, np.nan, frames.wrap_360_deg(deg(a.yaw))),
        "vn_mps": a.v_ground_ned[:, 0],
        "ve_mps": a.v_ground_ned[:, 1],
        "vd_mps": a.v_ground_ned[:, 2],
        "groundspeed_mps": d.groundspeed_3d,
        "wind_n_mps": d.wind_ned[:, 0],
        "wind_e_mps": d.wind_ned[:, 1],
        "wind_d_mps": d.wind_ned[:, 2],
        "wind_speed_mps": d.wind_speed_horizontal,
        "wind_from_deg": d.wind_from_deg,
        "wind_source": np.asarray(WIND_SOURCES, dtype=object)[d.wind_source],
        "u_mps": d.v_ground_body[:, 0],
        "v_mps": d.v_ground_body[:, 1],
        "w_mps": d.v_ground_body[:, 2],
        "ur_mps": d.v_air_body[:, 0],
        "vr_mps": d.v_air_body[:, 1],
        "wr_mps": d.v_air_body[:, 2],
        "airspeed_mps": d.airspeed_tas,
        "airspeed_reported_mps": a.airspeed_reported,
        "alpha_deg": deg(d.alpha),
        "beta_deg": deg(d.beta),
        "course_deg": frames.wrap_360_deg(deg(d.course)),
        "crab_deg": frames.wrap_180_deg(deg(d.crab)),
        "flight_path_deg": deg(d.flight_path),
        "air_flight_path_deg": deg(d.air_flight_path),
        "aoa_autopilot_deg": deg(a.aoa_autopilot),
        "ssa_autopilot_deg": deg(a.ssa_autopilot),
    }
    cols["theta_minus_alpha_deg"] = deg(d.air_flight_path_wings_level)
    cols["airspeed_tas_mps"] = d.airspeed_reported_tas
    # The cross-checks: derived minus the autopilot's own, and the independent wind estimate
    # with its quality figures.
    r, est = d.residuals, d.wind_estimate
    cols["alpha_minus_aoa_deg"] = deg(r.alpha_minus_aoa)
    cols["beta_minus_ssa_deg"] = deg(r.beta_minus_ssa)
    cols["airspeed_residual_mps"] = r.airspeed_minus_tas_mps
    cols["wind_estimate_n_mps"] = est.wind_ned[:, 0]
    cols["wind_estimate_e_mps"] = est.wind_ned[:, 1]
    cols["wind_estimate_mode"] = np.asarray(WIND_ESTIMATE_MODES, dtype=object)[est.mode]
    cols["wind_estimate_heading_spread_deg"] = est.heading_spread_deg
    cols["wind_estimate_residual_mps"] = est.residual_mps
    cols["wind_estimate_airspeed_scale"] = est.airspeed_scale
    cols["wind_estimate_minus_autopilot_mps"] = r.wind_estimate_minus_autopilot_mps
    cols["wind_estimate_sigma_n_mps"] = est.wind_sigma_ned[:, 0]
    cols["wind_estimate_sigma_e_mps"] = est.wind_sigma_ned[:, 1]
    cols["wind_estimate_airspeed_scale_sigma"] = est.airspeed_scale_sigma
    cols["wind_estimate_coordinated"] = est.coordinated
    cols["undefined"] = _describe_masks(d.undefined)
    return cols


def _describe_masks(masks: np.ndarray) -> np.ndarray:
    uniq, inv = np.unique(masks, return_inverse=True)
    return np.asarray([Undefined.describe(m) for m in uniq], dtype=object)[inv]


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
        return pa.table({k: pa.array([], type=pa.float64()) for k in COLUMNS})
    return pa.concat_tables(parts)


class ExportError(OSError):
    """The export could not be written (one-line message); an existing file is left as it was."""


def check_export_path(path: str | Path) -> Path:
    """Check before a run that ``path`` can be written: a .parquet/.csv name in a writable folder.

    Raises :class:`ExportError`; nothing is created or truncated.
    """
    path = Path(path)
    if path.suffix.lower() not in (".parquet", ".csv"):
        raise ExportError(f"cannot export to {path.name!r}: use a .parquet or .csv file name")
    if path.is_dir():
        raise ExportError(f"cannot export to {path}: it is a directory")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ExportError(f"cannot export to {path}: no such folder {folder}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ExportError(f"cannot export to {path}: the folder {folder} is not writable")
    return path


def write_table(
    derived: Sequence[Derived],
    path: str | Path,
    modes: Sequence[np.ndarray] | None = None,
    metadata: Mapping[str, str] | None = None,
) -> pa.Table:
    """Write the export to ``path`` (``.parquet`` or ``.csv``, by its suffix); returns the table.

    The file is written to a temporary file beside ``path`` and renamed over it once complete:
    an existing file (or the file a symlink points to) is never truncated, and a failed write
    (read-only folder, disk full, no permission) leaves it as it was and raises
    :class:`ExportError` with a one-line reason. ``metadata`` goes into the Parquet file's
    key-value metadata (e.g. the live link's loss counters); CSV has no place for it.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise ExportError(f"cannot export to {path.name!r}: use a .parquet or .csv file name")
    table = to_table(derived, modes)
    if metadata and suffix == ".parquet":
        meta = dict(table.schema.metadata or {})
        meta.update({k.encode(): v.encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(meta)
    with atomic_output(path) as tmp:
        if suffix == ".parquet":
            pq.write_table(table, tmp)
        else:
            pacsv.write_csv(table, tmp)
    return table


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed to ``path`` if the block succeeds.

    A symlink is followed (the file it points to is replaced); a ``path`` that is not a regular
    file (a device such as ``/dev/full``, a pipe) is written in place. On any failure the
    temporary file is removed, ``path`` is untouched, and an ``OSError`` of the write becomes
    :class:`ExportError` (one line). The file gets the mode an existing file had, else the
    umask's.
    """
    target = path.resolve() if path.is_symlink() else path
    if target.exists() and not target.is_file():
        try:
            yield target
        except ExportError:
            raise
        except OSError as e:
            raise ExportError(f"cannot write {path}: {e.strerror or e}") from None
        return
    folder = target.parent if str(target.parent) else Path(".")
    try:
        mode = target.stat().st_mode & 0o777 if target.exists() else 0o666 & ~_umask()
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial", dir=folder)
        os.fchmod(fd, mode)
        os.close(fd)
    except OSError as e:
        raise ExportError(f"cannot write {path}: {e.strerror or e}") from None
    tmp = Path(name)
    try:
        yield tmp
        os.replace(tmp, target)
    except OSError as e:
        tmp.unlink(missing_ok=True)
        if isinstance(e, ExportError):
            raise
        raise ExportError(f"cannot write {path}: {e.strerror or e}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
