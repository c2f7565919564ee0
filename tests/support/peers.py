"""A small autopilot stand-in for the link tests: real pymavlink frames over real transports.

:class:`AutopilotPeer` is a thread that sends HEARTBEAT (a fixed-wing ArduPilot) and ATTITUDE
through one endpoint and records every frame it receives, with the wire version of each frame and
the number of the connection it came on. Endpoints are real sockets on 127.0.0.1 and real
pseudo-terminals: :class:`UdpEndpoint`, :class:`TcpServerEndpoint` (can be killed and restarted
on the same port), :class:`TcpClientEndpoint`, :class:`PtyEndpoint` (can be unplugged and
plugged in again behind a symlink).

Nothing here acts at a fixed time: :func:`pump` runs the link until a condition on what has
happened holds (a count of messages, a gap recorded), :meth:`AutopilotPeer.settle` waits until
the peer has read everything that reached it, :meth:`AutopilotPeer.pause` returns once the peer
has stopped sending. Their timeouts (:data:`WAIT_S`) only bound a failure: a busy machine makes
a test slower, never wrong.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

LOCALHOST = "127.0.0.1"
#: How long any wait here may take before the test fails [s]; never how long a test runs.
WAIT_S = 30.0
#: The link is consumed in slices this long [s], so that conditions are checked between them.
SLICE_S = 0.02


def wait_for(condition: Callable[[], bool], what: str, timeout_s: float = WAIT_S) -> None:
    """Poll ``condition`` (a probe of state) until it holds; fail after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        time.sleep(0.002)


class Endpoint:
    """One side of a transport, used from the peer thread and (kill/restart) the test thread."""

    #: Incremented each time a new connection (TCP accept/connect, pty plug-in) starts.
    connection_index = 0

    def fileno(self) -> int | None:
        raise NotImplementedError

    def read(self) -> bytes:
        raise NotImplementedError

    def send(self, buf: bytes) -> int:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError


class UdpEndpoint(Endpoint):
    """A UDP socket on 127.0.0.1; sends to ``remote``, or to whoever it last heard from."""

    def __init__(self, port: int = 0, remote: tuple[str, int] | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOCALHOST, port))
        self.sock.setblocking(False)
        self.port = int(self.sock.getsockname()[1])
        self.remote = remote

    def fileno(self) -> int | None:
        return self.sock.fileno()

    def read(self) -> bytes:
        try:
            data, addr = self.sock.recvfrom(65536)
        except (BlockingIOError, ConnectionRefusedError):
            return b""
        if self.remote is None:
            self.remote = addr
        return data

    def send(self, buf: bytes) -> int:
        if self.remote is None:
            return 0
        try:
            return self.sock.sendto(buf, self.remote)
        except OSError:
            return 0

    def close(self) -> None:
        self.sock.close()


class TcpServerEndpoint(Endpoint):
    """A TCP server on 127.0.0.1 serving one client; :meth:`kill` and :meth:`restart` it."""

    def __init__(self, port: int = 0) -> None:
        self._lock = threading.RLock()
        self.port = port
        self.listen: socket.socket | None = None
        self.client: socket.socket | None = None
        self.restart()

    def restart(self) -> None:
        with self._lock:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((LOCALHOST, self.port))
            s.listen(1)
            s.setblocking(False)
            self.port = int(s.getsockname()[1])
            self.listen = s

    def kill(self) -> None:
        """Close the client connection and the server socket (the port stops listening)."""
        with self._lock:
            for s in (self.client, self.listen):
                if s is not None:
                    with contextlib.suppress(OSError):
                        s.close()
            self.client = self.listen = None

    def fileno(self) -> int | None:
        with self._lock:
            s = self.client or self.listen
            return None if s is None else s.fileno()

    def read(self) -> bytes:
        with self._lock:
            if self.client is None:
                if self.listen is None:
                    return b""
                try:
                    self.client, _ = self.listen.accept()
                except BlockingIOError:
                    return b""
                self.client.setblocking(False)
                self.connection_index += 1
                return b""
            try:
                data = self.client.recv(65536)
            except BlockingIOError:
                return b""
            except OSError:
                data = b""
            if not data:
                self.client.close()
                self.client = None
            return data

    def send(self, buf: bytes) -> int:
        with self._lock:
            if self.client is None:
                return 0
            try:
                return self.client.send(buf)
            except OSError:
                return 0

    def close(self) -> None:
        self.kill()


