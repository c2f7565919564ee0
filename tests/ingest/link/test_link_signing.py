"""MAVLink 2 signing over real UDP on 127.0.0.1: pymavlink signs on the autopilot's side, the
link verifies signatures and timestamps, signs what it sends, and counts what it drops."""

from __future__ import annotations

import hashlib
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.link.link import Link, LinkConfig
from mavframes.ingest.link.signing import SigningKeyError, signing_key, timestamp_now

from support.peers import LOCALHOST, UdpEndpoint, pump
from support.ports import free_udp_port

KEY = hashlib.sha256(b"correct horse").digest()
OTHER = hashlib.sha256(b"battery staple").digest()


def _signer(key: bytes | None, sysid: int = 1, timestamp: int | None = None):
    mav = apm.MAVLink(None, srcSystem=sysid, srcComponent=1)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = 1
        mav.signing.timestamp = timestamp_now() if timestamp is None else timestamp
    return mav


def _attitudes(mav, n: int, t0_ms: int = 0) -> list[bytes]:
    out = []
    for i in range(n):
        out.append(apm.MAVLink_attitude_message(t0_ms + i, 0.1, 0, 0, 0, 0, 0).pack(mav))
        mav.seq = (mav.seq + 1) % 256
    return out


def _run(cfg_kwargs: dict, datagrams: list[bytes]):
    """What a passive link yields of ``datagrams``, once it has read every one."""
    port = free_udp_port()
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True, **cfg_kwargs)) as link:
        for d in datagrams:
            endpoint.send(d)
        got = pump(link, lambda: link.stats.datagrams == len(datagrams), "every datagram")
        stats = link.refresh_stats()
    endpoint.close()
    return [y.msg.time_boot_ms for y in got], stats


def test_the_key_forms():
    assert signing_key("correct horse") == KEY  # MAVProxy: sha256(passphrase)
    assert signing_key(KEY.hex()) == KEY
    assert signing_key(KEY.hex().upper()) == KEY


def test_a_key_file(tmp_path):
    f = tmp_path / "plane.key"
    f.write_text("correct horse\n")
    assert signing_key(f"@{f}") == KEY
    with pytest.raises(SigningKeyError, match="cannot read"):
        signing_key(f"@{tmp_path / 'none.key'}")
    (tmp_path / "empty.key").write_text("")
    with pytest.raises(SigningKeyError, match="empty"):
        signing_key(f"@{tmp_path / 'empty.key'}")


def test_signed_frames_with_the_key_are_accepted_and_counted():
    got, s = _run({"signing_key": KEY}, _attitudes(_signer(KEY), 20))
    assert got == list(range(20))
    assert s.signed_frames == 20 and s.bad_signature == 0


def test_frames_signed_with_another_key_are_dropped_and_counted():
    good = _attitudes(_signer(KEY), 5, t0_ms=100)
    forged = _attitudes(_signer(OTHER), 10)
    got, s = _run({"signing_key": KEY}, forged + good)
    assert got == [100, 101, 102, 103, 104]
    assert s.bad_signature == 10 and s.signed_frames == 5


def test_a_replayed_frame_is_dropped():
    frames = _attitudes(_signer(KEY), 5)
    got, s = _run({"signing_key": KEY}, frames + frames[1:3])
    assert got == [0, 1, 2, 3, 4]
    assert s.bad_signature == 2  # their timestamps are not newer than the stream's


def test_a_forged_frame_from_the_future_does_not_lock_the_stream_out():
    future = _signer(OTHER, timestamp=timestamp_now() + 10**9)  # wrong key, far ahead
    got, s = _run({"signing_key": KEY}, _attitudes(future, 1) + _attitudes(_signer(KEY), 3))
    assert got == [0, 1, 2]
    assert s.bad_signature == 1


def test_unsigned_frames_are_accepted_unless_signing_is_required():
    unsigned = _attitudes(_signer(None), 6)
    got, s = _run({"signing_key": KEY}, unsigned)
    assert got == list(range(6)) and s.unsigned_frames == 6 and s.unsigned_rejected == 0
    got, s = _run({"signing_key": KEY, "require_signing": True}, unsigned)
    assert got == [] and s.unsigned_rejected == 6 and s.bad_signature == 0


def test_without_a_key_signed_frames_are_taken_as_they_are():
    got, s = _run({}, _attitudes(_signer(OTHER), 4))
    assert got == [0, 1, 2, 3] and s.signed_frames == 4


def test_what_the_link_sends_is_signed_with_the_key():
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind((LOCALHOST, 0))
    peer.settimeout(10.0)
    cfg = LinkConfig(f"udpout:{LOCALHOST}:{peer.getsockname()[1]}", signing_key=KEY)
    with Link(cfg) as link:
        pump(link, lambda: link.stats.heartbeats_sent >= 1, "the first heartbeat")
        data, _ = peer.recvfrom(65536)
    peer.close()
    checker = _signer(KEY)
    checker.signing.timestamp = 0
    checker.signing.allow_unsigned_callback = lambda mav, msg_id: False
    (msg,) = checker.parse_buffer(data)
    assert msg.get_type() == "HEARTBEAT" and msg._signed  # verified with the key
    wrong = _signer(OTHER)
    wrong.robust_parsing = True
    wrong.signing.timestamp = 0
    wrong.signing.allow_unsigned_callback = lambda mav, msg_id: False
    assert wrong.parse_buffer(data)[0].get_type() == "BAD_DATA"
