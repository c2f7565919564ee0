"""The live status line over a real UDP link: on ``say`` every period and at the end, in the
recording (``link/status``, ``link/losses/...``), and harmless once the recording is closed."""

from __future__ import annotations

import socket

from mavframes.config import Config
from mavframes.ingest.link.link import Link, LinkConfig
from mavframes.live.link_status import STATUS_PERIOD_S, LinkStatus
from mavframes.live.session import LiveSession
from mavframes.sinks.rerun_open import open_recording

from support.rrd import Recording


def test_the_status_goes_to_say_and_the_recording_and_a_last_line_after_the_close(tmp_path):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    link = Link(LinkConfig(f"udpin:127.0.0.1:{sock.getsockname()[1]}"), bound=sock)
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "live.rrd")
    lines: list[str] = []
    with link:
        status = LinkStatus(link, LiveSession(opened, Config()), opened.rec, say=lines.append)
        t0 = 1.7e9
        times = [t0 + k * STATUS_PERIOD_S / 2 for k in range(5)]  # 0, 2.5, 5, 7.5, 10 s
        passed = list(status.watch((t, None) for t in times))
        assert [t for t, _ in passed] == times
        # the first message starts the clock; a line at 5 s, one at 10 s, and the last one
        assert len(lines) == 3 and all(x.startswith("link: ") for x in lines), lines
        opened.close()
        status.report(None, final=True)  # the recording is closed: dropped, nothing raised
        assert len(lines) == 4
    rec = Recording(tmp_path / "live.rrd")
    texts = [cell[0] for cell in rec.column("/link/status", "TextLog:text").cells]
    assert len(texts) == 3 and texts == lines[:3]  # the line after the close is not in it
    assert "/link/losses/bad_crc" in rec.entities
