"""Ctrl-C and SIGTERM against a real running process: every row logged before is in the file.

The child logs a synthetic flight row by row to an .rrd inside a ``StopOnSignals`` and
prints each row's index once logged; the test signals it part-way, then reads the file back.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from mavframes.sinks.rerun_scene import paths

CHILD = """
import sys, time
from support.flights import flight_one
from mavframes.sinks.rerun_live import LiveLogger
from mavframes.sinks.rerun_open import StopOnSignals, open_recording
from mavframes.tables import take_rows

derived, _ = flight_one()
opened = open_recording("mavframes-test", rrd_path=sys.argv[1])
logger = LiveLogger(opened.rec)
with StopOnSignals(opened, before_close=logger.flush) as guard:
    for i in range(len(derived)):
        if guard.stop.is_set():
            break
        logger.log(take_rows(derived, slice(i, i + 1)))
        print("row", i, flush=True)
        time.sleep(0.01)
print("stopped", guard.signum, flush=True)
"""


class _Lines:
    """The child's stdout lines, read on a thread (so waiting can time out)."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._thread.start()

    def _read(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            with self._cond:
                self.lines.append(line.strip())
                self._cond.notify_all()

    def wait_rows(self, n: int, timeout_s: float) -> None:
        with self._cond:
            ok = self._cond.wait_for(
                lambda: sum(x.startswith("row ") for x in self.lines) >= n, timeout_s
            )
        assert ok, f"child logged only {self.lines[-3:]}"

    def join(self) -> None:
        self._thread.join(timeout=10)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_signal_flushes_and_closes(tmp_path, signum, flight1, read_rrd):
    rrd = tmp_path / "flight.rrd"
    tests = str(Path(__file__).parents[1])  # where the child finds support.flights
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(rrd)],
        env={**os.environ, "PYTHONPATH": tests},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = _Lines(proc)
        lines.wait_rows(40, timeout_s=60)
        proc.send_signal(signum)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    lines.join()
    stderr = proc.stderr.read()
    assert rc == 0, stderr
    assert lines.lines[-1] == f"stopped {int(signum)}"
    logged = [int(x.split()[1]) for x in lines.lines if x.startswith("row ")]
    n = logged[-1] + 1
    d, _ = flight1
    assert logged == list(range(n)) and 40 <= n < len(d)  # stopped part-way

    rec = read_rrd(rrd)  # the footer is there: the file was closed properly
    p = paths(d.vehicle)
    cols = [rec.column(p.frame_paths[f], "Transform3D:quaternion") for f in ("v1", "v2", "body")]
    assert [len(c) for c in cols] == [n, n, n]  # every row logged before the signal
    R = np.eye(3)
    for c in cols:
        R = R @ Rotation.from_quat(c.values()).as_matrix()
    np.testing.assert_allclose(R, np.swapaxes(d.R_body_from_ned[:n], 1, 2), atol=2e-6)
    scalars = rec.column(p.plots["airspeed"], "Scalars:scalars")
    assert len(scalars) == n


def test_second_signal_breaks_out_and_handlers_come_back(tmp_path, flight1, read_rrd):
    from mavframes.sinks.rerun_columns import log_columns
    from mavframes.sinks.rerun_open import StopOnSignals, open_recording

    before = signal.getsignal(signal.SIGTERM)
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "f.rrd")
    closed_after = []
    with pytest.raises(KeyboardInterrupt):
        with StopOnSignals(opened, before_close=lambda: closed_after.append(opened.closed)) as g:
            log_columns(opened.rec, [flight1[0]])
            signal.raise_signal(signal.SIGTERM)
            assert g.stop.is_set() and g.signum == signal.SIGTERM
            signal.raise_signal(signal.SIGINT)  # a stuck loop: the second signal raises
    assert closed_after == [False] and opened.closed  # flushed first, then closed
    assert signal.getsignal(signal.SIGTERM) is before
    rec = read_rrd(tmp_path / "f.rrd")
    assert len(rec.column(paths("sys1_comp1").frame_paths["body"], "Transform3D:quaternion")) == 600
