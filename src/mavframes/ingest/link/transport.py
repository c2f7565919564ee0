"""Byte transports of a live link: UDP, TCP and serial, read by the receiver thread.

The network kinds are plain non-blocking sockets opened here (pymavlink's ``mavudp``/``mavtcp``
read one datagram per call, bind ``udpin`` with ``SO_REUSEADDR`` and connect TCP without a
timeout); a serial device is opened by ``mavutil.mavserial`` (pyserial underneath).

* **UDP** asks the kernel for a receive buffer of :data:`RCVBUF_BYTES` (``SO_RCVBUFFORCE`` when
  allowed, else ``SO_RCVBUF``, which the kernel caps at ``net.core.rmem_max``) and reports what
  it granted (:attr:`Transport.rcvbuf_bytes`); on Linux it turns on ``SO_RXQ_OVFL``, so every
  datagram carries the count of datagrams the kernel dropped on this socket because its buffer
  was full (:attr:`Transport.kernel_drops`). :meth:`Transport.drain` reads every datagram waiting
  (``recvmsg`` until ``EAGAIN``), each kept apart with its own receive time. ``udpin`` binds
  without ``SO_REUSEADDR``: a port another program holds is refused ("in use") instead of shared,
  so another ground station's traffic is never taken from it. Replies of a ``udpin`` link go to
  the senders heard from in the last :data:`CLIENT_TTL_S`, at most :data:`MAX_CLIENTS` of them.
* **Host names** are looked up on a helper thread with a timeout of :data:`RESOLVE_TIMEOUT_S`
  (:func:`_resolve`): a slow name service never holds up Ctrl-C or SIGTERM.
* **TCP** connects from the receiver thread (:meth:`Transport.connect`) with a timeout of
  :data:`TCP_CONNECT_TIMEOUT_S`, waiting in ``select`` on the socket and the receiver's stop pipe,
  so nothing (signals included) waits on it.
* Every failure raises :class:`LinkDown` (the transport failed or its peer went away) or
  :class:`LinkOpenError` (it cannot be opened: :attr:`LinkOpenError.permanent` when trying again
  cannot help - a host that does not resolve, an address that is not this machine's, a port in
  use, a device that does not exist), each with a one-line reason.
"""

from __future__ import annotations

import errno
import os
import select
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from mavframes.errors import UserError
from mavframes.ingest.link.connection import ConnectionSpec

#: Largest read per call [bytes] (a UDP datagram is read whole).
READ_SIZE = 65536
#: Longest a serial write may block [s] before its bytes are dropped (a stalled radio).
SERIAL_WRITE_TIMEOUT_S = 0.1
#: UDP receive buffer asked for [bytes] (the kernel may grant less; see ``rcvbuf_bytes``).
RCVBUF_BYTES = 8 * 1024 * 1024
#: How long a ``udpin`` sender stays a destination of replies after its last datagram [s], and
#: the most senders replied to at once (the most recent).
CLIENT_TTL_S = 10.0
MAX_CLIENTS = 8
#: Senders remembered at most (older ones are forgotten first).
MAX_TRACKED_CLIENTS = 256
#: TCP connect timeout [s].
TCP_CONNECT_TIMEOUT_S = 5.0
#: Longest a host name lookup is waited for [s] (on a helper thread: signals are not held up).
RESOLVE_TIMEOUT_S = 10.0
#: How often a lookup being waited for checks whether the link was closed meanwhile [s].
RESOLVE_POLL_S = 0.1
#: Reads of a stream per wake-up at most (the rest waits for the next wake-up).
STREAM_READS_PER_WAKE = 64

#: Linux's SO_RXQ_OVFL option (not exported by every Python build).
SO_RXQ_OVFL = getattr(socket, "SO_RXQ_OVFL", 40 if sys.platform.startswith("linux") else None)
SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33 if sys.platform.startswith("linux") else None)

