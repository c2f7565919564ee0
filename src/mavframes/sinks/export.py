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
fused for a while, ``none`` before it starts); ``wind_estimate_residual_mps``
(``|V_g - V_w,estimate| - k TAS`` of the row); ``wind_estimate_airspeed_scale`` ``k``; then,
after ``wind_estimate_minus_autopilot_mps``, ``wind_estimate_sigma_n_mps`` / ``_sigma_e_mps`` (1
sigma per axis from the filter's covariance), ``wind_estimate_airspeed_scale_sigma``, and
``wind_estimate_coordinated`` (the sideslip could be fused: no slip, skid or roll seen).
After ``undefined``: ``groundspeed_reported_mps`` (VFR_HUD's), ``wind_estimate_speed_mps`` and
``wind_estimate_from_deg`` (the estimate as speed and direction from, as plotted).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import weakref
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from mavframes.errors import UserError
from mavframes.sinks.output_files import writes_into
from mavframes.sinks.registry import OUTPUT_COLUMNS, TABLE_COLUMNS
from mavframes.tables import Derived

_NAMES = [c.name for c in TABLE_COLUMNS]
#: The export's documented leading columns, in order (more follow: see the registry).
COLUMNS: tuple[str, ...] = tuple(_NAMES[: _NAMES.index("ssa_autopilot_deg") + 1])


#: Digits after the decimal point in CSV: microseconds, micro-degrees, micrometres per second
#: (the telemetry is float32, about 7 significant digits): numbers in their shortest form, not
#: the 17 digits of a binary double.
CSV_DECIMALS = 6


def _with_field_metadata(table: pa.Table) -> pa.Table:
    """Each column's ``unit`` and ``frame`` (the registry's) in the Parquet schema's fields."""
    by_name = {c.name: c for c in OUTPUT_COLUMNS}
    fields = []
    for f in table.schema:
        c = by_name.get(f.name)
        meta = {"unit": c.unit, "frame": c.frame} if c is not None else {}
        fields.append(f.with_metadata({k: v for k, v in meta.items() if v}))
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))


def _for_csv(table: pa.Table) -> pa.Table:
    """Floats rounded to :data:`CSV_DECIMALS` (pyarrow then writes their shortest form)."""
    cols = {}
    for name in table.column_names:
        col = table[name]
        if pa.types.is_floating(col.type):
            col = pa.array(np.round(col.to_numpy(zero_copy_only=False), CSV_DECIMALS))
        cols[name] = col
    return pa.table(cols)


