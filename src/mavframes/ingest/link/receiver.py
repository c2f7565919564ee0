"""The receiver thread: drains a transport as fast as it can into a bounded queue.

Reading is kept apart from the work done on what is read (parsing, alignment, derivation,
logging), which may lag behind: the thread only waits on the transport (``select``), reads every
datagram or byte run waiting (:meth:`~mavframes.ingest.link.transport.Transport.drain`), stamps
each with its receive time and appends it to a queue of at most ``capacity`` items. A datagram
that finds the queue full is dropped and counted (:attr:`Receiver.overflow`), never silently.
The consumer is told through a pipe (:attr:`Receiver.notify_fd`, for its own ``select``) and
takes everything at once (:meth:`Receiver.take`).

Events of the transport travel in the same queue, in order with the data: ``attached`` /
``detached`` (a ``tcpin`` client came or went, a TCP connect succeeded), ``open_failed`` (the
connect failed: the reason) and ``down`` (the transport failed or its peer went away: the
reason). After ``open_failed`` or ``down`` the thread has ended.
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections import deque
from dataclasses import dataclass

from mavframes.ingest.link.transport import LinkDown, LinkOpenError, Transport

#: Items the queue holds at most (datagrams, or byte runs of a stream).
QUEUE_CAPACITY = 200_000


@dataclass(frozen=True)
class Event:
    """Something that happened to the transport (see the module doc)."""

    kind: str  # "attached", "detached", "open_failed", "down"
    reason: str = ""


class Receiver:
    """A daemon thread reading ``transport`` into a bounded queue (see the module doc)."""

    def __init__(self, transport: Transport, capacity: int = QUEUE_CAPACITY) -> None:
        self.transport = transport
        self.capacity = int(capacity)
        self.overflow = 0  # datagrams (byte runs) dropped because the queue was full
        self.peak = 0  # the most datagrams (byte runs) queued at once
        self._queue: deque[tuple[float, bytes | Event]] = deque()
        self._events = 0  # Events among the queued items
        self._lock = threading.Lock()
        self._notify_r, self._notify_w = os.pipe()
        self._stop_r, self._stop_w = os.pipe()
        for fd in (self._notify_r, self._notify_w, self._stop_r, self._stop_w):
            os.set_blocking(fd, False)
        self._thread = threading.Thread(target=self._run, name="mavframes-receiver", daemon=True)
        self._thread.start()

    @property
    def notify_fd(self) -> int:
        """Readable when the queue has something (wait on it with ``select``)."""
        return self._notify_r

    def take(self) -> list[tuple[float, bytes | Event]]:
        """Everything queued, oldest first: ``(t_recv_unix_s, bytes or Event)``."""
        if self._notify_r >= 0:
            try:
                while os.read(self._notify_r, 4096):
                    pass
            except OSError:
                pass
        with self._lock:
            items = list(self._queue)
            self._queue.clear()
            self._events = 0
        return items

    def queued(self) -> int:
        """Datagrams (or byte runs) waiting now."""
        return len(self._queue) - self._events

    def stop(self) -> None:
        """End the thread and wait for it (the transport stays open); idempotent."""
        if self._stop_w >= 0:
            try:
                os.write(self._stop_w, b"x")
            except OSError:
                pass
        if threading.current_thread() is not self._thread:
            self._thread.join()
        for name in ("_notify_r", "_notify_w", "_stop_r", "_stop_w"):
            fd = getattr(self, name)
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, -1)

    # -- the thread -------------------------------------------------------------------------

    def _push(self, items: list[tuple[float, bytes | Event]], events: int = 0) -> None:
        """Queue ``items`` (``events`` of them are Events, which are never dropped)."""
        with self._lock:
            room = max(self.capacity - (len(self._queue) - self._events), 0)
            data = len(items) - events
            if data > room:
                self.overflow += data - room
                kept = [it for it in items if not isinstance(it[1], Event)][:room]
                items = kept + [it for it in items if isinstance(it[1], Event)]
            self._queue.extend(items)
            self._events += events
            queued = len(self._queue) - self._events
            if queued > self.peak:
                self.peak = queued
        try:
            os.write(self._notify_w, b"x")
        except OSError:
            pass  # the pipe is full: the consumer has been told already

    def _run(self) -> None:
        transport = self.transport
        try:
            transport.connect(self._stop_r)
        except LinkOpenError as e:
            self._push([(time.time(), Event("open_failed", str(e)))], events=1)
            return
        if transport.connects_later:
            self._push([(time.time(), Event("attached"))], events=1)
        stop = self._stop_r
        items: list[tuple[float, bytes | Event]] = []
        while True:
            try:
                ready, _, _ = select.select([transport.fileno(), stop], [], [])
            except (OSError, ValueError) as e:
                self._push([(time.time(), Event("down", f"wait failed: {e}"))], events=1)
                return
            if stop in ready:
                return
            was = transport.attached
            items.clear()
            try:
                transport.drain(items)  # type: ignore[arg-type]
            except LinkDown as e:
                items.append((time.time(), Event("down", str(e))))
                self._push(items, events=1)
                return
            events = 0
            if transport.attached != was:
                items.append((time.time(), Event("attached" if transport.attached else "detached")))
                events = 1
            if items:
                self._push(items, events)
