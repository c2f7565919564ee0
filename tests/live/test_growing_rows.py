"""GrowingRows: a vehicle's table appended chunk by chunk equals the parts stacked at once
(concat_rows), fills stay fills, and the views it hands out survive later growth."""

from __future__ import annotations

import dataclasses
import mmap

import numpy as np
import pytest

from mavframes.live import growing_rows
from mavframes.live.growing_rows import GrowingRows
from mavframes.live.session import compact
from mavframes.pipeline import read_log
from mavframes.sim import SimConfig, write_tlog
from mavframes.tables import concat_rows, take_rows


@pytest.fixture(scope="module")
def derived(tmp_path_factory):
    path = tmp_path_factory.mktemp("grow") / "flight.tlog"
    write_tlog(path, config=SimConfig(duration_s=60.0, plan="box", wind_speed_mps=7.0))
    (d,) = read_log(path).vehicles
    return d


def _parts(table, sizes):
    """``table`` cut into consecutive parts of the given sizes (the last takes the rest)."""
    out, start = [], 0
    for n in sizes:
        out.append(take_rows(table, slice(start, start + n)))
        start += n
    out.append(take_rows(table, slice(start, len(table))))
    return out


def _columns(table, prefix=""):
    """Every array column of ``table`` and its sub-tables, by dotted name."""
    out = {}
    for f in dataclasses.fields(table):
        v = getattr(table, f.name)
        if isinstance(v, np.ndarray):
            out[prefix + f.name] = v
        elif dataclasses.is_dataclass(v) and hasattr(v, "__len__"):
            out.update(_columns(v, prefix + f.name + "."))
    return out


def _assert_same(got, want):
    assert len(got) == len(want)
    a, b = _columns(got), _columns(want)
    assert a.keys() == b.keys()
    for name in b:
        assert a[name].shape == b[name].shape, name
        assert a[name].dtype == b[name].dtype, name
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
        # a fill of concat_rows (zero strides, no memory) is a fill here too, and the reverse
        assert (not any(a[name].strides)) == (not any(b[name].strides)), name
    assert got.vehicle == want.vehicle


@pytest.fixture(params=["heap", "maps"])
def buffers(request, monkeypatch):
    """Small buffers from the heap (as a short flight's), or every buffer a memory map."""
    if request.param == "maps":
        monkeypatch.setattr(growing_rows, "MAP_BYTES", 0)
    return request.param


@pytest.mark.parametrize("compacted", [False, True])
def test_appended_parts_equal_the_parts_stacked_at_once(derived, compacted, buffers):
    rng = np.random.default_rng(3)
    sizes = rng.integers(1, 120, size=20).tolist()  # uneven parts, many growths from 16 rows
    parts = _parts(compact(derived) if compacted else derived, sizes)
    grown = GrowingRows(start_rows=16)
    for p in parts:
        grown.append(p)
    _assert_same(grown.table(), concat_rows(parts))
    assert len(grown) == len(derived)


def test_a_fill_becomes_a_column_when_its_value_changes(derived, buffers):
    parts = _parts(compact(derived), [100, 100, 100])
    fills = [n for n, v in _columns(parts[0]).items() if not any(v.strides) and v.dtype.kind == "f"]
    assert fills  # compact left float columns as NaN fills
    name = fills[0]
    # the third part carries real values in that column: the rows before it stay NaN
    third = parts[2]
    shape = getattr_path(third, name).shape
    set_path(third, name, np.arange(np.prod(shape), dtype=float).reshape(shape))
    grown = GrowingRows(start_rows=8)
    for p in parts:
        grown.append(p)
    got = getattr_path(grown.table(), name)
    assert any(got.strides)  # stored now
    n01 = len(parts[0]) + len(parts[1])
    assert np.isnan(got[:n01]).all()
    np.testing.assert_array_equal(got[n01 : n01 + len(third)], getattr_path(third, name))
    _assert_same(grown.table(), concat_rows(parts))


def test_views_handed_out_stay_valid_when_the_buffers_grow(derived, buffers):
    parts = _parts(compact(derived), [10] * 30)
    grown = GrowingRows(start_rows=4)
    grown.append(parts[0])
    early = grown.table()
    t_early = early.aligned.t_unix_s.copy()
    for p in parts[1:]:
        grown.append(p)  # grows many times past the views of ``early``
    np.testing.assert_array_equal(early.aligned.t_unix_s, t_early)
    np.testing.assert_array_equal(grown.table().aligned.t_unix_s, derived.aligned.t_unix_s)
    if buffers == "maps":  # the buffer behind the views is a map of its own, still open
        base = early.aligned.t_unix_s.base
        while isinstance(base, np.ndarray):
            base = base.base
        assert isinstance(base, mmap.mmap) and not base.closed


def test_a_wider_dtype_later_widens_the_column(derived):
    parts = _parts(compact(derived), [50, 50])
    name = "aligned.segment"
    first = getattr_path(parts[0], name)
    assert first.dtype.kind in "iu" and any(first.strides)  # an integer column, stored
    set_path(parts[2], name, getattr_path(parts[2], name).astype(np.float64) + 0.5)
    grown = GrowingRows(start_rows=8)
    for p in parts:
        grown.append(p)
    got = getattr_path(grown.table(), name)
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got[:50], first)
    np.testing.assert_array_equal(got[100:], getattr_path(parts[2], name))


def test_no_rows_is_an_empty_table_and_no_parts_an_error(derived):
    grown = GrowingRows()
    with pytest.raises(ValueError, match="no table"):
        grown.table()
    grown.append(take_rows(derived, slice(0, 0)))
    assert len(grown.table()) == 0


def getattr_path(table, name):
    for part in name.split("."):
        table = getattr(table, part)
    return table


def set_path(table, name, value):
    *heads, last = name.split(".")
    for part in heads:
        table = getattr(table, part)
    object.__setattr__(table, last, value)


def test_the_summary_columns_are_read_off_the_table_s_fields(derived):
    from mavframes.live.session import SUMMARY_COLUMNS
    from mavframes.tables import Derived, column_paths

    # as they were written by hand, worked out again here
    assert SUMMARY_COLUMNS == {
        "aligned.t_unix_s", "aligned.t_boot_s", "aligned.segment", "aligned.airspeed_reported",
        "aligned.gps_course_rad", "aligned.gps_groundspeed_mps", "aligned.wind_autopilot_ned",
        "groundspeed_3d", "airspeed_tas", "alpha", "course", "wind_source", "undefined",
        "wind_estimate", "residuals",
    }  # fmt: skip
    for path in SUMMARY_COLUMNS:  # every one is a column (or sub-table) of a real table
        v = derived
        for name in path.split("."):
            v = getattr(v, name)
        assert isinstance(v, np.ndarray) or dataclasses.is_dataclass(v), path
    # compact keeps exactly those: the others become fills
    kept = compact(derived)
    assert not any(kept.aligned.roll.strides) and any(kept.aligned.t_unix_s.strides)
    np.testing.assert_array_equal(kept.wind_estimate.wind_ned, derived.wind_estimate.wind_ned)
    # a name that is not a field is refused at once, also below a column
    assert column_paths(lambda d: (d.aligned.roll, d.residuals), Derived) == {
        "aligned.roll",
        "residuals",
    }
    with pytest.raises(AttributeError, match="no column 'rol'"):
        column_paths(lambda d: (d.aligned.rol,), Derived)
    with pytest.raises(AttributeError):
        column_paths(lambda d: (d.alpha.real,), Derived)
