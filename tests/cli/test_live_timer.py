"""`mavframes live` emits a row on time when the messages that would bracket it do not come.

A real monitor on UDP 127.0.0.1: one attitude sample arrives after the newest velocity, and then
nothing more. The row cannot wait for a velocity that never comes; the monitor's timer emits it
(its "receiving" line comes with no further datagram), holding the latest velocity, and says so.
"""

from __future__ import annotations

import signal
import socket

import numpy as np
import pyarrow.parquet as pq
from pymavlink.dialects.v20 import ardupilotmega as apm

from support.cli import BODY, start
from support.ports import free_udp_port
from support.rrd import Recording


def test_a_row_whose_velocity_never_comes_is_emitted_by_the_timer(tmp_path):
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", tmp_path / "t.rrd",
                "--export", tmp_path / "t.parquet")  # fmt: skip
    mon.wait_for("listening on")
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [
        apm.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3),
        apm.MAVLink_global_position_int_message(
            1000, 473977420, 85455940, 600000, 100000, 1500, -400, 0, 9000
        ),  # fmt: skip
        apm.MAVLink_local_position_ned_message(1000, 10.0, 20.0, -100.0, 15.0, -4.0, 0.0),
        apm.MAVLink_attitude_message(1040, 0.1, 0.05, 1.0, 0.0, 0.0, 0.0),  # 40 ms after them
    ]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for f in frames:
            s.sendto(f.pack(mav), ("127.0.0.1", port))
            mav.seq += 1
    mon.wait_for("receiving sys1_comp1")  # no datagram since: only the timer could emit it
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    assert "1 rows not bracketed by their velocity in time: the latest held, up to 40 ms" in out
    t = pq.read_table(tmp_path / "t.parquet").to_pydict()
    assert t["time_boot_s"] == [1.04]
    np.testing.assert_allclose([t["vn_mps"][0], t["ve_mps"][0]], [15.0, -4.0], atol=1e-6)
    assert (
        len(Recording(tmp_path / "t.rrd", footer=False).column(BODY, "Transform3D:quaternion")) == 1
    )
