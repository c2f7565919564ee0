"""Every loss is counted, over real UDP/TCP sockets on 127.0.0.1: kernel drops (SO_RXQ_OVFL),
receiver queue overflow, bad CRC, datagrams cut short, MAVLink sequence gaps per sender; and
links that cannot work fail at once with one line (host, address, port in use, device)."""

from __future__ import annotations

import socket
import threading

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.link.connection import parse_connection
from mavframes.ingest.link.link import Link, LinkConfig, LinkOpenError
from mavframes.ingest.link.transport import open_transport

from support.peers import LOCALHOST, UdpEndpoint, pump, wait_for
from support.ports import free_udp_port


def _frames(n: int, sysid: int = 1, seq0: int = 0, skip: frozenset[int] = frozenset()):
    """``n`` ATTITUDE frames of one sender with sequence numbers seq0.., minus ``skip``."""
    mav = apm.MAVLink(None, srcSystem=sysid, srcComponent=1)
    mav.seq = seq0
    out = []
    for i in range(n):
        buf = apm.MAVLink_attitude_message(1000 + i, 0.1, 0.0, 0.0, 0, 0, 0).pack(mav)
        mav.seq = (mav.seq + 1) % 256
        if i not in skip:
            out.append(buf)
    return out


def test_each_datagram_is_parsed_on_its_own():
    """A short datagram (half a frame) must not swallow the next datagram's frame."""
    port = free_udp_port()
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    good = _frames(40)
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True)) as link:
        for i, buf in enumerate(good):
            endpoint.send(buf)
            if i % 4 == 3:
                endpoint.send(buf[: len(buf) // 2])  # cut short
                endpoint.send(b"\xfd\x1c")  # a header start only
        got = pump(link, lambda: link.stats.datagrams == 60, "the 60 datagrams")
    endpoint.close()
    assert [y.msg.time_boot_ms for y in got] == [1000 + i for i in range(40)]
    assert link.stats.truncated == 20 and link.stats.bad_frames == 20
    assert link.stats.datagrams == 60
    assert link.stats.seq_lost == 0


def test_sequence_gaps_are_counted_per_sender():
    port = free_udp_port()
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    a = _frames(50, sysid=1, skip=frozenset({5, 6, 7, 30}))  # 4 missing
    b = _frames(300, sysid=2, seq0=200, skip=frozenset({100}))  # 1 missing, across the wrap
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True)) as link:
        for buf in a + b:
            endpoint.send(buf)
        got = pump(link, lambda: link.stats.datagrams == len(a + b), "every datagram")
    endpoint.close()
    assert len(got) == 46 + 299
    assert link.seq_lost_by_sender == {(1, 1): 4, (2, 1): 1}
    assert link.stats.seq_lost == 5


def test_bad_crc_is_counted_as_such():
    port = free_udp_port()
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    frames = _frames(10)
    bad = bytearray(frames[3])
    bad[12] ^= 0x55  # a payload byte
    frames[3] = bytes(bad)
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True)) as link:
        for buf in frames:
            endpoint.send(buf)
        got = pump(link, lambda: link.stats.datagrams == 10, "the 10 datagrams")
    endpoint.close()
    assert len(got) == 9
    assert link.stats.bad_crc == 1 and link.stats.bad_frames == 1
    assert link.stats.seq_lost == 1  # the broken frame is missing from the sequence too


def test_kernel_drops_are_read_from_the_socket():
    """Datagrams sent into a full receive buffer are dropped by the kernel and counted."""
    spec = parse_connection(f"udpin:{LOCALHOST}:{free_udp_port()}")
    transport = open_transport(spec, 255, 190, rcvbuf_bytes=4096)
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    n = 2000
    try:
        for buf in _frames(n):
            sender.sendto(buf, (LOCALHOST, spec.port))
        got: list = []
        transport.drain(got)
        assert 0 < len(got) < n
        # the count arrives with the next datagram the buffer accepts
        sender.sendto(_frames(1)[0], (LOCALHOST, spec.port))
        transport.drain(got)
    finally:
        sender.close()
        transport.close()
    assert transport.kernel_drops == n + 1 - len(got)


