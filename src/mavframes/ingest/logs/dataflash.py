"""Vectorised reader of ArduPilot DataFlash ``.bin`` onboard logs into NumPy columns per type.

The format (ArduPilot ``libraries/AP_Logger/LogStructure.h``) is a sequence of records, each a
3-byte header ``0xA3 0x95 <type id>`` and a packed little-endian body whose layout the log
describes itself:

* ``FMT`` (type id 128, 89 bytes, always first): per type id its name, total length, format
  string (one character per field, :data:`FORMAT_CHARS`) and comma-separated field names;
* ``UNIT`` (unit id character -> label, e.g. ``d`` -> ``deg``) and ``MULT`` (multiplier id
  character -> factor, e.g. ``F`` -> 1e-6);
* ``FMTU`` (per type id: one unit id and one multiplier id per field; ``#`` marks the instance
  field, e.g. the EKF core ``C`` of XKF1 or the sensor ``I`` of GPS).

:func:`read_dataflash` finds every header in one vectorised pass, learns the layouts from the
FMT records, follows the chain of records (each record's successor starts ``length`` bytes on;
the chain is enumerated by pointer doubling, all in NumPy) and decodes one record type at a time
with a structured dtype over the positions of that type. Corruption is resynchronised the way
the format allows (it has no checksum): after a record whose successor is not a header of a
known type, reading resumes at the next header of a known type, and the bytes stepped over are
counted (:class:`DataFlashStats`).

Values (:meth:`DataFlashLog.column`) are those of pymavlink's ``DFReader``: the format
characters' own scale factors applied (``c``/``C``/``e``/``E``: 1/100, ``L``: 1e-7, divided the
way DFReader divides), strings decoded and cut at the first NUL; the FMTU multipliers are *not*
applied there. :meth:`DataFlashLog.physical` applies them and returns the unit label, for the
mapping into SI (:mod:`mavframes.ingest.logs.dataflash_si`).
"""

from __future__ import annotations

import math
import mmap
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mavframes.errors import UserError

HEAD1, HEAD2 = 0xA3, 0x95
FMT_TYPE = 0x80
FMT_LENGTH = 89

#: Format character -> (NumPy dtype, DFReader's scale factor or None). From AP_Logger's
#: LogStructure.h (the same table as pymavlink DFReader's ``FORMAT_TO_STRUCT``).
FORMAT_CHARS: dict[str, tuple[str, float | None]] = {
    "a": ("(32,)<i2", None),
    "b": ("i1", None),
    "B": ("u1", None),
    "g": ("<f2", None),
    "h": ("<i2", None),
    "H": ("<u2", None),
    "i": ("<i4", None),
    "I": ("<u4", None),
    "f": ("<f4", None),
    "d": ("<f8", None),
    "n": ("S4", None),
    "N": ("S16", None),
    "Z": ("S64", None),
    "c": ("<i2", 0.01),
    "C": ("<u2", 0.01),
    "e": ("<i4", 0.01),
    "E": ("<u4", 0.01),
    "L": ("<i4", 1.0e-7),
    "M": ("u1", None),
    "q": ("<i8", None),
    "Q": ("<u8", None),
}
STRING_CHARS = frozenset("nNZ")

#: Seconds from the UNIX epoch to the GPS epoch (1980-01-06) and GPS - UTC leap seconds (since
#: 2017), as pymavlink's DFReader uses them.
GPS_EPOCH_UNIX_S = 315_964_800
GPS_LEAP_S = 18
SECONDS_PER_WEEK = 7 * 86_400


class DataFlashError(UserError, ValueError):
    """The file is not a readable DataFlash log; the message says why."""


@dataclass(frozen=True)
class Format:
    """The layout of one record type, from its FMT (and FMTU) records.

    ``units`` and ``mults`` are the FMTU id characters per field ('' when the log has no FMTU
    for the type); ``instance_field`` the field FMTU marks with ``#`` (None if none).
    """

    type_id: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]
    units: str = ""
    mults: str = ""

    @property
    def dtype(self) -> np.dtype:
        """The packed little-endian structured dtype of the record body (``length - 3`` bytes)."""
        return np.dtype(
            [(c, FORMAT_CHARS[f][0]) for c, f in zip(self.columns, self.format, strict=True)]
        )

    @property
    def instance_field(self) -> str | None:
        k = self.units.find("#")
        return self.columns[k] if 0 <= k < len(self.columns) else None


