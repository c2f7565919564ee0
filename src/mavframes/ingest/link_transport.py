"""Byte transports of a live link, opened with pymavlink's ``mavutil``.

The network kinds are opened by ``mavutil.mavlink_connection`` with a prefix
:func:`~mavframes.ingest.link_connection.parse_connection` has already checked; a serial device is
opened by ``mavutil.mavserial`` directly (``mavlink_connection`` would turn a device path holding a
``:`` into UDP). No dialect is passed: ``mavlink_connection(dialect=...)`` rebinds pymavlink's
process-wide dialect, and the link parses with its own parser anyway.

Reading and writing go to the socket or serial port underneath, not to ``mavfile.recv``/``write``:
those print to stdout, retry on their own, and hide a TCP end of stream (an empty read) among
"no data yet". Here every failure raises :class:`LinkDown` with a one-line reason, and the link
decides what to do. All sockets and ports are non-blocking; :meth:`Transport.fileno` is what the
link waits on with ``select``.
"""

from __future__ import annotations

import errno
import socket
from typing import Any

from mavframes.ingest.link_connection import ConnectionSpec

#: Largest read per call [bytes] (a UDP datagram is read whole).
READ_SIZE = 65536
#: Longest a serial write may block [s] before its bytes are dropped (a stalled radio).
SERIAL_WRITE_TIMEOUT_S = 0.1

_WOULD_BLOCK = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR)


class LinkDown(Exception):
    """The transport failed or its peer went away; the message is the one-line reason."""


class Transport:
    """One open transport.

    ``attached`` is True when there is someone to send to: always for ``tcp``, serial and
    ``udpout``; for ``udpin`` once a datagram has arrived (replies go to its sender); for
    ``tcpin`` while a client is connected.
    """

    attached: bool = True

    def __init__(self, spec: ConnectionSpec, conn: Any) -> None:
        self.spec = spec
        self.conn = conn

    def fileno(self) -> int:
        """The descriptor to wait on for reading."""
        return int(self.conn.port.fileno())

    def read(self) -> bytes:
        """Whatever bytes are waiting (possibly none); :class:`LinkDown` on failure."""
        raise NotImplementedError

    def write(self, buf: bytes) -> None:
        """Send ``buf``; bytes that cannot go now are dropped; :class:`LinkDown` on failure."""
        raise NotImplementedError

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass


class _Udp(Transport):
    @property
    def attached(self) -> bool:  # type: ignore[override]
        return not self.conn.udp_server or bool(self.conn.clients)

    def read(self) -> bytes:
        # mavudp.recv reads one datagram, remembers its sender (udpin replies go to every sender
        # heard from), and returns "" for "nothing waiting" and for ECONNREFUSED (an ICMP
        # "port unreachable" answering an earlier udpout send).
        try:
            data = self.conn.recv()
        except OSError as e:
            raise LinkDown(f"UDP receive failed: {e}") from e
        return bytes(data) if data else b""

    def write(self, buf: bytes) -> None:
        self.conn.write(buf)  # mavudp swallows send errors: a UDP send failure is not a drop


class _Tcp(Transport):
    def read(self) -> bytes:
        try:
            data = self.conn.port.recv(READ_SIZE)
        except OSError as e:
            if e.errno in _WOULD_BLOCK:
                return b""
            raise LinkDown(f"TCP receive failed: {e}") from e
        if not data:
            raise LinkDown("TCP connection closed by the peer")
        return data

    def write(self, buf: bytes) -> None:
        try:
            self.conn.port.send(buf)
        except OSError as e:
            if e.errno in _WOULD_BLOCK:
                return
            raise LinkDown(f"TCP send failed: {e}") from e


class _TcpIn(Transport):
    """A listening socket that serves one client at a time (``conn.port`` while attached)."""

    attached = False

    def fileno(self) -> int:
        sock = self.conn.port if self.conn.port is not None else self.conn.listen
        return int(sock.fileno())

    def read(self) -> bytes:
        if self.conn.port is None:
            try:
                sock, _addr = self.conn.listen.accept()
            except OSError as e:
                if e.errno in _WOULD_BLOCK or e.errno == errno.ECONNABORTED:
                    return b""
                raise LinkDown(f"TCP accept failed: {e}") from e
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.conn.port = sock
            self.conn.fd = sock.fileno()
            self.attached = True
            return b""
        try:
            data = self.conn.port.recv(READ_SIZE)
        except OSError as e:
            if e.errno in _WOULD_BLOCK:
                return b""
            self.detach()
            return b""
        if not data:
            self.detach()
        return data

    def detach(self) -> None:
        """Drop the client and listen for the next one."""
        if self.conn.port is not None:
            try:
                self.conn.port.close()
            except OSError:
                pass
        self.conn.port = None
        self.conn.fd = self.conn.listen.fileno()
        self.attached = False

    def write(self, buf: bytes) -> None:
        if self.conn.port is None:
            return
        try:
            self.conn.port.send(buf)
        except OSError as e:
            if e.errno not in _WOULD_BLOCK:
                self.detach()


class _Serial(Transport):
    def read(self) -> bytes:
        try:
            return bytes(self.conn.port.read(READ_SIZE))
        except OSError as e:  # serial.SerialException is an OSError
            raise LinkDown(f"serial read failed: {e}") from e

    def write(self, buf: bytes) -> None:
        import serial

        try:
            self.conn.port.write(buf)
        except serial.SerialTimeoutException:
            return  # the port is stalled (flow control): drop these bytes, keep the link
        except OSError as e:
            raise LinkDown(f"serial write failed: {e}") from e


def open_transport(spec: ConnectionSpec, source_system: int, source_component: int) -> Transport:
    """Open ``spec``; raises ``OSError`` (socket or serial errors) when it cannot be opened now."""
    from pymavlink import mavutil

    ids = {"source_system": source_system, "source_component": source_component}
    if spec.kind == "serial":
        conn = mavutil.mavserial(spec.device, baud=spec.baud, autoreconnect=False, **ids)
        conn.port.write_timeout = SERIAL_WRITE_TIMEOUT_S
        return _Serial(spec, conn)
    # retries=0: a single connection attempt (the link does its own back-off).
    conn = mavutil.mavlink_connection(spec.mavutil_device, retries=0, autoreconnect=False, **ids)
    if spec.kind == "tcp":
        return _Tcp(spec, conn)
    if spec.kind == "tcpin":
        return _TcpIn(spec, conn)
    return _Udp(spec, conn)
