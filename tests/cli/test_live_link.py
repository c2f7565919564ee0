"""`mavframes live` on links that cannot work, outputs that cannot be written, and a monitor
stopped under load: one line and exit 2 before any output is touched; every loss counted."""

from __future__ import annotations

import json
import os
import re
import signal
import socket

import pyarrow.parquet as pq
import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from support.cli import mavframes, start
from support.ports import free_udp_port
from support.proc import wait_until
from support.rrd import Recording

PRECIOUS = b"an earlier flight's recording, not to be lost"


def _precious(tmp_path):
    rrd = tmp_path / "precious.rrd"
    rrd.write_bytes(PRECIOUS)
    return rrd


def _fails_cleanly(r, says: str) -> None:
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    ("connection", "says"),
    [
        ("udpin:0.0.0.0", "bad connection"),
        ("udpout:no-such-host.invalid:14550", "does not resolve"),
        ("tcp:no-such-host.invalid:5760", "does not resolve"),
        ("udpin:192.0.2.7:14550", "not an address of this machine"),
        ("/dev/ttyNOSUCH0", "does not exist"),
    ],
    ids=["malformed", "udp-host", "tcp-host", "not-local", "no-device"],
)
def test_a_link_that_cannot_work_fails_before_the_recording_is_touched(tmp_path, connection, says):
    rrd = _precious(tmp_path)
    r = mavframes("live", connection, "--rrd", rrd, "--overwrite", "--export",
                  tmp_path / "x.parquet", "--duration", "30", timeout=60)  # fmt: skip
    _fails_cleanly(r, says)
    assert rrd.read_bytes() == PRECIOUS
    assert not (tmp_path / "x.parquet").exists()


def test_a_port_another_ground_station_holds_is_refused(tmp_path):
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    other.bind(("127.0.0.1", 0))
    try:
        rrd = _precious(tmp_path)
        port = other.getsockname()[1]
        r = mavframes("live", f"udpin:127.0.0.1:{port}", "--rrd", rrd, "--overwrite",
                      "--duration", "30", timeout=60)  # fmt: skip
    finally:
        other.close()
    _fails_cleanly(r, "in use")
    assert rrd.read_bytes() == PRECIOUS


