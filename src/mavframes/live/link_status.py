"""The live status line: the link's rate and every loss counter, on stderr and in the recording.

Every :data:`STATUS_PERIOD_S` while the messages pass (:meth:`LinkStatus.watch`) and once at the
end, a line of the link's rate and its losses (and the vehicles the monitor refused, ignored or
expired) goes to ``say`` (the command line's stderr) and into the recording (``link/``, see
:mod:`mavframes.sinks.rerun_link`); :meth:`LinkStatus.metadata` gives the same counters for the
export's metadata.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any

from mavframes.sinks.rerun_link import log_link_status

if TYPE_CHECKING:
    import rerun as rr

    from mavframes.ingest.link.link import Link
    from mavframes.live.session import LiveSession

#: Seconds between two status lines (stderr and the recording).
STATUS_PERIOD_S = 5.0


class LinkStatus:
    """The live status line: rate and every loss counter, on stderr and in the recording."""

    def __init__(
        self, link: Link, session: LiveSession, rec: rr.RecordingStream, say: Callable[[str], None]
    ) -> None:
        self.link = link
        self.session = session
        self.rec = rec
        self.say = say
        self._next_s = 0.0
        self._count = 0
        self._last_lost = 0
        self._t0: float | None = None

    def watch(self, messages: Iterable[tuple[float, Any]]) -> Iterator[tuple[float, Any]]:
        """Pass ``messages`` through, reporting every :data:`STATUS_PERIOD_S` and at the end."""
        t = 0.0
        try:
            for t, msg in messages:
                self._count += 1
                if t >= self._next_s:
                    self.report(t)
                yield t, msg
        finally:
            self.report(t or None, final=True)

    def report(self, t: float | None, final: bool = False) -> None:
        """The status line at ``t`` [s, Unix] (None: now), on ``say`` and in the recording."""
        now = time.time() if t is None else t
        if self._t0 is None:
            self._t0, self._next_s = now, now + STATUS_PERIOD_S
            return
        if not final:
            self._next_s = now + STATUS_PERIOD_S
        s = self.link.refresh_stats()
        rate = self._count / max(now - self._t0, 1e-9)
        text = f"link: {rate:.0f} msg/s; {s.summary()}" + self.vehicles_text()
        lost = s.lost + s.bad_signature + s.unsigned_rejected
        warn = lost > self._last_lost
        self._last_lost = lost
        self.say(text)
        # The last line may come after the recording was closed: rerun drops what is logged to
        # a disconnected recording, so there is nothing to catch.
        log_link_status(self.rec, now, self.losses(), text, warn)

    def vehicles_text(self) -> str:
        """What the monitor refused, ignored and expired ("" if nothing)."""
        m = self.session.monitor
        if not (m.ignored_messages or m.refused_vehicles or m.expired_vehicles):
            return ""
        return (
            f"; {len(m.refused_vehicles)} vehicles refused (--max-vehicles {m.max_vehicles}),"
            f" {m.ignored_messages} messages of no vehicle ignored,"
            f" {m.expired_vehicles} vehicles expired"
        )

    def losses(self) -> dict[str, int]:
        """Every loss counter: the link's and the monitor's."""
        s = self.link.refresh_stats()
        m = self.session.monitor
        return {
            **s.losses(),
            "ignored_messages": m.ignored_messages,
            "refused_vehicles": len(m.refused_vehicles),
        }

    def metadata(self) -> dict[str, str]:
        """The export's metadata: the link and every loss counter, as JSON."""
        s = self.link.refresh_stats()
        return {
            "mavframes.link": json.dumps(
                {
                    "connection": self.link.config.connection,
                    "received": s.received,
                    "datagrams": s.datagrams,
                    "rcvbuf_bytes": s.rcvbuf_bytes,
                    "unread_at_close": s.unread_at_close,
                    "signed_frames": s.signed_frames,
                    "unsigned_frames": s.unsigned_frames,
                    "losses": self.losses(),
                    "seq_lost_by_sender": {
                        f"{k[0]}/{k[1]}": v for k, v in self.link.seq_lost_by_sender.items()
                    },
                    "gaps": [
                        {
                            "kind": g.kind,
                            "start_unix_s": g.start_unix_s,
                            "end_unix_s": g.end_unix_s,
                            "reason": g.reason,
                        }
                        for g in self.link.gaps
                    ],  # fmt: skip
                }
            )
        }