@dataclass
class DataFlashStats:
    """Counts of one read.

    ``records`` records on the chain (every type); ``per_type`` by type name; ``skipped_bytes``
    bytes stepped over to resynchronise (garbage, corrupt records, records of an unknown type)
    in ``resyncs`` places; ``leading_bytes`` before the first header; ``tail_bytes`` after the
    last complete record (a record cut short by the end of the file, or padding);
    ``bad_formats`` FMT records that do not describe a valid layout; ``resyncs_after`` the
    type name of the last good record before each resynchronisation -> how many (the record
    that was being written when the damage came is often of that type or the next).
    """

    bytes_total: int = 0
    records: int = 0
    skipped_bytes: int = 0
    resyncs: int = 0
    leading_bytes: int = 0
    tail_bytes: int = 0
    bad_formats: int = 0
    per_type: dict[str, int] = field(default_factory=dict)
    resyncs_after: dict[str, int] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _text(raw: bytes) -> str:
    raw = raw.split(b"\0", 1)[0]
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("ISO-8859-1")


def _parse_format(type_id: int, length: int, name: bytes, fmt: bytes, cols: bytes) -> Format | None:
    """A FMT record's layout, or None when it does not describe a readable one."""
    try:
        name = name.split(b"\0", 1)[0].decode("ascii")
        fmt = fmt.split(b"\0", 1)[0].decode("ascii")
        cols = cols.split(b"\0", 1)[0].decode("ascii")
    except UnicodeDecodeError:
        return None
    columns = tuple(cols.split(",")) if cols else ()
    if not name.isprintable() or not name or any(f not in FORMAT_CHARS for f in fmt):
        return None
    if len(columns) != len(fmt) or len(set(columns)) != len(columns):
        return None
    f = Format(int(type_id), name, int(length), fmt, columns)
    if f.dtype.itemsize + 3 != f.length:
        return None
    return f


def _chain(cand: NDArray[np.int64], length: NDArray[np.int64]) -> NDArray[np.intp]:
    """Indices into ``cand`` of the records on the chain that starts at ``cand[0]``.

    ``cand`` are the sorted positions of headers of a known type whose record fits in the file.
    Each record's successor is the first header at or after its end (the next record, or the
    resynchronisation point after damage). The path is enumerated by pointer doubling: after
    round k the list holds the first 2**k records and ``jump`` points 2**k records on.
    """
    n = len(cand)
    if n == 0:
        return np.zeros(0, np.intp)
    end = cand + length
    succ = np.searchsorted(cand, end, side="left")
    jump = np.append(succ, n)  # the sink n points to itself
    path = np.zeros(1, np.intp)
    while len(path):
        ahead = jump[path]
        ahead = ahead[ahead < n]
        if not len(ahead):
            break
        path = np.concatenate([path, ahead])
        jump = jump[jump]
    return path