_WOULD_BLOCK = (errno.EAGAIN, errno.EWOULDBLOCK, errno.EINTR)
_CMSG_SPACE = socket.CMSG_SPACE(4) if hasattr(socket, "CMSG_SPACE") else 0


class LinkDown(Exception):
    """The transport failed or its peer went away; the message is the one-line reason."""


class LinkOpenError(UserError, OSError):
    """The transport cannot be opened; ``permanent`` when trying again cannot help."""

    def __init__(self, reason: str, permanent: bool) -> None:
        super().__init__(reason)
        self.reason = reason
        self.permanent = permanent

    def __str__(self) -> str:
        return self.reason


class Transport:
    """One open transport.

    ``attached`` is True when there is someone to send to: always for serial and ``udpout``; for
    ``tcp`` once connected; for ``udpin`` once a datagram has arrived; for ``tcpin`` while a
    client is connected. ``rcvbuf_bytes`` is the receive buffer the kernel granted (UDP);
    ``kernel_drops`` the datagrams the kernel dropped on a full buffer (Linux, UDP).
    """

    attached: bool = True
    #: True when :meth:`connect` does the opening (TCP): attached once it returns.
    connects_later: bool = False
    rcvbuf_bytes: int = 0
    kernel_drops: int = 0

    def __init__(self, spec: ConnectionSpec) -> None:
        self.spec = spec

    def fileno(self) -> int:
        """The descriptor to wait on for reading."""
        raise NotImplementedError

    def connect(self, stop_fd: int) -> None:
        """Finish opening (the receiver thread calls it first); :class:`LinkOpenError`."""

    def drain(self, out: list[tuple[float, bytes]]) -> None:
        """Append ``(t_recv_unix_s, bytes)`` for what is waiting; :class:`LinkDown` on failure."""
        raise NotImplementedError

    def write(self, buf: bytes) -> None:
        """Send ``buf``; bytes that cannot go now are dropped; :class:`LinkDown` on failure."""
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError


def _resolve(
    spec: ConnectionSpec,
    kind: int,
    timeout_s: float = RESOLVE_TIMEOUT_S,
    cancelled: Callable[[], bool] | None = None,
) -> tuple[str, int]:
    """The IPv4 address and port of ``spec``'s host.

    A numeric address is read at once. A name is looked up on a helper thread (the C library's
    lookup cannot be interrupted, and would hold Ctrl-C and SIGTERM for as long as the name
    service takes to answer), waited for at most ``timeout_s``; the wait itself can be
    interrupted, and ends (a failure to open, not permanent) within :data:`RESOLVE_POLL_S` of
    ``cancelled()`` becoming true. A name that does not resolve, or no answer in time, is a
    permanent :class:`LinkOpenError` (one line).
    """
    args = (spec.host, spec.port, socket.AF_INET, kind)
    try:
        infos = socket.getaddrinfo(*args, flags=socket.AI_NUMERICHOST)
    except socket.gaierror:
        infos = None
    if infos is None:
        found: dict[str, object] = {}
        done = threading.Event()

        def lookup() -> None:
            try:
                found["infos"] = socket.getaddrinfo(*args)
            except Exception as e:  # gaierror, or a name the codec refuses (UnicodeError)
                found["error"] = e
            finally:
                done.set()

        threading.Thread(target=lookup, name=f"resolve {spec.host}", daemon=True).start()
        deadline = time.monotonic() + timeout_s
        while not done.wait(min(RESOLVE_POLL_S, max(deadline - time.monotonic(), 0.0))):
            if cancelled is not None and cancelled():
                raise LinkOpenError(f"looking up the host of {spec} was stopped", False)
            if time.monotonic() < deadline:
                continue
            raise LinkOpenError(
                f"host {spec.host!r} of {spec}: no answer from the name service in"
                f" {timeout_s:g} s", permanent=True,
            )  # fmt: skip
        if "error" in found:
            e = found["error"]
            why = getattr(e, "strerror", None) or e
            raise LinkOpenError(
                f"host {spec.host!r} of {spec} does not resolve ({why})", permanent=True
            )
        infos = found["infos"]
    addr = infos[0][4]  # type: ignore[index]
    return str(addr[0]), int(addr[1])


