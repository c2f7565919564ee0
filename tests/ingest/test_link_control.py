"""Stopping the receive loop: deadline, close() from anywhere, Ctrl-C."""

from __future__ import annotations

import signal
import socket
import threading
import time

import pytest

from mavframes.ingest.link import Link, LinkConfig

from peers import LOCALHOST, AutopilotPeer, UdpEndpoint, free_port


def _idle_link() -> Link:
    return Link(LinkConfig(f"udpin:{LOCALHOST}:{free_port()}"))


def test_duration_ends_the_iterator_without_closing_the_link():
    with _idle_link() as link:
        t0 = time.monotonic()
        assert list(link.messages(duration_s=0.3)) == []
        elapsed = time.monotonic() - t0
        assert 0.3 <= elapsed < 0.45
        assert link.is_open and not link.connected  # open, no peer heard yet
        assert list(link.messages(duration_s=0.05)) == []


def test_close_from_another_thread_ends_the_iterator_promptly():
    link = _idle_link()
    link.open()
    closer = threading.Timer(0.2, link.close)
    closer.start()
    t0 = time.monotonic()
    assert list(link.messages()) == []
    assert time.monotonic() - t0 < 0.35
    closer.join()
    assert not link.is_open
    assert list(link.messages(duration_s=1.0)) == []  # closed: nothing more, at once
    with pytest.raises(RuntimeError, match="closed"):
        link.open()


def test_close_inside_the_loop_stops_after_the_current_message():
    port = free_port()
    with (
        Link(LinkConfig(f"udpin:{LOCALHOST}:{port}")) as link,
        AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), attitude_hz=50.0),
    ):
        got = []
        for _t, msg in link.messages(duration_s=2.0):
            got.append(msg)
            if len(got) == 3:
                link.close()
        assert len(got) == 3
        assert not link.is_open


def test_keyboard_interrupt_is_raised_promptly():
    with _idle_link() as link:
        main = threading.main_thread().ident
        assert main == threading.get_ident()
        interrupter = threading.Timer(0.2, signal.pthread_kill, (main, signal.SIGINT))
        t0 = time.monotonic()
        interrupter.start()
        with pytest.raises(KeyboardInterrupt):
            for _ in link.messages(duration_s=5.0):
                pass
        assert time.monotonic() - t0 < 0.4
        interrupter.join()
        # the link survives the interrupt and can be read again
        assert link.is_open
        assert list(link.messages(duration_s=0.05)) == []


def test_one_iterator_at_a_time():
    with _idle_link() as link:
        first = link.messages(duration_s=0.5)
        started = threading.Event()

        def consume() -> None:
            started.set()
            list(first)

        t = threading.Thread(target=consume)
        t.start()
        started.wait()
        time.sleep(0.05)
        with pytest.raises(RuntimeError, match="already running"):
            next(link.messages(duration_s=0.1))
        t.join()


def test_bad_duration_is_refused():
    with _idle_link() as link, pytest.raises(ValueError, match="duration_s"):
        link.messages(duration_s=-1.0)


def test_a_gap_still_open_at_close_ends_at_the_close():
    port = free_port(socket.SOCK_STREAM)  # nothing listens: the link cannot connect
    link = Link(LinkConfig(f"tcp:{LOCALHOST}:{port}", reconnect_initial_s=0.05))
    list(link.messages(duration_s=0.2))
    assert link.gaps[-1].end_unix_s is None and link.gaps[-1].duration_s is None
    t_close = time.time()
    link.close()
    gap = link.gaps[-1]
    assert t_close <= gap.end_unix_s <= time.time()
    assert gap.duration_s == pytest.approx(0.2, abs=0.1)