@dataclass
class DataFlashLog:
    """One decoded DataFlash log.

    ``records[name]`` is the structured array of every record of that type (raw values, in
    file order); ``file_order[name]`` their byte offsets in the file; ``formats[name]`` their
    layout; ``unit_labels`` / ``mult_values`` the UNIT and MULT tables.
    """

    path: Path
    formats: dict[str, Format]
    records: dict[str, np.ndarray]
    file_order: dict[str, NDArray[np.int64]]
    unit_labels: dict[str, str]
    mult_values: dict[str, float]
    stats: DataFlashStats

    def __contains__(self, name: str) -> bool:
        return name in self.records and len(self.records[name]) > 0

    def count(self, name: str) -> int:
        return len(self.records[name]) if name in self.records else 0

    def column(self, name: str, fld: str) -> np.ndarray:
        """Field ``fld`` of type ``name`` with DFReader's values.

        Numbers as float64 where the format character scales them (``c`` int16 / 100 ...), else
        in their own dtype; strings (``n``, ``N``, ``Z``) as an object array of ``str`` (the
        contents of FILE records as ``bytes``).
        """
        fmt = self.formats[name]
        k = fmt.columns.index(fld)
        ch = fmt.format[k]
        raw = self.records[name][fld]
        if ch == "Z" and name == "FILE":  # file contents: bytes as they are (as DFReader)
            whole = raw.astype(np.dtype((np.void, raw.dtype.itemsize)))  # keep trailing NULs
            return np.array(whole.tolist(), dtype=object)
        if ch in STRING_CHARS:
            return np.array([_text(bytes(v)) for v in raw.tolist()], dtype=object)
        scale = FORMAT_CHARS[ch][1]
        if scale is None:
            return raw
        # DFReader divides by 1/scale (for accuracy, it says); do exactly the same.
        return raw.astype(np.float64) / (1 / scale)

    def physical(self, name: str, fld: str) -> tuple[np.ndarray, str]:
        """Field ``fld`` of ``name`` as float64 in the log's stated unit, and that unit's label.

        The FMTU multiplier is applied to fields whose format character has no scale of its own
        (a ``c`` field is already divided by 100 by :meth:`column`); ``''`` when the log states
        no unit for the field.
        """
        fmt = self.formats[name]
        k = fmt.columns.index(fld)
        values = np.asarray(self.column(name, fld), dtype=np.float64)
        unit = self.unit_labels.get(fmt.units[k], "") if k < len(fmt.units) else ""
        if FORMAT_CHARS[fmt.format[k]][1] is None and k < len(fmt.mults):
            mult = self.mult_values.get(fmt.mults[k])
            if mult is not None and mult not in (0.0, 1.0):
                values = values * mult
        return values, unit

    def instance(self, name: str) -> np.ndarray | None:
        """The instance field of ``name`` (EKF core, sensor number) per record, or None."""
        fld = self.formats[name].instance_field if name in self.formats else None
        if fld is None:
            for guess in ("C", "I"):  # logs without FMTU: ArduPilot's instance field names
                if name in self.formats and guess in self.formats[name].columns:
                    fld = guess
                    break
        return None if fld is None else np.asarray(self.records[name][fld])

    def params(self) -> dict[str, float]:
        """PARM: every parameter's last logged value."""
        if "PARM" not in self:
            return {}
        names = self.column("PARM", "Name")
        values = np.asarray(self.records["PARM"]["Value"], dtype=np.float64)
        return dict(zip(names.tolist(), values.tolist(), strict=True))

    def t_boot_s(self, name: str) -> NDArray[np.float64]:
        """Boot clock [s] of every record of ``name`` (its ``TimeUS``; NaN if it has none)."""
        if name in self.records and "TimeUS" in self.formats[name].columns:
            return self.records[name]["TimeUS"].astype(np.float64) * 1e-6
        return np.full(self.count(name), np.nan)

    def unix_offset_s(self) -> float:
        """UNIX time minus boot time [s], from the GPS records with a 3-D fix; NaN if none.

        GPS time of week ``GMS`` [ms] and week ``GWk`` are converted with the GPS epoch and
        :data:`GPS_LEAP_S` (as DFReader does); the median over the fixes is taken.
        """
        if "GPS" not in self:
            return math.nan
        g = self.records["GPS"]
        cols = self.formats["GPS"].columns
        if not {"GMS", "GWk", "Status", "TimeUS"} <= set(cols):
            return math.nan
        ok = (g["Status"] >= 3) & (g["GWk"] > 0)
        if "I" in cols:
            ok &= g["I"] == 0
        if not ok.any():
            return math.nan
        gps_unix = (
            GPS_EPOCH_UNIX_S
            + SECONDS_PER_WEEK * g["GWk"][ok].astype(np.float64)
            + g["GMS"][ok].astype(np.float64) * 1e-3
            - GPS_LEAP_S
        )
        return float(np.median(gps_unix - g["TimeUS"][ok].astype(np.float64) * 1e-6))


def looks_like_dataflash(head: bytes) -> bool:
    """Cheap content check: the file starts with a DataFlash FMT record (``A3 95 80``)."""
    return len(head) >= 3 and head[0] == HEAD1 and head[1] == HEAD2 and head[2] == FMT_TYPE


def _read_bytes(path: Path) -> np.ndarray:
    with open(path, "rb") as f:
        size = f.seek(0, 2)
        if size == 0:
            raise DataFlashError(f"{path}: empty file")
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as m:
            return np.frombuffer(m, dtype=np.uint8).copy()


def _gather(data: np.ndarray, pos: NDArray[np.int64], fmt: Format) -> np.ndarray:
    """The bodies of the records at ``pos`` as one structured array of ``fmt.dtype``."""
    body = fmt.length - 3
    if len(pos) == 0:
        return np.zeros(0, fmt.dtype)
    # rows of a strided (copy-free) view, one per possible start: only the records are copied
    windows = np.lib.stride_tricks.sliding_window_view(data[3:], body)
    return np.ascontiguousarray(windows[pos]).view(fmt.dtype).reshape(len(pos))


