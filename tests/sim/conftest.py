"""Fixture of the simulator tests: pymavlink's global state put back after each test (pymavlink
switches its process-wide dialect and sets ``MAVLINK20`` when it first meets a MAVLink 2 frame)."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest
from pymavlink import mavutil


@pytest.fixture(autouse=True)
def _restore_pymavlink_globals() -> Iterator[None]:
    env = os.environ.get("MAVLINK20")
    module, dialect = mavutil.mavlink, mavutil.current_dialect
    yield
    if env is None:
        os.environ.pop("MAVLINK20", None)
    else:
        os.environ["MAVLINK20"] = env
    mavutil.mavlink, mavutil.current_dialect = module, dialect