def test_an_export_folder_that_is_not_writable_fails_first(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    rrd = _precious(tmp_path)
    port = free_udp_port()
    bad = ro / "nope" / "x.parquet"
    r = mavframes("live", f"udpin:127.0.0.1:{port}", "--rrd", rrd, "--overwrite",
                  "--export", bad, "--duration", "30", timeout=60)  # fmt: skip
    _fails_cleanly(r, "no such folder")
    assert rrd.read_bytes() == PRECIOUS


def test_signing_options_are_checked_first(tmp_path):
    rrd = _precious(tmp_path)
    port = free_udp_port()
    r = mavframes("live", f"udpin:127.0.0.1:{port}", "--rrd", rrd, "--overwrite",
                  "--require-signing", timeout=60)  # fmt: skip
    _fails_cleanly(r, "--require-signing needs --signing-key")
    r = mavframes("live", f"udpin:127.0.0.1:{port}", "--rrd", rrd, "--overwrite",
                  "--signing-key", f"@{tmp_path / 'missing.key'}", timeout=60)  # fmt: skip
    _fails_cleanly(r, "cannot read")
    assert rrd.read_bytes() == PRECIOUS


def _attitude_frames(n: int, sysid: int = 1, heartbeat_every: int | None = None):
    """A HEARTBEAT, then ``n`` ATTITUDEs (another HEARTBEAT before each ``heartbeat_every``),
    numbered in sequence as one sender numbers them."""
    mav = apm.MAVLink(None, srcSystem=sysid, srcComponent=1)
    hb = apm.MAVLink_heartbeat_message(
        apm.MAV_TYPE_FIXED_WING, apm.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3
    )
    out = []
    for i in range(n):
        if i == 0 or (heartbeat_every and i % heartbeat_every == 0):
            out.append(hb.pack(mav))
            mav.seq = (mav.seq + 1) % 256
        out.append(apm.MAVLink_attitude_message(i * 40, 0.1, 0.0, 0.0, 0, 0, 0).pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def _status_lines(mon) -> list[str]:
    return [ln for ln in mon.err_lines if ln.startswith("link: ")]


def _accounted(status: list[str]) -> int:
    """Messages received plus kernel drops, by the latest status line (0 before one)."""
    if not status:
        return 0
    received = int(re.search(r"; (\d+) messages", status[-1])[1])
    return received + int(re.search(r"(\d+) kernel drops", status[-1])[1])


def test_kernel_drops_while_stopped_are_counted_everywhere(tmp_path):
    """The monitor is stopped (SIGSTOP) while far more arrives than its buffer holds."""
    port = free_udp_port()
    cfg = tmp_path / "unbatched.toml"
    # each row as soon as it can be derived; a small socket buffer (what the OS grants for 64 KB
    # is the same for root and for users), so a few thousand frames overflow it
    cfg.write_text("[link]\nrcvbuf_bytes = 65536\n[align]\nlive_batch_s = 0.0\n")
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", tmp_path / "k.rrd",
                "--export", tmp_path / "k.parquet", "--config", cfg)  # fmt: skip
    mon.wait_for("listening on")
    frames = _attitude_frames(3000)
    # the second vehicle heartbeats before every two attitudes, as an autopilot repeats its
    # heartbeat: one sent while the buffer is still full may be dropped too
    marker = _attitude_frames(90, sysid=2, heartbeat_every=2)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sender.sendto(frames[0], ("127.0.0.1", port))
        os.kill(mon.proc.pid, signal.SIGSTOP)
        for buf in frames[1:]:
            sender.sendto(buf, ("127.0.0.1", port))
        os.kill(mon.proc.pid, signal.SIGCONT)
        mon.wait_for("receiving sys1_comp1")  # the receiver has emptied the socket once
        sent_marker = 0
        for _ in range(30):  # another vehicle's frames carry the drop count; its row says so
            for buf in marker[sent_marker : sent_marker + 3]:
                sender.sendto(buf, ("127.0.0.1", port))
            sent_marker += 3
            try:
                mon.wait_for("receiving sys2_comp1", timeout_s=3.0)
                break
            except AssertionError:
                continue
        else:
            pytest.fail("the second vehicle's rows never came")
        # a drop is told with the next datagram received (SO_RXQ_OVFL), and a status line comes
        # with a datagram once 5 s have passed: one more at a time until a status line accounts
        # for every datagram sent (the monitor has caught up)
        for _ in range(60):
            status = _status_lines(mon)
            seen = len(status)
            if status and _accounted(status) == len(frames) + sent_marker:
                break
            sender.sendto(marker[sent_marker], ("127.0.0.1", port))
            sent_marker += 1
            try:
                wait_until(lambda n=seen: len(_status_lines(mon)) > n, "a status line",
                           timeout_s=1.5)  # fmt: skip
            except AssertionError:
                continue
        else:
            pytest.fail(f"datagrams not all accounted for: {_status_lines(mon)[-1:]}")
    finally:
        sender.close()
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    summary = next(ln for ln in out.splitlines() if "kernel drops" in ln)
    received = int(summary.split(": ", 1)[1].split(" messages")[0])
    drops = int(summary.split(" kernel drops")[0].rsplit(", ", 1)[1])
    unread = (
        int(summary.split(" unread at close")[0].rsplit(", ", 1)[1]) if "unread" in summary else 0
    )
    sent = len(frames) + sent_marker
    assert drops > 0 and received + drops + unread == sent, summary
    meta = json.loads(pq.read_schema(tmp_path / "k.parquet").metadata[b"mavframes.link"])
    assert meta["losses"]["kernel_drops"] == drops
    # sequence numbers see only gaps followed by a frame of the same sender, modulo 256
    assert meta["losses"]["seq_lost"] <= drops
    rec = Recording(tmp_path / "k.rrd", footer=False)
    series = rec.column("/link/losses/kernel_drops", "Scalars:scalars")
    assert series.values().max() == drops


def test_info_counts_signed_and_unsigned_frames(tmp_path):
    import struct
    import time

    key = bytes(range(32))
    signed = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    signed.signing.secret_key = key
    signed.signing.sign_outgoing = True
    signed.signing.timestamp = 1
    plain = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    hb = apm.MAVLink_heartbeat_message(
        apm.MAV_TYPE_FIXED_WING, apm.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3
    )
    frames = [hb.pack(plain)]
    for i in range(30):
        mav = signed if i % 3 else plain  # 20 signed, 10 unsigned
        frames.append(apm.MAVLink_attitude_message(i * 40, 0.1, 0, 0, 0, 0, 0).pack(mav))
    t0_us = int(time.time() * 1e6)
    log = tmp_path / "signed.tlog"
    log.write_bytes(
        b"".join(struct.pack(">Q", t0_us + 40_000 * i) + f for i, f in enumerate(frames))
    )
    r = mavframes("info", log, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "31 intact records (20 signed, 11 unsigned)" in r.stdout, r.stdout


def test_a_flood_of_fake_vehicles_and_junk_stays_bounded(tmp_path):
    """Thousands of (sysid, compid) heartbeats and random datagrams over real loopback UDP from
    many source ports: at most --max-vehicles vehicles, every refusal and junk datagram counted,
    replies bounded, memory bounded."""
    import random

    import psutil

    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--rrd", tmp_path / "f.rrd",
                "--max-vehicles", "4", "--config", _unbatched(tmp_path))  # fmt: skip
    mon.wait_for("listening on")
    proc = psutil.Process(mon.proc.pid)
    rss0 = proc.memory_info().rss
    rng = random.Random(7)
    senders = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(40)]
    hb = apm.MAVLink_heartbeat_message(
        apm.MAV_TYPE_FIXED_WING, apm.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, 4, 3
    )
    keys = [(s, c) for s in range(1, 251) for c in (1, 2, 3, 4, 5, 6, 7, 8)][:2000]
    junk_n = 2000
    try:
        mavs = [apm.MAVLink(None, srcSystem=s, srcComponent=c) for s, c in keys]
        for i, mav in enumerate(mavs):  # the first 4 heard become the vehicles
            senders[i % len(senders)].sendto(hb.pack(mav), ("127.0.0.1", port))
            mav.seq = 1
            att = apm.MAVLink_attitude_message(i, 0.1, 0, 0, 0, 0, 0).pack(mav)
            if i >= 4:
                senders[i % len(senders)].sendto(att, ("127.0.0.1", port))
        for i in range(junk_n):  # random bytes without a frame start: one bad run each
            junk = bytes(b for b in rng.randbytes(rng.randint(1, 300)) if b not in (0xFD, 0xFE))
            senders[i % len(senders)].sendto(junk or b"\x00", ("127.0.0.1", port))
        # a vehicle's first attitude, last: its row says everything before it was read
        senders[0].sendto(
            apm.MAVLink_attitude_message(99999, 0.1, 0, 0, 0, 0, 0).pack(mavs[0]),
            ("127.0.0.1", port),
        )
        mon.wait_for("receiving sys1_comp1")
        rss1 = proc.memory_info().rss
        mon.signal(signal.SIGINT)
        out, err = mon.finish()
        replies = 0
        for s in senders:
            s.setblocking(False)
            try:
                while s.recv(65536):
                    replies += 1
            except BlockingIOError:
                pass
    finally:
        for s in senders:
            s.close()
    assert mon.returncode == 0, err
    head = next(ln for ln in out.splitlines() if "kernel drops" in ln)
    assert " 0 kernel drops, 0 queue overflow" in head, head
    assert f"{junk_n} bad frames" in head, head
    assert f"{len(keys) - 4} vehicles refused (--max-vehicles 4)" in head, head
    # the refused vehicles' heartbeats and attitudes are all counted as ignored
    assert f"{2 * (len(keys) - 4)} messages of no vehicle ignored" in head, head
    assert sum(ln.startswith("  sys") for ln in out.splitlines()) <= 4
    rec = Recording(tmp_path / "f.rrd", footer=False)
    vehicles = {p.split("/")[2] for p in rec.static if p.startswith("/world/sys")}
    assert len(vehicles) <= 4, vehicles
    # replies go to the 8 most recent senders at most: a heartbeat a second and the stream
    # requests (under 20 messages) of 4 autopilots, however many pretend to be one
    assert 0 < replies <= 8 * (5 + 4 * 20), replies
    assert rss1 - rss0 < 150e6, (rss0, rss1)


