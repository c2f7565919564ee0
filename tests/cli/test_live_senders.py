"""Who counts as a vehicle over a real link: senders of ATTITUDE without HEARTBEAT, fed to
``mavframes live --passive`` on UDP 127.0.0.1 with pymavlink's encoder, against the same frames
written as a tlog and exported by ``mavframes export``; and what the summary says of a run that
derived nothing.

Truth: every frame is built here, so the rows each sender must give (one per ATTITUDE) and their
attitude are known before anything runs.
"""

from __future__ import annotations

import re
import signal
import socket
import struct
import time

import numpy as np
import pyarrow.parquet as pq
from pymavlink.dialects.v20 import ardupilotmega as apm

from support.cli import mavframes, start
from support.ports import free_udp_port
from support.proc import wait_until

T0_US = 1_700_000_000_000_000


def _pack(mav, msg) -> bytes:
    frame = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def _attitudes(sysid: int, n: int, dt_ms: int, roll_rad: float) -> list[bytes]:
    """``n`` ATTITUDE frames of one sender, ``dt_ms`` apart on its boot clock, no HEARTBEAT."""
    mav = apm.MAVLink(None, srcSystem=sysid, srcComponent=1)
    return [
        _pack(mav, apm.MAVLink_attitude_message(dt_ms * i, roll_rad, 0.05, 0.01 * i, 0, 0, 0))
        for i in range(n)
    ]


def _received(mon) -> int:
    """Messages received, by the latest status line (0 before one)."""
    status = [ln for ln in mon.err_lines if ln.startswith("link: ")]
    return int(re.search(r"; (\d+) messages", status[-1])[1]) if status else 0


def _live(tmp_path, frames: list[tuple[float, bytes]], then=None, export=None) -> str:
    """Send ``(pause before [s], frame)`` to ``live --passive``, then ``then`` every 0.25 s
    (if given) until a status line counts every frame (a status line comes only with a
    message); its summary."""
    port = free_udp_port()
    args = ["--export", export] if export is not None else []
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", tmp_path / "l.rrd",
                *args)  # fmt: skip
    mon.wait_for("listening on")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for pause_s, frame in frames:
            if pause_s:
                time.sleep(pause_s)
            s.sendto(frame, ("127.0.0.1", port))

        def counted() -> bool:
            if _received(mon) >= len(frames):
                return True
            if then is not None:
                time.sleep(0.25)
                s.sendto(then(), ("127.0.0.1", port))
            return False

        wait_until(counted, "a status line counting every frame")
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    return out


def test_attitude_senders_without_heartbeat_give_rows_live_as_in_replay(tmp_path):
    """300 ATTITUDEs at once from one sender, then 80 at 4 per second from another, none with
    a HEARTBEAT: both are vehicles (of unknown type), live as in replay, whatever the timing."""
    first, second = _attitudes(1, 300, 40, 0.1), _attitudes(2, 80, 250, -0.2)
    live = tmp_path / "live.parquet"
    out = _live(tmp_path, [(0.0, f) for f in first] + [(0.25, f) for f in second], export=live)
    assert "380 messages" in out, out
    assert "sys1_comp1: UNKNOWN / UNKNOWN, 300 attitude samples" in out, out
    assert "sys2_comp1: UNKNOWN / UNKNOWN, 80 attitude samples" in out, out
    assert "no vehicle ignored" not in out, out

    tlog = tmp_path / "same.tlog"
    stamps = [T0_US + 1000 * i for i in range(300)] + [T0_US + 400_000 + 250_000 * i
                                                        for i in range(80)]  # fmt: skip
    tlog.write_bytes(b"".join(struct.pack(">Q", t) + f for t, f in
                              zip(stamps, first + second, strict=True)))  # fmt: skip
    replayed = tmp_path / "replay.parquet"
    r = mavframes("export", tlog, "--out", replayed, timeout=120)
    assert r.returncode == 0, r.stderr

    got, want = pq.read_table(live).to_pydict(), pq.read_table(replayed).to_pydict()
    for table in (got, want):
        sysid = np.asarray(table["sysid"])
        assert (np.count_nonzero(sysid == 1), np.count_nonzero(sysid == 2)) == (300, 80)
    order_got = np.lexsort((got["time_boot_s"], got["sysid"]))
    order_want = np.lexsort((want["time_boot_s"], want["sysid"]))
    for col in ("sysid", "time_boot_s", "roll_deg", "pitch_deg", "yaw_deg"):
        a, b = np.asarray(got[col], float)[order_got], np.asarray(want[col], float)[order_want]
        np.testing.assert_allclose(a, b, atol=1e-4, err_msg=col)
    sysid, roll_deg = np.asarray(got["sysid"]), np.asarray(got["roll_deg"])
    np.testing.assert_allclose(roll_deg[sysid == 1], np.rad2deg(0.1), atol=1e-4)
    np.testing.assert_allclose(roll_deg[sysid == 2], np.rad2deg(-0.2), atol=1e-4)


def test_a_run_that_derives_nothing_says_what_arrived_and_why(tmp_path):
    """A ground station's ATTITUDEs and a camera's heartbeats: nothing to derive, and the
    summary says what came from whom."""
    gcs = apm.MAVLink(None, srcSystem=255, srcComponent=190)
    camera = apm.MAVLink(None, srcSystem=1, srcComponent=100)
    frames = [_pack(gcs, apm.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))]
    frames += [_pack(gcs, apm.MAVLink_attitude_message(40 * i, 0, 0, 0, 0, 0, 0))
               for i in range(20)]  # fmt: skip

    def camera_heartbeat() -> bytes:
        return _pack(camera, apm.MAVLink_heartbeat_message(30, 8, 0, 0, 4, 3))

    out = _live(tmp_path, [(0.0, f) for f in frames], then=camera_heartbeat)
    said = [ln for ln in out.splitlines() if "nothing to derive" in ln]
    assert len(said) == 1, out
    got = re.fullmatch(
        r"  (\d+) messages from 2 senders, 20 ATTITUDE of ground stations ignored:"
        r" nothing to derive",
        said[0],
    )
    assert got and int(got[1]) > len(frames), said  # and the camera's heartbeats