def _bind_error(spec: ConnectionSpec, proto: str, e: OSError) -> LinkOpenError:
    if e.errno == errno.EADDRINUSE:
        return LinkOpenError(
            f"{proto} port {spec.port} on {spec.host} is in use by another program", True
        )
    if e.errno == errno.EADDRNOTAVAIL:
        return LinkOpenError(f"{spec.host} is not an address of this machine ({spec})", True)
    if e.errno == errno.EACCES:
        return LinkOpenError(f"no permission to listen on {proto} port {spec.port}", True)
    return LinkOpenError(f"cannot open {spec}: {e.strerror or e}", False)


class _Udp(Transport):
    def __init__(
        self, spec: ConnectionSpec, addr: tuple[str, int], rcvbuf_bytes: int = RCVBUF_BYTES,
        client_ttl_s: float = CLIENT_TTL_S, bound: socket.socket | None = None,
    ) -> None:  # fmt: skip
        super().__init__(spec)
        self.client_ttl_s = client_ttl_s
        sock = bound if bound is not None else socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setblocking(False)
            self.rcvbuf_bytes = _grow_rcvbuf(sock, rcvbuf_bytes)
            self._ovfl = False
            if SO_RXQ_OVFL is not None:
                try:
                    sock.setsockopt(socket.SOL_SOCKET, SO_RXQ_OVFL, 1)
                    self._ovfl = True
                except OSError:
                    pass
            self.server = spec.kind == "udpin"
            self._dest: tuple[str, int] | None = None if self.server else addr
            if self.server and bound is None:
                try:
                    sock.bind(addr)  # no SO_REUSEADDR: a port in use is refused, not shared
                except OSError as e:
                    raise _bind_error(spec, "UDP", e) from None
        except BaseException:
            sock.close()
            raise
        self.sock = sock
        self.clients: dict[tuple[str, int], float] = {}  # sender -> monotonic time last heard
        self.attached = not self.server
        self.datagrams = 0

    def fileno(self) -> int:
        return self.sock.fileno()

    def drain(self, out: list[tuple[float, bytes]]) -> None:
        recvmsg, ovfl, clients = self.sock.recvmsg, self._ovfl, self.clients
        n0 = len(out)
        while True:
            try:
                data, anc, _flags, addr = recvmsg(READ_SIZE, _CMSG_SPACE if ovfl else 0)
            except OSError as e:
                if e.errno in _WOULD_BLOCK or e.errno == errno.ECONNREFUSED:
                    break  # ECONNREFUSED: an ICMP "port unreachable" answering a udpout send
                raise LinkDown(f"UDP receive failed: {e}") from e
            out.append((time.time(), data))
            for level, kind, value in anc:
                if level == socket.SOL_SOCKET and kind == SO_RXQ_OVFL and len(value) >= 4:
                    self.kernel_drops = struct.unpack("=I", value[:4])[0]
            if self.server:
                clients[addr] = time.monotonic()
        got = len(out) - n0
        if got and self.server:
            self.attached = True
            if len(clients) > MAX_TRACKED_CLIENTS:
                keep = sorted(clients.items(), key=lambda kv: kv[1])[-MAX_CLIENTS:]
                clients.clear()
                clients.update(keep)
        self.datagrams += got

    def destinations(self) -> list[tuple[str, int]]:
        """Where replies go: ``udpout``'s host, or the senders heard from lately (newest first)."""
        if not self.server:
            return [self._dest] if self._dest else []
        horizon = time.monotonic() - self.client_ttl_s
        live = sorted(((t, a) for a, t in list(self.clients.items()) if t >= horizon), reverse=True)
        return [a for _t, a in live[:MAX_CLIENTS]]

    def write(self, buf: bytes) -> None:
        for dest in self.destinations():
            try:
                self.sock.sendto(buf, dest)
            except OSError:
                pass  # a UDP send failure (no route, ICMP refusal) is not a drop

    def close(self) -> None:
        self.sock.close()