def _columns(d: Derived, given: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Every column of one vehicle's table, in registry order: its formulas' values, and the
    columns ``given`` beside it (by name; a column not given is left out)."""
    return {
        c.name: c.value(d) if c.value is not None else np.asarray(given[c.name], dtype=object)
        for c in OUTPUT_COLUMNS
        if c.value is not None or c.name in given
    }


def to_table(derived: Sequence[Derived], modes: Sequence[np.ndarray] | None = None) -> pa.Table:
    """One pyarrow table of every vehicle's rows, vehicle after vehicle.

    ``modes``: per vehicle, the flight mode at each row (the registry's ``mode`` column, after
    the others; :meth:`mavframes.pipeline.Flight.modes`); without them there is no such column.
    """
    parts = []
    for i, d in enumerate(derived):
        cols = _columns(d, {"mode": modes[i]} if modes is not None else {})
        parts.append(pa.table({k: pa.array(v) for k, v in cols.items()}))
    if not parts:
        return pa.table({k: pa.array([], type=pa.float64()) for k in _NAMES})
    return pa.concat_tables(parts)


class ExportError(UserError, OSError):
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
    an existing file is never truncated (a symbolic link is replaced, never followed; see
    :func:`atomic_output`), and a failed write
    (read-only folder, disk full, no permission) leaves it as it was and raises
    :class:`ExportError` with a one-line reason. ``metadata`` goes into the Parquet file's
    key-value metadata (e.g. the live link's loss counters); CSV has no place for it. Parquet
    fields carry their ``unit`` and ``frame`` (field metadata, from the registry); CSV numbers
    have :data:`CSV_DECIMALS` decimals at most.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".csv"):
        raise ExportError(f"cannot export to {path.name!r}: use a .parquet or .csv file name")
    table = to_table(derived, modes)
    if suffix == ".parquet":
        table = _with_field_metadata(table)
    if metadata and suffix == ".parquet":
        meta = dict(table.schema.metadata or {})
        meta.update({k.encode(): v.encode() for k, v in metadata.items()})
        table = table.replace_schema_metadata(meta)
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        # Written through Python's file: every error of the write, flush and sync raises here
        # (pyarrow's own file writer does not always report ENOSPC).
        if suffix == ".parquet":
            pq.write_table(table, f)
        else:
            pacsv.write_csv(_for_csv(table), f)
        f.flush()
        if os.path.isfile(tmp):
            os.fsync(f.fileno())
    return table


@contextmanager
def atomic_output(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``, renamed to ``path`` if the block succeeds.

    A symbolic link at ``path`` is replaced by the new file, never followed (the file it points
    to is left as it was); a ``path`` that is, or links to, a device such as ``/dev/full``, a
    pipe or a socket is written in place (:func:`~mavframes.sinks.output_files.writes_into`).
    Whether an existing file may be replaced at all is the caller's rule (the commands refuse
    one without ``--overwrite``). On any failure the temporary file is removed, ``path`` is
    untouched, and an ``OSError`` of the write becomes :class:`ExportError` (one line). The
    file gets the mode an existing file had, else the umask's.
    """
    if writes_into(path):
        try:
            yield path
        except ExportError:
            raise
        except OSError as e:
            raise ExportError(f"cannot write {path}: {e.strerror or e}") from None
        return
    target = path
    folder = target.parent if str(target.parent) else Path(".")
    try:
        kept = target.is_file() and not target.is_symlink()
        mode = target.stat().st_mode & 0o777 if kept else 0o666 & ~_umask()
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


#: Row groups a part file of :class:`ExportStream` takes before the next part is begun: a
#: Parquet writer keeps every row group's metadata (about 0.1 MB of a wide table) in memory
#: until it is closed, so a part holds a bounded number (40 live chunks: 30,000 rows).
PART_GROUPS = 40


class ExportStream:
    """The export written as the flight goes: each vehicle's rows as Parquet row groups.

    :meth:`write` appends one vehicle's chunk of rows (the table :func:`to_table` builds, with
    the registry's field metadata) to that vehicle's current part file, in a hidden folder
    beside ``path``; a part is closed after ``part_groups`` row groups and the next begun.
    :meth:`finish` copies the parts, vehicle after vehicle (the order of :func:`write_table`),
    into ``path`` through :func:`atomic_output` (temporary file, fsync, rename): as Parquet
    with ``metadata``, one row group per part, or as CSV (rounded as :func:`write_table` does).
    Memory holds one part at a time at the end, one row group during the flight. A write error
    is kept and raised by :meth:`finish` as :class:`ExportError` (one line); the run goes on
    without the export meanwhile.
    """

    def __init__(self, path: str | Path, part_groups: int = PART_GROUPS) -> None:
        self.path = check_export_path(path)
        self.part_groups = part_groups
        target = self.path
        folder = target.parent if str(target.parent) else Path(".")
        self._dir: Path | None = None
        #: per vehicle: its current part (path, file, writer, row groups in it)
        self._parts: dict[str, list] = {}
        #: every part file, in the order of their vehicles' first rows
        self._done: dict[str, list[Path]] = {}
        self.error: ExportError | None = None
        self.rows = 0
        try:
            self._dir = Path(
                tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".parts", dir=folder)
            )
            # a run that ends without finish (an error elsewhere) leaves no part files either
            weakref.finalize(self, shutil.rmtree, self._dir, True)
        except OSError as e:
            self.error = ExportError(f"cannot write {self.path}: {e.strerror or e}")

    def write(self, d: Derived) -> None:
        """Append the rows of one vehicle's table ``d`` (a row group of its part file)."""
        if self.error is not None or len(d) == 0:
            return
        table = _with_field_metadata(to_table([d]))
        try:
            key = d.vehicle.key
            if key not in self._parts:
                assert self._dir is not None
                part = self._dir / f"{sum(map(len, self._done.values()))}.parquet"
                f = open(part, "wb")  # Python's file: every write error raises (see write_table)
                self._parts[key] = [part, f, pq.ParquetWriter(f, table.schema), 0]
                self._done.setdefault(key, []).append(part)
            current = self._parts[key]
            current[2].write_table(table.cast(current[2].schema))
            current[3] += 1
            self.rows += len(d)
            if current[3] >= self.part_groups:  # its metadata leaves memory with it
                del self._parts[key]
                current[2].close()
                current[1].close()
        except OSError as e:
            self.error = ExportError(f"cannot write {self.path}: {e.strerror or e}")
            self.close()

    def finish(self, metadata: Mapping[str, str] | None = None) -> tuple[int, int]:
        """Write ``path`` from the parts; returns (rows, columns). Raises :class:`ExportError`."""
        try:
            if self.error is None:
                for _, f, writer, _ in self._parts.values():
                    writer.close()
                    f.close()
                self._parts.clear()
            if self.error is not None:
                raise self.error
            paths = [p for vehicle in self._done.values() for p in vehicle]
            if not paths:
                table = write_table([], self.path, metadata=metadata)
                return table.num_rows, table.num_columns
            schema = pq.ParquetFile(paths[0]).schema_arrow
            if metadata:
                meta = dict(schema.metadata or {})
                meta.update({k.encode(): v.encode() for k, v in metadata.items()})
                schema = schema.with_metadata(meta)
            csv = self.path.suffix.lower() == ".csv"
            with atomic_output(self.path) as tmp, open(tmp, "wb") as f:
                writer = None
                for path in paths:
                    part = pq.ParquetFile(path)
                    if csv:
                        for i in range(part.num_row_groups):
                            group = _for_csv(part.read_row_group(i).cast(schema))
                            writer = writer or pacsv.CSVWriter(f, group.schema)
                            writer.write_table(group)
                    else:  # one row group per part: the output's metadata stays small too
                        whole = part.read(use_threads=False)
                        if whole.schema.equals(schema, check_metadata=False):
                            whole = whole.replace_schema_metadata(schema.metadata)
                        else:
                            whole = whole.cast(schema)
                        writer = writer or pq.ParquetWriter(f, schema)
                        writer.write_table(whole, row_group_size=max(whole.num_rows, 1))
                writer.close()
                f.flush()
                if os.path.isfile(tmp):
                    os.fsync(f.fileno())
            return self.rows, len(schema)
        except ExportError:
            raise
        except OSError as e:
            raise ExportError(f"cannot write {self.path}: {e.strerror or e}") from None
        finally:
            self.close()

    def close(self) -> None:
        """Remove the part files (idempotent)."""
        for _, f, writer, _ in self._parts.values():
            try:  # the writer before its file: it is not closed again when collected
                writer.close()
            except (OSError, ValueError):
                pass
            try:
                f.close()
            except OSError:
                pass
        self._parts.clear()
        self._done.clear()
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None