def _feed_one_vehicle(port: int, n: int) -> None:
    frames = _attitude_frames(n)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for buf in frames:
            s.sendto(buf, ("127.0.0.1", port))


def _unbatched(tmp_path):
    cfg = tmp_path / "unbatched.toml"
    cfg.write_text("[align]\nlive_batch_s = 0.0\n")
    return cfg


def test_an_export_that_cannot_be_written_fails_in_one_line_and_the_recording_stays(tmp_path):
    full = tmp_path / "full.parquet"
    full.symlink_to("/dev/full")  # every write: ENOSPC
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", tmp_path / "r.rrd",
                "--export", full, "--config", _unbatched(tmp_path))  # fmt: skip
    mon.wait_for("listening on")
    _feed_one_vehicle(port, 50)
    mon.wait_for("receiving sys1_comp1")
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 2, err
    lines = [ln for ln in err.splitlines() if "mavframes:" in ln]
    assert len(lines) == 1 and "No space left on device" in lines[0], err
    assert "Traceback" not in err
    n = int(out.split(" attitude samples")[0].rsplit(",", 1)[1])
    rec = Recording(tmp_path / "r.rrd", footer=False)  # complete (a live .rrd has no footer)
    assert len(rec.column("/world/sys1_comp1/vehicle/v1/v2/body", "Transform3D:quaternion")) == n
    assert os.path.realpath(full) == "/dev/full"  # the device is written to, never replaced
    assert not list(tmp_path.glob(".full.parquet.*"))