def _grow_rcvbuf(sock: socket.socket, want: int) -> int:
    """Ask for a receive buffer of ``want`` bytes; returns what the kernel granted."""
    for opt in (SO_RCVBUFFORCE, socket.SO_RCVBUF):
        if opt is None:
            continue
        try:
            sock.setsockopt(socket.SOL_SOCKET, opt, want)
        except OSError:
            continue
        break
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


def _recv_stream(sock: socket.socket, out: list[tuple[float, bytes]], what: str) -> bool:
    """Read what a stream socket holds; False at the end of the stream."""
    for _ in range(STREAM_READS_PER_WAKE):
        try:
            data = sock.recv(READ_SIZE)
        except OSError as e:
            if e.errno in _WOULD_BLOCK:
                return True
            raise LinkDown(f"{what} receive failed: {e}") from e
        if not data:
            return False
        out.append((time.time(), data))
        if len(data) < READ_SIZE:
            return True
    return True


class _Tcp(Transport):
    attached = False
    connects_later = True

    def __init__(
        self, spec: ConnectionSpec, addr: tuple[str, int], timeout_s: float = TCP_CONNECT_TIMEOUT_S
    ) -> None:
        super().__init__(spec)
        self.addr = addr
        self.timeout_s = timeout_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.sock.setblocking(False)

    def fileno(self) -> int:
        return self.sock.fileno()

    def connect(self, stop_fd: int) -> None:
        err = self.sock.connect_ex(self.addr)
        if err not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK):
            raise LinkOpenError(f"cannot connect to {self.spec}: {os.strerror(err)}", False)
        if err:
            ready, writable, _ = select.select([stop_fd], [self.sock], [], self.timeout_s)
            if stop_fd in ready:
                raise LinkOpenError(f"connecting to {self.spec} was stopped", False)
            if not writable:
                raise LinkOpenError(
                    f"cannot connect to {self.spec}: no answer in {self.timeout_s:g} s", False
                )
            err = self.sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
            if err:
                raise LinkOpenError(f"cannot connect to {self.spec}: {os.strerror(err)}", False)
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.attached = True

    def drain(self, out: list[tuple[float, bytes]]) -> None:
        if not _recv_stream(self.sock, out, "TCP"):
            raise LinkDown("TCP connection closed by the peer")

    def write(self, buf: bytes) -> None:
        if not self.attached:
            return
        try:
            self.sock.send(buf)
        except OSError as e:
            if e.errno in _WOULD_BLOCK:
                return
            raise LinkDown(f"TCP send failed: {e}") from e

    def close(self) -> None:
        self.sock.close()


class _TcpIn(Transport):
    """A listening socket that serves one client at a time (``client`` while attached)."""

    attached = False

    def __init__(self, spec: ConnectionSpec, addr: tuple[str, int]) -> None:
        super().__init__(spec)
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            # SO_REUSEADDR on a TCP listener only allows rebinding over TIME_WAIT connections;
            # it never lets two programs listen on one port.
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind(addr)
            except OSError as e:
                raise _bind_error(spec, "TCP", e) from None
            sock.listen(1)
            sock.setblocking(False)
        except BaseException:
            sock.close()
            raise
        self.listen = sock
        self.client: socket.socket | None = None

    def fileno(self) -> int:
        sock = self.client if self.client is not None else self.listen
        return sock.fileno()

    def drain(self, out: list[tuple[float, bytes]]) -> None:
        if self.client is None:
            try:
                sock, _addr = self.listen.accept()
            except OSError as e:
                if e.errno in _WOULD_BLOCK or e.errno == errno.ECONNABORTED:
                    return
                raise LinkDown(f"TCP accept failed: {e}") from e
            sock.setblocking(False)
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.client = sock
            self.attached = True
            return
        try:
            more = _recv_stream(self.client, out, "TCP")
        except LinkDown:
            more = False
        if not more:
            self.detach()

    def detach(self) -> None:
        """Drop the client and listen for the next one."""
        client, self.client = self.client, None
        self.attached = False
        if client is not None:
            try:
                client.close()
            except OSError:
                pass

    def write(self, buf: bytes) -> None:
        client = self.client
        if client is None:
            return
        try:
            client.send(buf)
        except OSError as e:
            if e.errno not in _WOULD_BLOCK:
                self.detach()

    def close(self) -> None:
        self.detach()
        self.listen.close()