class TcpClientEndpoint(Endpoint):
    """A TCP client of a link listening with ``tcpin``; :meth:`disconnect` / :meth:`connect`."""

    def __init__(self, port: int) -> None:
        self._lock = threading.RLock()
        self.port = port
        self.sock: socket.socket | None = None

    def connect(self, timeout_s: float = WAIT_S) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            try:
                s.connect((LOCALHOST, self.port))
                break
            except ConnectionRefusedError:
                s.close()
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.02)
        s.setblocking(False)
        with self._lock:
            self.sock = s
            self.connection_index += 1

    def disconnect(self) -> None:
        with self._lock:
            if self.sock is not None:
                self.sock.close()
            self.sock = None

    def fileno(self) -> int | None:
        with self._lock:
            return None if self.sock is None else self.sock.fileno()

    def read(self) -> bytes:
        with self._lock:
            if self.sock is None:
                return b""
            try:
                data = self.sock.recv(65536)
            except BlockingIOError:
                return b""
            if not data:
                self.sock.close()
                self.sock = None
            return data

    def send(self, buf: bytes) -> int:
        with self._lock:
            if self.sock is None:
                return 0
            try:
                return self.sock.send(buf)
            except OSError:
                return 0

    def close(self) -> None:
        self.disconnect()


class PtyEndpoint(Endpoint):
    """The master side of a pseudo-terminal; the link opens the slave through ``link_path``."""

    def __init__(self, link_path: Path) -> None:
        self._lock = threading.RLock()
        self.link_path = Path(link_path)
        self.master: int | None = None
        self.plug()

    def plug(self) -> None:
        """A new pty pair (raw mode), with ``link_path`` re-pointed at its slave."""
        master, slave = os.openpty()
        tty.setraw(slave)
        tty.setraw(master)
        tmp = self.link_path.with_name(self.link_path.name + ".new")
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        os.symlink(os.ttyname(slave), tmp)
        os.replace(tmp, self.link_path)
        os.close(slave)  # the link opens its own; the pty lives while the master is open
        os.set_blocking(master, False)
        with self._lock:
            self.master = master
            self.connection_index += 1

    def unplug(self) -> None:
        """Close the master: the link's reads and writes on the slave now fail."""
        with self._lock:
            if self.master is not None:
                os.close(self.master)
            self.master = None

    def fileno(self) -> int | None:
        with self._lock:
            return self.master

    def read(self) -> bytes:
        with self._lock:
            if self.master is None:
                return b""
            try:
                return os.read(self.master, 65536)
            except (BlockingIOError, OSError):
                return b""  # EIO: no slave open right now

    def send(self, buf: bytes) -> int:
        with self._lock:
            if self.master is None:
                return 0
            try:
                return os.write(self.master, buf)
            except OSError:
                return 0

    def close(self) -> None:
        self.unplug()


@dataclass(frozen=True)
class Received:
    """A frame the peer received: when, what, MAVLink version on the wire, on which connection."""

    t_unix_s: float
    msg: Any
    version: int
    connection: int


@dataclass(frozen=True)
class SentAttitude:
    """An ATTITUDE the peer sent (to compare with what the link yields)."""

    time_boot_ms: int
    roll: float
    pitch: float
    yaw: float
    version: int