def test_an_existing_export_is_replaced_only_when_the_new_one_is_complete(tmp_path):
    target = tmp_path / "x.parquet"
    target.write_bytes(b"the last flight's table")
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", tmp_path / "r.rrd",
                "--export", target, "--overwrite", "--config", _unbatched(tmp_path))  # fmt: skip
    mon.wait_for("listening on")
    assert target.read_bytes() == b"the last flight's table"  # untouched while the run lasts
    _feed_one_vehicle(port, 30)
    mon.wait_for("receiving sys1_comp1")
    assert target.read_bytes() == b"the last flight's table"
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    assert "(replaced the existing file)" in out
    n = int(out.split(" attitude samples")[0].rsplit(",", 1)[1])
    assert pq.read_table(target).num_rows == n >= 1


def test_sigkill_leaves_a_recording_rerun_can_open(tmp_path):
    import threading

    from support.proc import wait_until
    from support.rrd import rows_saved

    port = free_udp_port()
    rrd = tmp_path / "k.rrd"
    mon = start("live", f"udpin:127.0.0.1:{port}", "--passive", "--rrd", rrd,
                "--config", _unbatched(tmp_path))  # fmt: skip
    mon.wait_for("listening on")
    stop = threading.Event()
    frames = _attitude_frames(100000)

    def feed():  # a steady stream, as from an autopilot (the logger paces rows behind it)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for buf in frames:
                if stop.wait(0.01):
                    return
                s.sendto(buf, ("127.0.0.1", port))

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    body = "/world/sys1_comp1/vehicle/v1/v2/body"
    try:
        wait_until(lambda: rows_saved(rrd, body) >= 10, "rows in the file")
        mon.proc.kill()
        mon.finish()
    finally:
        stop.set()
        feeder.join()
    rec = Recording(rrd, footer=False)  # read back with rerun-sdk: no footer, every chunk
    assert len(rec.column(body, "Transform3D:quaternion")) >= 10