def read_dataflash(path: str | Path, types: Iterable[str] | None = None) -> DataFlashLog:
    """Decode a DataFlash ``.bin`` log (every type, or only ``types`` plus the format records).

    Raises :class:`DataFlashError` for an empty file or one with no valid FMT record.
    """
    path = Path(path)
    data = _read_bytes(path)
    n_bytes = len(data)
    stats = DataFlashStats(bytes_total=n_bytes)
    heads = np.flatnonzero(data[:-2] == HEAD1)  # one pass; then the second byte of those
    heads = heads[data[heads + 1] == HEAD2].astype(np.int64)
    tid = data[heads + 2]

    # Layouts from every FMT record; those off the chain are checked again below.
    fmt_pos = heads[(tid == FMT_TYPE) & (heads + FMT_LENGTH <= n_bytes)]
    by_id: dict[int, Format] = {}
    for rec in _gather(data, fmt_pos, _FMT_SELF).tolist():
        f = _parse_format(*rec)
        if f is not None and f.type_id != FMT_TYPE:
            by_id[f.type_id] = f
    if not by_id:
        raise DataFlashError(f"{path}: no DataFlash FMT record (not a .bin log)")
    length = np.zeros(256, np.int64)
    length[FMT_TYPE] = FMT_LENGTH
    for f in by_id.values():
        length[f.type_id] = f.length
    known = (length[tid] > 0) & (heads + length[tid] <= n_bytes)  # whole records only
    cand, ctype = heads[known], tid[known]
    path_idx = _chain(cand, length[ctype])
    pos, ptype = cand[path_idx], ctype[path_idx]
    end = pos + length[ptype]
    if len(pos):
        gaps = pos[1:] - end[:-1]
        stats.skipped_bytes = int(gaps.sum())
        stats.resyncs = int(np.count_nonzero(gaps))
        stats.leading_bytes = int(pos[0])
        stats.tail_bytes = int(n_bytes - end[-1])
    else:
        stats.leading_bytes = n_bytes
    stats.records = len(pos)
    if stats.resyncs:
        stats.warnings.append(
            f"{stats.skipped_bytes} bytes skipped to resynchronise in {stats.resyncs} places"
        )

    # The formats that are on the chain are the ones that hold.
    on_chain = pos[ptype == FMT_TYPE]
    chain_fmts: dict[int, Format] = {}
    for rec in _gather(data, on_chain, _FMT_SELF).tolist():
        f = _parse_format(*rec)
        if f is None:
            stats.bad_formats += 1
        elif f.type_id != FMT_TYPE:
            chain_fmts[f.type_id] = f
    if stats.bad_formats:
        stats.warnings.append(f"{stats.bad_formats} FMT records that describe no valid layout")
    formats = {"FMT": _FMT_SELF}
    type_ids = {FMT_TYPE: "FMT"}
    for f in chain_fmts.values():
        formats[f.name] = f
        type_ids[f.type_id] = f.name
    order = np.argsort(ptype, kind="stable")
    sorted_types = ptype[order]
    bounds = np.searchsorted(sorted_types, np.arange(257))
    positions: dict[str, NDArray[np.int64]] = {}
    for t_id, name in type_ids.items():
        p = pos[order[bounds[t_id] : bounds[t_id + 1]]]
        positions[name] = p
        stats.per_type[name] = len(p)
    if stats.resyncs:
        before, n_before = np.unique(ptype[:-1][gaps > 0], return_counts=True)
        stats.resyncs_after = {
            type_ids.get(int(t), f"type {int(t)}"): int(c)
            for t, c in zip(before.tolist(), n_before.tolist(), strict=True)
        }
    unknown = int(sum(bounds[t + 1] - bounds[t] for t in range(256) if t not in type_ids))
    if unknown:
        stats.warnings.append(f"{unknown} records of a type with no valid FMT on the chain")

    meta = ("FMT", "FMTU", "UNIT", "MULT")
    wanted = set(positions) if types is None else set(types) | set(meta)
    records = {
        name: _gather(data, p, formats[name]) for name, p in positions.items() if name in wanted
    }
    unit_labels: dict[str, str] = {}
    mult_values: dict[str, float] = {}
    if "UNIT" in records and len(records["UNIT"]):
        for i, lab in zip(
            records["UNIT"]["Id"].tolist(), records["UNIT"]["Label"].tolist(), strict=True
        ):
            unit_labels[chr(i & 0xFF)] = _text(lab)
    if "MULT" in records and len(records["MULT"]):
        for i, m in zip(
            records["MULT"]["Id"].tolist(), records["MULT"]["Mult"].tolist(), strict=True
        ):
            mult_values[chr(i & 0xFF)] = float(f"{m:.7g}")  # logged as float, stored as double
    if "FMTU" in records and len(records["FMTU"]):
        fu = records["FMTU"]
        for t_id, uids, mids in zip(
            fu["FmtType"].tolist(), fu["UnitIds"].tolist(), fu["MultIds"].tolist(), strict=True
        ):
            name = type_ids.get(t_id)
            if name is not None and name != "FMT":
                f = formats[name]
                formats[name] = Format(
                    f.type_id, f.name, f.length, f.format, f.columns,
                    units=_text(uids), mults=_text(mids),
                )  # fmt: skip
    return DataFlashLog(
        path=path,
        formats=formats,
        records=records,
        file_order={name: positions[name] for name in records},
        unit_labels=unit_labels,
        mult_values=mult_values,
        stats=stats,
    )


_FMT_SELF = Format(FMT_TYPE, "FMT", FMT_LENGTH, "BBnNZ", ("Type", "Length", "Name", "Format",
                   "Columns"))  # fmt: skip