def test_queue_overflow_is_counted():
    port = free_udp_port()
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    cfg = LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True, queue_capacity=50)
    frames = _frames(121)
    with Link(cfg) as link:
        for buf in frames[:120]:
            endpoint.send(buf)
        receiver = link._receiver
        wait_for(lambda: receiver.overflow == 70, "the receiver to fill its queue")
        got = pump(link, lambda: link.stats.datagrams == 50, "the 50 queued")
        endpoint.send(frames[120])  # the next frame shows the gap in the sequence
        more = pump(link, lambda: link.stats.datagrams == 51, "the next one")
        stats = link.refresh_stats()
    endpoint.close()
    assert len(got) == 50 and len(more) == 1
    assert stats.queue_overflow == 70
    assert stats.queue_peak == 50
    assert stats.seq_lost == 70  # the same frames, seen from the sequence numbers


def test_receive_buffer_granted_is_reported():
    port = free_udp_port()
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True)) as link:
        granted = link.stats.rcvbuf_bytes
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            default = s.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    assert granted > default
    assert granted >= 1024 * 1024  # a few MB asked for; Linux grants at least rmem_max


# -- links that cannot work ------------------------------------------------------------------


def _strict_open(connection: str) -> str:
    link = Link(LinkConfig(connection))
    try:
        with pytest.raises(LinkOpenError) as e:
            link.open(strict=True)
    finally:
        link.close()
    assert e.value.permanent
    assert "\n" not in str(e.value)
    return str(e.value)


def test_udpin_port_in_use_is_refused_even_with_reuseaddr():
    other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    other.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # another ground station
    other.bind((LOCALHOST, 0))
    port = other.getsockname()[1]
    try:
        assert "in use" in _strict_open(f"udpin:{LOCALHOST}:{port}")
    finally:
        other.close()


def test_udpin_holds_its_port_exclusively():
    port = free_udp_port()
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True)) as link:
        assert link.open(strict=True)
        thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        thief.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        with pytest.raises(OSError):
            thief.bind((LOCALHOST, port))
        thief.close()


def test_host_that_does_not_resolve():
    msg = _strict_open("udpout:no-such-host.invalid:14550")
    assert "does not resolve" in msg and "no-such-host.invalid" in msg
    assert "does not resolve" in _strict_open("tcp:no-such-host.invalid:5760")


def test_udpin_address_not_of_this_machine():
    assert "not an address of this machine" in _strict_open(f"udpin:192.0.2.1:{free_udp_port()}")


def test_serial_device_that_does_not_exist(tmp_path):
    assert "does not exist" in _strict_open(str(tmp_path / "ttyUSB9"))


def test_tcp_connect_times_out_and_close_interrupts_it():
    """A server whose accept queue is full never answers a SYN: the connect hangs."""
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.bind((LOCALHOST, 0))
    server.listen(0)
    port = server.getsockname()[1]
    fillers = []
    for _ in range(4):  # fill the accept queue (Linux admits backlog + 1)
        c = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        c.setblocking(False)
        c.connect_ex((LOCALHOST, port))
        fillers.append(c)
    cfg = LinkConfig(
        f"tcp:{LOCALHOST}:{port}", connect_timeout_s=0.3, reconnect_initial_s=0.05,
        reconnect_max_s=0.1,
    )  # fmt: skip
    link = Link(cfg)
    link.open()
    wait_for(lambda: bool(link.gaps) or _consume(link), "a failed connect")
    try:
        assert link.gaps[0].kind == "disconnect"
        assert "no answer in 0.3 s" in link.gaps[0].reason
        # close() from another thread ends the loop while a connect is under way
        done = threading.Event()

        def consume():
            list(link.messages())
            done.set()

        cfg2 = LinkConfig(f"tcp:{LOCALHOST}:{port}", connect_timeout_s=60.0)
        link2 = Link(cfg2)
        link2.open()
        t2 = threading.Thread(target=lambda: (list(link2.messages()), done.set()), daemon=True)
        t2.start()
        link2.close()
        assert done.wait(30.0), "close did not interrupt a 60 s connect"
    finally:
        link.close()
        for c in fillers:
            c.close()
        server.close()


def _consume(link: Link) -> bool:
    for _ in link.messages(duration_s=0.05):
        pass
    return bool(link.gaps)
