"""The command-line helpers: a process a test started does not outlive the test."""

from __future__ import annotations

import signal

from support.cli import start, stop_leftovers
from support.ports import free_udp_port


def test_a_started_monitor_left_running_or_stopped_is_ended():
    mon = start("live", f"udpin:127.0.0.1:{free_udp_port()}", "--passive")
    mon.wait_for("listening on")
    mon.signal(signal.SIGSTOP)  # as a test that failed between SIGSTOP and SIGCONT leaves it
    assert mon.proc.poll() is None
    assert stop_leftovers() == 1
    assert mon.proc.poll() is not None
    assert stop_leftovers() == 0