class _Serial(Transport):
    def __init__(self, spec: ConnectionSpec, conn: Any) -> None:
        super().__init__(spec)
        self.conn = conn

    def fileno(self) -> int:
        return int(self.conn.port.fileno())

    def drain(self, out: list[tuple[float, bytes]]) -> None:
        try:
            data = bytes(self.conn.port.read(READ_SIZE))
        except OSError as e:  # serial.SerialException is an OSError
            raise LinkDown(f"serial read failed: {e}") from e
        if data:
            out.append((time.time(), data))

    def write(self, buf: bytes) -> None:
        import serial

        try:
            self.conn.port.write(buf)
        except serial.SerialTimeoutException:
            return  # the port is stalled (flow control): drop these bytes, keep the link
        except OSError as e:
            raise LinkDown(f"serial write failed: {e}") from e

    def close(self) -> None:
        try:
            self.conn.close()
        except OSError:
            pass


def _open_serial(spec: ConnectionSpec, source_system: int, source_component: int) -> _Serial:
    from pymavlink import mavutil

    assert spec.device is not None
    if not os.path.exists(spec.device):
        raise LinkOpenError(f"serial device {spec.device} does not exist", permanent=True)
    try:
        conn = mavutil.mavserial(
            spec.device, baud=spec.baud, autoreconnect=False,
            source_system=source_system, source_component=source_component,
        )  # fmt: skip
    except OSError as e:
        permanent = isinstance(e, PermissionError) or not os.path.exists(spec.device)
        reason = str(e).replace("\n", " ")
        raise LinkOpenError(f"cannot open serial device {spec.device}: {reason}", permanent) from e
    conn.port.write_timeout = SERIAL_WRITE_TIMEOUT_S
    return _Serial(spec, conn)


def open_transport(
    spec: ConnectionSpec,
    source_system: int,
    source_component: int,
    rcvbuf_bytes: int = RCVBUF_BYTES,
    client_ttl_s: float = CLIENT_TTL_S,
    connect_timeout_s: float = TCP_CONNECT_TIMEOUT_S,
    cancelled: Callable[[], bool] | None = None,
    bound: socket.socket | None = None,
) -> Transport:
    """Open ``spec`` (TCP: the connect follows in :meth:`Transport.connect`).

    The host's lookup (:func:`_resolve`) ends early, as a failure, once ``cancelled()`` is
    true (e.g. the link was closed meanwhile). ``bound`` (``udpin`` only): a UDP socket already
    bound to the spec's port, used (and closed with the transport) instead of binding it.
    Raises :class:`LinkOpenError` when it cannot be opened now.
    """
    if spec.kind == "serial":
        return _open_serial(spec, source_system, source_component)
    try:
        kind = socket.SOCK_DGRAM if spec.kind in ("udpin", "udpout") else socket.SOCK_STREAM
        addr = _resolve(spec, kind, cancelled=cancelled)
        if spec.kind == "tcp":
            return _Tcp(spec, addr, timeout_s=connect_timeout_s)
        if spec.kind == "tcpin":
            return _TcpIn(spec, addr)
        return _Udp(
            spec, addr, rcvbuf_bytes=rcvbuf_bytes, client_ttl_s=client_ttl_s,
            bound=bound if spec.kind == "udpin" else None,
        )  # fmt: skip
    except LinkOpenError:
        raise
    except OSError as e:
        raise LinkOpenError(f"cannot open {spec}: {e.strerror or e}", False) from e
