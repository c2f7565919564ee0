"""Fixtures of the command-line tests (helpers: :mod:`support.cli`)."""

from __future__ import annotations

import pytest

from mavframes.sim import write_tlog

from support.cli import SIM


@pytest.fixture(scope="session")
def sim_log(tmp_path_factory):
    """(path, SimResult) of a small simulated tlog, written once per session."""
    path = tmp_path_factory.mktemp("cli") / "flight.tlog"
    return path, write_tlog(path, config=SIM, extra_streams=True)
