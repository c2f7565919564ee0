"""A live MAVLink link that behaves like a ground station.

:class:`Link` opens a UDP, TCP or serial connection (see
:mod:`mavframes.ingest.link.connection` for the accepted strings), and while
:meth:`Link.messages` runs it

* sends a GCS ``HEARTBEAT`` (``MAV_TYPE_GCS``, ``MAV_AUTOPILOT_INVALID``) at ``heartbeat_hz``
  from ``source_system``/``source_component`` (255/190, Mission Planner's ids, by default),
  starting as soon as there is a peer to send to (``udpin``: the first datagram's sender;
  ``tcpin``: a connected client; otherwise at once);
* asks every autopilot whose ``HEARTBEAT`` it sees for the configured message rates, both with
  ArduPilot's ``REQUEST_DATA_STREAM`` and with ``MAV_CMD_SET_MESSAGE_INTERVAL``
  (:mod:`mavframes.ingest.link.requests`); again after every reconnect or silence (the autopilot
  may have rebooted), and again every ``request_retry_s`` while none of the requested messages
  arrives (a request lost on the way);
* reopens a dropped TCP connection or unplugged serial port with exponential back-off
  (``reconnect_initial_s`` doubling up to ``reconnect_max_s``) and never gives up;
* records every gap in :attr:`Link.gaps`: ``"disconnect"`` (the transport is down) or
  ``"silence"`` (it is up but nothing arrived for more than ``silence_gap_s``; the only kind a
  UDP link has), and logs it through :mod:`logging` (warning at the start, info at the end);
* yields ``(t_recv_unix_s, msg)``: the wall-clock receive time [s since the Unix epoch] of the
  read that brought the frame, and the pymavlink message object (HEARTBEAT included). Frames that
  fail to parse (pymavlink ``BAD_DATA``) are counted in :attr:`Link.stats`, never yielded.

``passive=True`` sends nothing at all, ever (to listen beside another ground station).

Frames of MAVLink 1 and 2 are both parsed, always; ``mavlink2`` chooses what the link sends.
The link parses with its own parser from ``pymavlink.dialects.v20.<dialect>`` and never changes
pymavlink's process-wide dialect or MAVLink version.

Waiting is ``select`` on the transport and a wake-up pipe, with a timeout up to the next due
heartbeat, retry or silence check: no polling, and Ctrl-C (``KeyboardInterrupt``) interrupts the
wait at once and propagates to the caller (the link stays open until :meth:`Link.close`).
"""

from __future__ import annotations

import logging
import math
import os
import select
import socket
import threading
import time
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from mavframes.ingest.dialect import load_dialect
from mavframes.ingest.link.connection import (
    ConnectionSpec,
    ConnectionStringError,
    parse_connection,
)
from mavframes.ingest.link.receiver import QUEUE_CAPACITY, Event, Receiver
from mavframes.ingest.link.requests import (
    ARDUPILOT_STREAM_GROUP,
    DEFAULT_STREAM_RATES_HZ,
    normalise_rates,
    plan_requests,
    request_messages,
)
from mavframes.ingest.link.transport import (
    CLIENT_TTL_S,
    RCVBUF_BYTES,
    TCP_CONNECT_TIMEOUT_S,
    LinkDown,
    LinkOpenError,
    Transport,
    open_transport,
)
from mavframes.ingest.vehicles import MAX_VEHICLES
from mavframes.settings import setting

__all__ = [
    "ARDUPILOT_STREAM_GROUP",
    "DEFAULT_STREAM_RATES_HZ",
    "ConnectionSpec",
    "ConnectionStringError",
    "Gap",
    "Link",
    "LinkConfig",
    "LinkOpenError",
    "LinkStats",
    "parse_connection",
]

log = logging.getLogger(__name__)

