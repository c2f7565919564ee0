"""Shared test fixtures.

The real telemetry logs live outside the project, in ``../shared/data/tlogs`` (read-only, never
copied in). Outside CI a test that needs them is skipped when they are missing; in CI (the ``CI``
environment variable set) it fails loudly instead.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from mavframes.sim import write_tlog

from support.cli import SIM, stop_leftovers
from support.shared import SHARED_TLOGS

#: Fixtures kept beside their helpers: the synthetic flights and the .rrd reader.
pytest_plugins = ["support.flights"]

# Property tests count examples, never time them: on a busy 2-core machine one example can take
# far longer than Hypothesis' default 200 ms deadline without anything being wrong.
settings.register_profile("mavframes", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("mavframes")


@pytest.fixture(autouse=True)
def _no_process_outlives_its_test():
    """However a test ends, a ``mavframes`` process it started ends with it."""
    yield
    stop_leftovers()


@pytest.fixture(scope="session")
def tlog_dir() -> Path:
    """The folder of real logs; fails in CI and skips elsewhere when it is missing."""
    if not SHARED_TLOGS.is_dir() or not any(SHARED_TLOGS.glob("*.tlog")):
        msg = f"real telemetry logs not found at {SHARED_TLOGS}"
        if os.environ.get("CI"):
            pytest.fail(msg + " (CI must provide ../shared/data/tlogs)")
        pytest.skip(msg)
    return SHARED_TLOGS


@pytest.fixture(scope="session")
def shared_tlog(tlog_dir: Path):
    """Callable giving the path of one shared log by name (fails loudly if that one is missing)."""

    def get(name: str) -> Path:
        p = tlog_dir / name
        if not p.is_file():
            pytest.fail(f"expected real log {p} is missing")
        return p

    return get


@pytest.fixture(scope="session")
def sim_log(tmp_path_factory):
    """(path, SimResult) of a small simulated tlog, written once per session."""
    path = tmp_path_factory.mktemp("cli") / "flight.tlog"
    return path, write_tlog(path, config=SIM, extra_streams=True)
