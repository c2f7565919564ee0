"""A vehicle's table grown chunk by chunk, never stacked at the end.

A live run keeps some columns of every row for the whole flight (the summary's). Kept as a list
of chunks, the end of a long run stacks them (:func:`mavframes.tables.concat_rows`) while the
chunks are still held: twice the memory at once, and thousands of small freed blocks the heap
does not give back. :class:`GrowingRows` instead writes each chunk's columns into one buffer per
column, so the whole table is there at any time, as views.

Each large buffer is an anonymous memory map: its pages take memory only once written, so a
capacity doubled ahead of the rows costs nothing until they come, and a buffer outgrown goes
back to the system as soon as it is dropped (one column copied at a time, never the whole
table).
"""

from __future__ import annotations

import mmap
from dataclasses import fields
from typing import Generic, TypeVar

import numpy as np

from mavframes.tables import _is_table

T = TypeVar("T")

#: Rows a new table has room for at least: none ahead of its first part (a vehicle that sends
#: one chunk and goes, as many may, costs that chunk), then twice the rows at each growth.
START_ROWS = 1
#: Buffers of this size [bytes] and more are memory maps of their own.
MAP_BYTES = 1 << 18


def _mapped(rows: int, like: np.ndarray, dtype: np.dtype | None = None) -> np.ndarray:
    """A ``(rows, *like.shape[1:])`` array of ``like``'s dtype (or ``dtype``): from
    :data:`MAP_BYTES` on in its own anonymous memory map (zero pages until written), below
    that from the heap (many small vehicles would otherwise use up the process's maps)."""
    shape = (rows, *like.shape[1:])
    dtype = like.dtype if dtype is None else np.dtype(dtype)
    nbytes = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if nbytes < MAP_BYTES:
        return np.empty(shape, dtype=dtype)
    return np.ndarray(shape, dtype=dtype, buffer=mmap.mmap(-1, nbytes))


def _is_fill(v: np.ndarray) -> bool:
    """A read-only broadcast fill: one value repeated along the rows (zero strides)."""
    return bool(v.ndim) and not any(v.strides)


class GrowingRows(Generic[T]):
    """One vehicle's tables appended row-wise (``append``); :meth:`table` is their
    :func:`~mavframes.tables.concat_rows`, built from views of the buffers.

    A column that is a broadcast fill (e.g. one :func:`mavframes.live.session.compact` dropped)
    with the same value in every part so far stays a fill and takes no memory. Fields that are
    not columns (the vehicle, its sources) are the last part's. Appending after :meth:`table`
    is allowed: buffers that must grow are then copied, so the views handed out stay valid.
    """

    def __init__(self, start_rows: int = START_ROWS) -> None:
        self.rows = 0
        self._capacity = 0
        self._start_rows = max(int(start_rows), 1)
        #: per column path: its buffer (capacity rows), or the one value of a fill so far
        self._columns: dict[tuple[str, ...], np.ndarray] = {}
        self._fills: dict[tuple[str, ...], np.ndarray] = {}
        self._last: T | None = None

    def __len__(self) -> int:
        return self.rows

    def append(self, table: T) -> None:
        """Add the rows of ``table`` (same structure, column shapes and dtypes each time)."""
        m = len(table)  # type: ignore[arg-type]
        if self._last is None:
            self._last = table
        if m == 0:
            return
        if self.rows + m > self._capacity:
            self._grow(max(2 * self._capacity, self._start_rows, self.rows + m))
        self._write(table, (), self.rows, m)
        self.rows += m
        self._last = table

    def _grow(self, capacity: int) -> None:
        for path, old in self._columns.items():
            new = _mapped(capacity, old)
            new[: self.rows] = old[: self.rows]
            self._columns[path] = new  # the old map is unmapped once no view holds it
        self._capacity = capacity

    def _write(self, table: object, prefix: tuple[str, ...], start: int, m: int) -> None:
        for f in fields(table):  # type: ignore[arg-type]
            v = getattr(table, f.name)
            path = (*prefix, f.name)
            if _is_table(v):
                self._write(v, path, start, m)
                continue
            if not isinstance(v, np.ndarray):
                continue
            buf = self._columns.get(path)
            if buf is None:
                fill = self._fills.get(path)
                if _is_fill(v) and (start == 0 or _same_value(fill, v[:1])):
                    self._fills.setdefault(path, v[:1])  # a view: still a fill
                    continue
                buf = _mapped(self._capacity, v if fill is None else fill)
                if fill is not None:  # the rows so far were that fill
                    buf[:start] = fill
                self._fills.pop(path, None)
            if v.dtype != buf.dtype and np.result_type(buf, v) != buf.dtype:
                wider = _mapped(self._capacity, buf, np.result_type(buf, v))
                wider[:start] = buf[:start]
                buf = wider
            self._columns[path] = buf
            buf[start : start + m] = v

    def table(self) -> T:
        """The rows so far as one table (column views: valid after later appends too)."""
        if self._last is None:
            raise ValueError("no table was appended")
        return self._build(self._last, ())

    def _build(self, part: T, prefix: tuple[str, ...]) -> T:
        kwargs = {}
        for f in fields(part):  # type: ignore[arg-type]
            v = getattr(part, f.name)
            path = (*prefix, f.name)
            if _is_table(v):
                kwargs[f.name] = self._build(v, path)
            elif not isinstance(v, np.ndarray):
                kwargs[f.name] = v
            elif path in self._columns:
                kwargs[f.name] = self._columns[path][: self.rows]
            else:
                fill = self._fills.get(path, v[:1])
                kwargs[f.name] = np.broadcast_to(fill, (self.rows, *v.shape[1:]))
        return type(part)(**kwargs)


def _same_value(fill: np.ndarray | None, value: np.ndarray) -> bool:
    """Whether a fill's one row and ``value`` (one row) are the same bytes (NaN equals NaN)."""
    return (
        fill is not None
        and fill.dtype == value.dtype
        and fill.shape == value.shape
        and np.ascontiguousarray(fill).tobytes() == np.ascontiguousarray(value).tobytes()
    )