class AutopilotPeer(threading.Thread):
    """A fixed-wing ArduPilot stand-in: HEARTBEAT and ATTITUDE out, everything in recorded.

    ``mavlink1`` sends MAVLink 1 frames; ``alternate_versions`` switches version every ATTITUDE.
    ``attitude_hz=0`` sends heartbeats only. :meth:`pause` / :meth:`resume` stop and restart all
    sending. ``raw_bytes`` counts every byte received, parsable or not.
    """

    def __init__(
        self,
        endpoint: Endpoint,
        sysid: int = 1,
        compid: int = 1,
        heartbeat_hz: float = 2.0,
        attitude_hz: float = 20.0,
        mavlink1: bool = False,
        alternate_versions: bool = False,
    ) -> None:
        super().__init__(daemon=True)
        self.endpoint = endpoint
        self.heartbeat_hz = heartbeat_hz
        self.attitude_hz = attitude_hz
        self.mavlink1 = mavlink1
        self.alternate_versions = alternate_versions
        self.mav = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.parser = self._new_parser()
        self.received: list[Received] = []
        self.sent_attitudes: list[SentAttitude] = []
        self.heartbeat_times: list[float] = []
        self.raw_bytes = 0
        self.idle_cycles = 0  # loop turns that found nothing to read
        self._halt = threading.Event()
        self._paused = threading.Event()
        self._pause_seen = threading.Event()
        self._lock = threading.Lock()
        self._connection = endpoint.connection_index
        self._n = 0

    @staticmethod
    def _new_parser() -> Any:
        p = mavlink2.MAVLink(None)
        p.robust_parsing = True
        return p

    # -- control from the test thread ----------------------------------------------------------

    def pause(self) -> None:
        """Stop sending; returns once the thread has seen it (nothing is sent after)."""
        self._pause_seen.clear()
        self._paused.set()
        if self.is_alive() and not self._pause_seen.wait(WAIT_S):
            raise AssertionError("the peer did not pause")

    def resume(self) -> None:
        self._paused.clear()

    def stop(self) -> None:
        self._halt.set()
        self.join(timeout=2.0)
        self.endpoint.close()

    def __enter__(self) -> AutopilotPeer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def send_raw(self, buf: bytes) -> None:
        with self._lock:
            self.endpoint.send(buf)

    def pack(self, msg: Any, mavlink1: bool = False) -> bytes:
        with self._lock:
            buf = msg.pack(self.mav, force_mavlink1=mavlink1)
            self.mav.seq = (self.mav.seq + 1) % 256
            return buf

    def of_type(self, name: str) -> list[Received]:
        with self._lock:
            return [r for r in self.received if r.msg.get_type() == name]

    def settle(self) -> None:
        """Return once the peer has read all that reached its endpoint before this call.

        Two loop turns that found nothing to read: whatever was waiting has been read.
        """
        start = self.idle_cycles
        wait_for(lambda: self.idle_cycles >= start + 2, "the peer to read what reached it")

    # -- the thread ----------------------------------------------------------------------------

    def run(self) -> None:
        next_hb = next_att = time.monotonic()
        while not self._halt.is_set():
            now = time.monotonic()
            if self._paused.is_set():
                self._pause_seen.set()
            else:
                if self.heartbeat_hz > 0 and now >= next_hb:
                    self._send_heartbeat()
                    next_hb = now + 1.0 / self.heartbeat_hz
                if self.attitude_hz > 0 and now >= next_att:
                    self._send_attitude()
                    next_att = now + 1.0 / self.attitude_hz
            fd = self.endpoint.fileno()
            wait = 0.005
            if fd is None:
                time.sleep(wait)
                self.idle_cycles += 1
                continue
            try:
                ready, _, _ = select.select([fd], [], [], wait)
            except (OSError, ValueError):
                continue  # the test closed this endpoint meanwhile
            if ready:
                self._receive()
            else:
                self.idle_cycles += 1

    def _receive(self) -> None:
        data = self.endpoint.read()
        t = time.time()
        connection = self.endpoint.connection_index
        with self._lock:
            if connection != self._connection:
                self._connection = connection
                self.parser = self._new_parser()
            if not data:
                return
            self.raw_bytes += len(data)
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() == "BAD_DATA":
                    continue
                version = 2 if m.get_msgbuf()[0] == mavlink2.PROTOCOL_MARKER_V2 else 1
                self.received.append(Received(t, m, version, connection))

    def _send_heartbeat(self) -> None:
        d = mavlink2
        msg = self.mav.heartbeat_encode(
            d.MAV_TYPE_FIXED_WING, d.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0, d.MAV_STATE_ACTIVE
        )
        buf = self.pack(msg, self.mavlink1)
        self.heartbeat_times.append(time.time())
        self.send_raw(buf)

    def _send_attitude(self) -> None:
        self._n += 1
        n = self._n
        v1 = self.mavlink1 or (self.alternate_versions and n % 2 == 0)
        att = SentAttitude(
            time_boot_ms=50 * n,
            roll=0.001 * n,
            pitch=-0.0005 * n,
            yaw=0.002 * n - 1.0,
            version=1 if v1 else 2,
        )
        msg = self.mav.attitude_encode(
            att.time_boot_ms, att.roll, att.pitch, att.yaw, 0.1, 0.2, 0.3
        )
        buf = self.pack(msg, v1)
        with self._lock:
            self.sent_attitudes.append(att)
        self.send_raw(buf)


@dataclass(frozen=True)
class Yielded:
    """What the link yielded: its receive time, the message, and when it was yielded."""

    t_recv_unix_s: float
    msg: Any
    t_yield_unix_s: float

    @property
    def type(self) -> str:
        return str(self.msg.get_type())


def pump(
    link: Any,
    until: Callable[[], bool],
    what: str,
    got: list[Yielded] | None = None,
    timeout_s: float = WAIT_S,
) -> list[Yielded]:
    """Consume ``link.messages`` here, appending to ``got``, until ``until()`` holds.

    The link runs (heartbeats, requests, reconnects, gap checks) while it is consumed; the
    condition is checked between short slices. Fails after ``timeout_s``. Returns ``got``.
    """
    got = [] if got is None else got
    deadline = time.monotonic() + timeout_s
    while not until():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        got.extend(Yielded(t, m, time.time()) for t, m in link.messages(duration_s=SLICE_S))
    return got


def attitudes(got: list[Yielded], after_unix_s: float = -1.0) -> int:
    """How many ATTITUDE messages the link yielded that it received after ``after_unix_s``."""
    return sum(y.type == "ATTITUDE" and y.t_recv_unix_s > after_unix_s for y in got)
