"""Shared-log fixture and pymavlink's DFReader as the oracle of the DataFlash tests."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from support.shared import SHARED_DATAFLASH


def shared_bin(name: str) -> Path:
    """A shared ``.bin`` log; fails in CI and skips elsewhere when it is missing."""
    path = SHARED_DATAFLASH / name
    if not path.is_file():
        msg = f"real DataFlash log not found at {path}"
        if os.environ.get("CI"):
            pytest.fail(msg + " (CI must provide ../shared/data/dataflash)")
        pytest.skip(msg)
    return path


def dfreader_columns(path: Path, types: list[str] | None = None) -> dict[str, dict[str, list]]:
    """Every record of ``types`` (all when None) as pymavlink's DFReader returns it, by field."""
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path))
    out: dict[str, dict[str, list]] = {}
    while True:
        m = reader.recv_match(type=types)
        if m is None:
            break
        names = m.get_fieldnames()
        cols = out.setdefault(m.get_type(), {f: [] for f in names})
        for f in names:
            cols[f].append(getattr(m, f))
    return out


def same_values(ours: np.ndarray, theirs: list) -> bool:
    """Exactly equal, NaN equal to NaN; strings, bytes and arrays element by element."""
    if len(ours) != len(theirs):
        return False
    if ours.dtype == object or ours.ndim > 1:
        return all(
            a == b if isinstance(b, (str, bytes)) else list(a) == list(b)
            for a, b in zip(ours.tolist(), theirs, strict=True)
        )
    a = np.asarray(ours, dtype=np.float64)
    return np.array_equal(a, np.asarray(theirs, dtype=np.float64), equal_nan=True)