GapKind = Literal["disconnect", "silence"]


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class LinkConfig:
    """How to open a link and how to behave on it. Checked on construction (``ValueError``).

    Times are seconds, rates Hz. ``stream_rates_hz`` maps message names (any case) to the rate to
    ask for; 0 means "do not ask"; it is stored upper-cased and read-only. Each field's ``doc``
    says what it means; the checks are :meth:`__post_init__`'s own.
    """

    connection: str = setting(
        "udpin:0.0.0.0:14550", doc="The link `mavframes live` opens when given no connection."
    )
    baud: int = setting(57600, doc="Serial devices' line rate [bit/s].")
    dialect: str = setting(
        "ardupilotmega",
        doc="The pymavlink dialect (pymavlink.dialects.v20.<dialect>): message definitions and"
        " CRC_EXTRA. It must define every message of stream_rates_hz.",
    )
    mavlink2: bool = setting(True, doc="Send MAVLink 2 (false: MAVLink 1); both are always parsed.")
    passive: bool = setting(
        False, doc="Send nothing at all (to listen beside another ground station)."
    )
    source_system: int = setting(
        255, doc="Our HEARTBEAT's system id (1..255; 255: a ground station)."
    )
    source_component: int = setting(
        190, doc="Our HEARTBEAT's component id (0..255; 190: Mission Planner's)."
    )
    stream_rates_hz: Mapping[str, float] = setting(
        default_factory=lambda: DEFAULT_STREAM_RATES_HZ,
        doc="The rate [Hz] asked for of each message, with REQUEST_DATA_STREAM and"
        " SET_MESSAGE_INTERVAL; 0 leaves it alone. A file's entries replace these one by one."
        " ATTITUDE_QUATERNION is used when sent; the matrix from ATTITUDE's angles is exact"
        " anyway.",
    )
    heartbeat_hz: float = setting(1.0, doc="Our HEARTBEAT's rate [Hz].")
    reconnect_initial_s: float = setting(
        0.5,
        doc="The first wait [s] before reopening a dropped TCP link or an unplugged serial port;"
        " it doubles after each failed attempt ...",
    )
    reconnect_max_s: float = setting(10.0, doc="... up to this [s] (at least reconnect_initial_s).")
    silence_gap_s: float = setting(
        3.0, doc="No message for this long [s]: a silence gap is logged."
    )
    request_retry_s: float = setting(
        5.0, doc="Repeat the stream requests this often [s] while nothing requested arrives."
    )
    #: MAVLink 2 signing: the 32-byte secret key (:func:`~mavframes.ingest.link.signing.signing_key`
    #: reads it from the command line).
    signing_key: bytes | None = field(default=None, repr=False, metadata={"toml": False})
    require_signing: bool = setting(
        False, doc="Drop unsigned frames (needs the signing key, given on the command line)."
    )
    max_targets: int = setting(
        MAX_VEHICLES, doc="Autopilots served with stream requests at once (an integer >= 1) ..."
    )
    target_ttl_s: float = setting(
        30.0,
        doc="... each for this long after its last message [s] (a vehicle that went quiet frees"
        " its place).",
    )
    rcvbuf_bytes: int = setting(RCVBUF_BYTES, doc="The UDP receive buffer asked for [bytes].")
    queue_capacity: int = setting(QUEUE_CAPACITY, doc="The receiver's queue length [messages].")
    client_ttl_s: float = setting(
        CLIENT_TTL_S,
        doc="udpin: a sender keeps getting our heartbeats this long after its last datagram [s].",
    )
    connect_timeout_s: float = setting(TCP_CONNECT_TIMEOUT_S, doc="The TCP connect timeout [s].")

    def __post_init__(self) -> None:
        spec = self.spec  # raises ConnectionStringError
        if not (isinstance(self.source_system, int) and 1 <= self.source_system <= 255):
            raise ValueError(f"source_system must be 1..255, got {self.source_system!r}")
        if not (isinstance(self.source_component, int) and 0 <= self.source_component <= 255):
            raise ValueError(f"source_component must be 0..255, got {self.source_component!r}")
        for name in (
            "heartbeat_hz",
            "reconnect_initial_s",
            "reconnect_max_s",
            "silence_gap_s",
            "request_retry_s",
            "target_ttl_s",
            "client_ttl_s",
            "connect_timeout_s",
        ):
            _positive(name, getattr(self, name))
        for name in ("max_targets", "rcvbuf_bytes", "queue_capacity"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError("signing_key must be 32 bytes")
        if self.require_signing and self.signing_key is None:
            raise ValueError("require_signing needs a signing key")
        if self.reconnect_max_s < self.reconnect_initial_s:
            raise ValueError(
                f"reconnect_max_s ({self.reconnect_max_s}) is below reconnect_initial_s "
                f"({self.reconnect_initial_s})"
            )
        if self.passive and spec.kind == "udpout":
            raise ValueError(
                "a passive udpout link receives nothing (the peer only answers a sender); "
                "listen with udpin instead"
            )
        rates = normalise_rates(self.stream_rates_hz, load_dialect(self.dialect))
        object.__setattr__(self, "stream_rates_hz", rates)

    @property
    def spec(self) -> ConnectionSpec:
        """The checked :attr:`connection`."""
        return parse_connection(self.connection, self.baud)


@dataclass(frozen=True)
class Gap:
    """A stretch without data. Times are Unix seconds; ``end_unix_s`` is None while it lasts.

    ``"disconnect"``: from the drop (or the first failed open) until the transport is back.
    ``"silence"``: from the last message received until the next one. Gaps never overlap.
    A gap still open when the link closes ends at the close.
    """

    start_unix_s: float
    end_unix_s: float | None
    reason: str
    kind: GapKind

    @property
    def duration_s(self) -> float | None:
        """Length [s], or None while the gap lasts."""
        return None if self.end_unix_s is None else self.end_unix_s - self.start_unix_s


@dataclass
class LinkStats:
    """Counters since the link was made: what arrived, and every way a frame was lost.

    ``received``: messages yielded (HEARTBEAT included); ``bad_frames``: pymavlink ``BAD_DATA``
    results (a frame failing its CRC, length or signature check, a run of bytes between frames,
    or a datagram's unfinished last frame) and ``bad_bytes`` their length; of these
    ``bad_crc`` failed their CRC, ``truncated`` were cut short at the end of a datagram,
    ``bad_signature`` carried a MAVLink 2 signature that does not verify (wrong key, or a
    timestamp that is old or replayed) and ``unsigned_rejected`` carried none while signing is
    required. ``signed_frames``/``unsigned_frames``: MAVLink 2 frames with and without a
    signature that parsed. ``kernel_drops``: datagrams the kernel dropped because the socket's
    buffer was full (Linux ``SO_RXQ_OVFL``; UDP); ``queue_overflow``: datagrams (or byte runs)
    dropped because the receiver's queue was full; ``queue_peak``: the most waiting at once;
    ``seq_lost``: frames missing from the MAVLink sequence numbers, summed over senders
    (:attr:`Link.seq_lost_by_sender` per sender); ``rcvbuf_bytes``: the UDP receive buffer the
    kernel granted. ``requests_sent``: REQUEST_DATA_STREAM + SET_MESSAGE_INTERVAL messages
    sent; ``reconnects``: times the transport came back after a drop; ``targets_ignored``:
    autopilot heartbeats not asked for streams because ``max_targets`` were being served;
    ``unread_at_close``: datagrams (byte runs) received but still queued when the link closed.
    """

    received: int = 0
    bad_frames: int = 0
    bad_bytes: int = 0
    bad_crc: int = 0
    truncated: int = 0
    bad_signature: int = 0
    unsigned_rejected: int = 0
    signed_frames: int = 0
    unsigned_frames: int = 0
    kernel_drops: int = 0
    queue_overflow: int = 0
    queue_peak: int = 0
    seq_lost: int = 0
    rcvbuf_bytes: int = 0
    datagrams: int = 0
    bytes_received: int = 0
    bytes_sent: int = 0
    heartbeats_sent: int = 0
    requests_sent: int = 0
    reconnects: int = 0
    targets_ignored: int = 0
    unread_at_close: int = 0

    @property
    def lost(self) -> int:
        """Frames (or datagrams) lost in any way counted here."""
        return (
            self.kernel_drops + self.queue_overflow + self.bad_crc + self.truncated + self.seq_lost
        )

    def losses(self) -> dict[str, int]:
        """The loss counters by name (for the status line, summary, recording and export)."""
        return {
            "kernel_drops": self.kernel_drops,
            "queue_overflow": self.queue_overflow,
            "bad_crc": self.bad_crc,
            "truncated": self.truncated,
            "bad_frames": self.bad_frames,
            "seq_lost": self.seq_lost,
            "bad_signature": self.bad_signature,
            "unsigned_rejected": self.unsigned_rejected,
        }

    def summary(self) -> str:
        """One line: what arrived and what was lost."""
        return (
            f"{self.received} messages, {self.bad_frames} bad frames ({self.bad_crc} bad CRC,"
            f" {self.truncated} truncated), {self.kernel_drops} kernel drops,"
            f" {self.queue_overflow} queue overflow, {self.seq_lost} lost in sequence"
            + (f", {self.unread_at_close} unread at close" if self.unread_at_close else "")
            + (
                f", {self.signed_frames} signed / {self.unsigned_frames} unsigned,"
                f" {self.bad_signature} bad signature, {self.unsigned_rejected} unsigned rejected"
                if self.signed_frames or self.bad_signature or self.unsigned_rejected
                else ""
            )
        )


@dataclass
class _Target:
    """An autopilot that has been asked for messages."""

    requested_mono_s: float
    last_seen_mono_s: float
    data_seen: bool = False


class _Writer:
    """The ``file`` of the pymavlink sender: its ``send`` writes here."""

    def __init__(self, link: Link) -> None:
        self._link = link

    def write(self, buf: bytes) -> None:
        self._link._write_bytes(buf)


#: Most queued items handled between two runs of the heartbeat/retry/silence service.
TAKE_BATCH = 4096


class Link:
    """A ground-station MAVLink link (context manager: ``with Link(cfg) as link: ...``).

    Attributes
    ----------
    config : LinkConfig
    spec : ConnectionSpec
    gaps : list of Gap
        Every gap so far, oldest first; the last one may still be open.
    stats : LinkStats
    seq_lost_by_sender : dict
        ``(sysid, compid) -> frames`` missing from that sender's sequence numbers.

    ``bound`` (``udpin``): a UDP socket the caller has bound to the connection's port already
    (e.g. port 0, then the port it got: no other program can take the port meanwhile); the
    first open listens on it, and the link closes it. A reopen binds the port again.
    """

    def __init__(self, config: LinkConfig, bound: socket.socket | None = None) -> None:
        self.config = config
        self.spec = config.spec
        if bound is not None and (
            self.spec.kind != "udpin" or bound.getsockname()[1] != self.spec.port
        ):
            raise ValueError(f"the socket given is not bound to the port of {self.spec}")
        self._bound = bound
        self.dialect = load_dialect(config.dialect)
        self._plan = plan_requests(config.stream_rates_hz, self.dialect)
        self.gaps: list[Gap] = []
        self.stats = LinkStats()
        self.seq_lost_by_sender: dict[tuple[int, int], int] = {}
        self._last_seq: dict[tuple[int, int], int] = {}
        d = self.dialect
        self._not_autopilot_types = frozenset(
            (d.MAV_TYPE_GCS, d.MAV_TYPE_GIMBAL, d.MAV_TYPE_ADSB, d.MAV_TYPE_ONBOARD_CONTROLLER)
        )
        self._hb_period_s = 1.0 / config.heartbeat_hz
        self._force_mavlink1 = not config.mavlink2
        self._signing = None
        self._parser_class = d.MAVLink
        if config.signing_key is not None:
            from mavframes.ingest.link.signing import signing_parser_class, signing_state

            self._signing = signing_state(d, config.signing_key, config.require_signing)
            self._parser_class = signing_parser_class(d)
        self._datagrams = self.spec.kind in ("udpin", "udpout")
        self._transport: Transport | None = None
        self._receiver: Receiver | None = None
        self._dead_overflow = 0  # overflow and drops of receivers and transports already gone
        self._dead_drops = 0
        self._sender = self._new_mavlink()
        self._mav: Any = self._new_mavlink()  # the stream parser (TCP, serial)
        self._lock = threading.Lock()
        self._closed = False
        self._shut = False
        self._running = False
        self._executing = False
        self._ever_attached = False
        self._attached = False  # the transport has a peer (as its receiver last reported)
        self._gap_index: int | None = None
        self._next_open_mono_s = 0.0
        self._backoff_s = config.reconnect_initial_s
        self._next_hb_mono_s = 0.0
        self._last_rx_mono_s = time.monotonic()
        self._last_rx_unix_s = time.time()
        self._targets: dict[tuple[int, int], _Target] = {}
        self._awaiting = 0
        self._pending: list[tuple[float, Any]] = []  # taken from the receiver, not yet parsed
        self._wake_r, self._wake_w = os.pipe()
        os.set_blocking(self._wake_r, False)
        os.set_blocking(self._wake_w, False)

    # -- public -----------------------------------------------------------------------------

    def open(self, strict: bool = False) -> bool:
        """Try to open the transport now; False (and a retry later) if it cannot be opened.

        With ``strict``, a reason that trying again cannot help (a host that does not resolve,
        an address that is not this machine's, a port in use, a serial device that does not
        exist) raises :class:`LinkOpenError` instead: check a link before anything else starts.
        """
        if self._closed:
            raise RuntimeError("the link is closed")
        if self._transport is not None:
            return True
        return self._try_open(time.monotonic(), strict=strict)

    @property
    def is_open(self) -> bool:
        """True while the transport is open (a ``udpin``/``tcpin`` link may not have a peer yet)."""
        return self._transport is not None

    @property
    def connected(self) -> bool:
        """True while the transport is open and has a peer to send to (see ``Transport``)."""
        return self._transport is not None and self._attached

    @property
    def autopilots(self) -> tuple[tuple[int, int], ...]:
        """``(system id, component id)`` of the autopilots asked for messages on this connection."""
        return tuple(self._targets)

    def destinations(self) -> list[tuple[str, int]]:
        """Where a UDP link's heartbeats go now (senders heard from lately, or udpout's host)."""
        t = self._transport
        return t.destinations() if t is not None and hasattr(t, "destinations") else []

    def refresh_stats(self) -> LinkStats:
        """Bring the receiver's counters (kernel drops, queue overflow) into :attr:`stats`."""
        s = self.stats
        t, r = self._transport, self._receiver
        s.kernel_drops = self._dead_drops + (t.kernel_drops if t is not None else 0)
        s.queue_overflow = self._dead_overflow + (r.overflow if r is not None else 0)
        if r is not None:
            s.queue_peak = max(s.queue_peak, r.peak)
        if t is not None and t.rcvbuf_bytes:
            s.rcvbuf_bytes = t.rcvbuf_bytes
        if self._signing is not None:
            sig = self._signing
            s.bad_signature = sig.badsig_count
            s.unsigned_rejected = max(0, sig.reject_count - sig.badsig_count)
        return s

    def messages(self, duration_s: float | None = None) -> Iterator[tuple[float, Any]]:
        """Receive: yield ``(t_recv_unix_s, msg)`` until :meth:`close`, or ``duration_s`` [s].

        Heartbeats, stream requests, reconnects and gap checks run while the iterator is being
        consumed. Ends (without closing the link) at the deadline; raises ``KeyboardInterrupt``
        as soon as it is delivered. Only one iterator may run at a time.
        """
        if duration_s is not None and not (
            isinstance(duration_s, (int, float)) and duration_s >= 0 and not math.isnan(duration_s)
        ):
            raise ValueError(f"duration_s must be None or >= 0, got {duration_s!r}")
        deadline = None if duration_s is None else time.monotonic() + float(duration_s)
        return self._loop(deadline)

    def close(self) -> None:
        """Stop: end :meth:`messages`, close the transport; safe from any thread, idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            executing = self._executing
        if executing:
            try:
                os.write(self._wake_w, b"x")  # the receive loop shuts down itself
            except OSError:
                pass
        else:
            self._shutdown()

    def __enter__(self) -> Link:
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the receive loop -------------------------------------------------------------------

    def _loop(self, deadline: float | None) -> Iterator[tuple[float, Any]]:
        with self._lock:
            if self._running:
                raise RuntimeError("messages() is already running on this link")
            if self._closed:
                return
            self._running = True
            self._executing = True
        pending: list[tuple[float, Any]] = self._pending
        try:
            while not self._closed:
                now = time.monotonic()
                if deadline is not None and now >= deadline:
                    return
                timeout = self._service(now)
                if pending:
                    timeout = 0.0
                if deadline is not None:
                    timeout = min(timeout, deadline - now)
                receiver = self._receiver
                rlist = [self._wake_r]
                if receiver is not None:
                    rlist.append(receiver.notify_fd)
                ready, _, _ = select.select(rlist, [], [], max(0.0, timeout))
                if self._closed:
                    return
                if self._wake_r in ready:
                    self._drain_wake()
                if receiver is not None and (receiver.notify_fd in ready or not pending):
                    pending.extend(receiver.take())
                if not pending:
                    continue
                batch = pending[:TAKE_BATCH]
                del pending[:TAKE_BATCH]
                for i, (t_recv, item) in enumerate(batch):
                    if isinstance(item, Event):
                        self._on_event(item, receiver)
                        continue
                    now = time.monotonic()
                    for msg in self._parse(item):
                        if self._on_message(msg, t_recv, now):
                            self._executing = False
                            try:
                                yield t_recv, msg
                            except GeneratorExit:
                                self._unread(batch[i + 1 :])
                                raise
                            self._executing = True
                            if self._closed:
                                self._unread(batch[i + 1 :])
                                return
                if self._receiver is not receiver:
                    pending.clear()  # the transport went away: what was queued behind it is moot
        finally:
            self._executing = False
            self._running = False
            if self._closed:
                self._shutdown()

    def _unread(self, items: list[tuple[float, Any]]) -> None:
        """Items taken but not handled when the loop ended: counted at the close (or now)."""
        with self._lock:
            if not self._shut:
                self._pending[:0] = items
                return
        self.stats.unread_at_close += sum(not isinstance(it, Event) for _t, it in items)

    def _parse(self, data: bytes) -> list[Any]:
        """The frames of one datagram (parsed on its own) or of the next run of a stream."""
        s = self.stats
        s.bytes_received += len(data)
        if not self._datagrams:
            return self._mav.parse_buffer(data) or []
        s.datagrams += 1
        mav = self._new_mavlink()  # nothing carries over from one datagram to the next
        msgs = mav.parse_buffer(data) or []
        rest = len(mav.buf) - mav.buf_index
        if rest > 0:  # an unfinished frame at the end of the datagram: it will never finish
            msgs.append(self.dialect.MAVLink_bad_data(mav.buf[mav.buf_index :], "truncated"))
        return msgs

    def _on_event(self, event: Event, receiver: Receiver | None) -> None:
        transport = self._transport
        if receiver is None or receiver is not self._receiver or transport is None:
            return
        if event.kind == "attached":
            self._on_attached()
        elif event.kind == "detached":
            self._on_detached()
        elif event.kind == "open_failed":
            self._stop_transport()
            self._open_failed(event.reason, time.monotonic())
        elif event.kind == "down":
            self._drop(event.reason)

    def _service(self, now: float) -> float:
        """Run what is due (open, heartbeat, request retry, silence); seconds until the next."""
        cfg = self.config
        if self._transport is None:
            if now >= self._next_open_mono_s:
                self._try_open(now)
            if self._transport is None:
                return self._next_open_mono_s - now
        due = now + 1.0
        if self._targets:
            self._expire_targets(now)
        if not cfg.passive and self._attached:
            if now >= self._next_hb_mono_s:
                self._send_heartbeat()
                nxt = self._next_hb_mono_s + self._hb_period_s
                self._next_hb_mono_s = nxt if nxt > now else now + self._hb_period_s
            due = min(due, self._next_hb_mono_s)
            if self._awaiting:
                for key, target in list(self._targets.items()):
                    if target.data_seen:
                        continue
                    if now >= target.requested_mono_s + cfg.request_retry_s:
                        target.requested_mono_s = now
                        self._send_requests(key)
                    due = min(due, target.requested_mono_s + cfg.request_retry_s)
        if self._transport is None:  # a send found the link down
            return max(0.0, self._next_open_mono_s - now)
        if self._gap_index is None:
            silence_due = self._last_rx_mono_s + cfg.silence_gap_s
            if now >= silence_due:
                self._start_gap(
                    "silence",
                    f"no message for more than {cfg.silence_gap_s:g} s",
                    self._last_rx_unix_s,
                )
            else:
                due = min(due, silence_due)
        return max(0.0, due - now)

    def _expire_targets(self, now: float) -> None:
        horizon = now - self.config.target_ttl_s
        for key, target in list(self._targets.items()):
            if target.last_seen_mono_s < horizon:
                del self._targets[key]
                if not target.data_seen:
                    self._awaiting -= 1
                log.info("%s: autopilot %d/%d silent, no longer served", self.spec, *key)

    def _on_message(self, msg: Any, t_recv: float, now: float) -> bool:
        """Book-keeping for one parsed frame; True if it is to be yielded."""
        mtype = msg.get_type()
        s = self.stats
        if mtype == "BAD_DATA":
            s.bad_frames += 1
            s.bad_bytes += len(msg.data)
            reason = str(msg.reason)
            if reason == "truncated":
                s.truncated += 1
            elif "CRC" in reason:
                s.bad_crc += 1
            log.debug("%s: bad frame skipped (%s)", self.spec, reason)
            return False
        header = msg.get_header()
        key = (header.srcSystem, header.srcComponent)
        last = self._last_seq.get(key)
        self._last_seq[key] = header.seq
        if last is not None and header.seq != last:  # the same number again: a repeat, not a loss
            lost = (header.seq - last - 1) & 0xFF
            if lost:
                s.seq_lost += lost
                self.seq_lost_by_sender[key] = self.seq_lost_by_sender.get(key, 0) + lost
        if msg.get_msgbuf()[0] == 0xFD:
            if header.incompat_flags & 1:
                s.signed_frames += 1
            else:
                s.unsigned_frames += 1
        s.received += 1
        self._last_rx_mono_s = now
        self._last_rx_unix_s = t_recv
        msg._timestamp = t_recv  # as pymavlink's own connections stamp their messages
        if self._gap_index is not None and self.gaps[self._gap_index].kind == "silence":
            self._end_gap(t_recv)
            self._forget_autopilots()  # it may have rebooted: ask again on its next HEARTBEAT
        if mtype == "HEARTBEAT":
            self._on_heartbeat(msg, now)
        elif self._targets:
            target = self._targets.get(key)
            if target is not None:
                target.last_seen_mono_s = now
                if self._awaiting and not target.data_seen and mtype in self._plan.names:
                    target.data_seen = True
                    self._awaiting -= 1
        return True

    def _on_heartbeat(self, msg: Any, now: float) -> None:
        key = (msg.get_srcSystem(), msg.get_srcComponent())
        target = self._targets.get(key)
        if target is not None:
            target.last_seen_mono_s = now
            return
        if not self._is_autopilot(msg):
            return
        if len(self._targets) >= self.config.max_targets:
            self.stats.targets_ignored += 1
            return
        self._targets[key] = _Target(requested_mono_s=now, last_seen_mono_s=now)
        self._awaiting += 1
        if not self.config.passive:
            self._send_requests(key)

    def _is_autopilot(self, msg: Any) -> bool:
        d = self.dialect
        return (
            msg.type not in self._not_autopilot_types
            and msg.autopilot != d.MAV_AUTOPILOT_INVALID
            and msg.get_srcComponent() != d.MAV_COMP_ID_GIMBAL
        )

    # -- sending ----------------------------------------------------------------------------

    def _send(self, msg: Any) -> bool:
        if self.config.passive or self._transport is None or not self._attached:
            return False
        try:
            self._sender.send(msg, force_mavlink1=self._force_mavlink1)
        except LinkDown as e:
            self._drop(str(e))
            return False
        return True

    def _write_bytes(self, buf: bytes) -> None:
        if self.config.passive or self._transport is None:  # never a byte when passive
            return
        self._transport.write(buf)
        self.stats.bytes_sent += len(buf)

    def _send_heartbeat(self) -> None:
        d = self.dialect
        msg = self._sender.heartbeat_encode(
            d.MAV_TYPE_GCS, d.MAV_AUTOPILOT_INVALID, 0, 0, d.MAV_STATE_ACTIVE
        )
        if self._send(msg):
            self.stats.heartbeats_sent += 1

    def _send_requests(self, key: tuple[int, int]) -> None:
        sent = 0
        for msg in request_messages(self._sender, self._plan, key[0], key[1]):
            if not self._send(msg):
                break
            sent += 1
        self.stats.requests_sent += sent
        if sent:
            log.info(
                "%s: asked autopilot %d/%d for %d message rates (%d stream groups)",
                self.spec,
                key[0],
                key[1],
                len(self._plan.intervals),
                len(self._plan.groups),
            )

    # -- transport state --------------------------------------------------------------------

    def _try_open(self, now: float, strict: bool = False) -> bool:
        cfg = self.config
        bound, self._bound = self._bound, None  # the first open only: the transport owns it
        try:
            transport = open_transport(
                self.spec, cfg.source_system, cfg.source_component,
                rcvbuf_bytes=cfg.rcvbuf_bytes, client_ttl_s=cfg.client_ttl_s,
                connect_timeout_s=cfg.connect_timeout_s, cancelled=lambda: self._closed,
                bound=bound,
            )  # fmt: skip
        except LinkOpenError as e:
            if strict and e.permanent:
                raise
            if self._closed:  # closed while it was opening: nothing failed
                return False
            self._open_failed(str(e), now)
            return False
        self._transport = transport
        if transport.rcvbuf_bytes:
            self.stats.rcvbuf_bytes = transport.rcvbuf_bytes
        if self._gap_index is not None and self.gaps[self._gap_index].kind == "disconnect":
            if self.spec.kind != "tcp":  # TCP: once connected (the "attached" event)
                self._end_gap(time.time())  # open again (udpin/tcpin: listening, perhaps no peer)
        self._mav = self._new_mavlink()
        self._last_rx_mono_s = now
        self._last_rx_unix_s = time.time()
        if transport.attached:
            self._on_attached()
        self._receiver = Receiver(transport, capacity=cfg.queue_capacity)
        return True

    def _open_failed(self, reason: str, now: float) -> None:
        reason = reason.replace("\n", " ")
        if not reason.startswith("cannot") and str(self.spec) not in reason:
            reason = f"cannot open {self.spec}: {reason}"
        if self._gap_index is None:
            self._start_gap("disconnect", reason, time.time())
        log.debug("%s: open failed, retry in %.3g s", self.spec, self._backoff_s)
        self._schedule_reopen(now)

    def _schedule_reopen(self, now: float) -> None:
        self._next_open_mono_s = now + self._backoff_s
        self._backoff_s = min(self._backoff_s * 2.0, self.config.reconnect_max_s)

    def _new_mavlink(self) -> Any:
        cfg = self.config
        mav = self._parser_class(
            _Writer(self), srcSystem=cfg.source_system, srcComponent=cfg.source_component
        )
        mav.robust_parsing = True  # bad frames become BAD_DATA instead of exceptions
        if self._signing is not None:
            mav.signing = self._signing
        return mav

    def _on_attached(self) -> None:
        t = time.time()
        if self._gap_index is not None and self.gaps[self._gap_index].kind == "disconnect":
            self._end_gap(t)
        if self._ever_attached:
            self.stats.reconnects += 1
            log.info("%s: reconnected", self.spec)
        self._ever_attached = True
        self._attached = True
        self._backoff_s = self.config.reconnect_initial_s
        self._mav = self._new_mavlink()
        self._forget_autopilots()
        self._next_hb_mono_s = time.monotonic()
        self._last_rx_mono_s = time.monotonic()
        self._last_rx_unix_s = t

    def _on_detached(self) -> None:
        self._attached = False
        self._start_gap("disconnect", "TCP client disconnected", time.time())
        self._forget_autopilots()

    def _stop_transport(self) -> None:
        receiver, transport = self._receiver, self._transport
        self._receiver = self._transport = None
        self._attached = False
        if receiver is not None:
            receiver.stop()
            self._dead_overflow += receiver.overflow
            self.stats.queue_peak = max(self.stats.queue_peak, receiver.peak)
        if transport is not None:
            self._dead_drops += transport.kernel_drops
            transport.close()

    def _drop(self, reason: str) -> None:
        self._stop_transport()
        self._forget_autopilots()
        self._start_gap("disconnect", reason, time.time())
        self._backoff_s = self.config.reconnect_initial_s
        self._schedule_reopen(time.monotonic())

    def _forget_autopilots(self) -> None:
        self._targets.clear()
        self._awaiting = 0

    def _start_gap(self, kind: GapKind, reason: str, t_start: float) -> None:
        if self._gap_index is not None:
            self._end_gap(max(t_start, self.gaps[self._gap_index].start_unix_s))
        self.gaps.append(Gap(t_start, None, reason, kind))
        self._gap_index = len(self.gaps) - 1
        log.warning("%s: %s gap started: %s", self.spec, kind, reason)

    def _end_gap(self, t_end: float) -> None:
        assert self._gap_index is not None
        gap = replace(self.gaps[self._gap_index], end_unix_s=t_end)
        self.gaps[self._gap_index] = gap
        self._gap_index = None
        log.info(
            "%s: %s gap ended after %.2f s (%s)", self.spec, gap.kind, gap.duration_s, gap.reason
        )

    def _drain_wake(self) -> None:
        try:
            while os.read(self._wake_r, 4096):
                pass
        except OSError:
            pass

    def _shutdown(self) -> None:
        receiver = self._receiver
        if receiver is not None:
            receiver.stop()
        with self._lock:
            if self._shut:
                return
            self._shut = True
            left = self._pending + (receiver.take() if receiver is not None else [])
            self._pending.clear()
        self.stats.unread_at_close += sum(not isinstance(it, Event) for _t, it in left)
        if self._gap_index is not None:
            self._end_gap(time.time())
        self.refresh_stats()
        self._stop_transport()
        self.refresh_stats()
        if self._bound is not None:  # never opened: the socket given is closed all the same
            self._bound.close()
            self._bound = None
        for fd in (self._wake_r, self._wake_w):
            try:
                os.close(fd)
            except OSError:
                pass
