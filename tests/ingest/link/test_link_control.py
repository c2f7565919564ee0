"""Stopping the receive loop: deadline, close() from anywhere, Ctrl-C.

"Promptly" is measured against the loop's own wake-up: idle, it wakes at least once a second
(:data:`LOOP_TICK_S`), so ending sooner than that after a close or a signal shows that the close
or the signal woke it. Everything else waits for events, with :data:`support.peers.WAIT_S` as the
failure bound.
"""

from __future__ import annotations

import signal
import threading
import time

import pytest
from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.link.link import Link, LinkConfig

from support.peers import LOCALHOST, WAIT_S, AutopilotPeer, UdpEndpoint, pump
from support.ports import free_tcp_port, free_udp_port

#: An idle receive loop wakes at least this often [s] on its own (``Link._service``).
LOOP_TICK_S = 1.0


def _idle_link() -> Link:
    return Link(LinkConfig(f"udpin:{LOCALHOST}:{free_udp_port()}"))


def _in_thread(fn) -> threading.Event:
    """Run ``fn`` on a thread; the event is set when it has returned."""
    done = threading.Event()

    def run() -> None:
        fn()
        done.set()

    threading.Thread(target=run, daemon=True).start()
    return done


def test_duration_ends_the_iterator_without_closing_the_link():
    with _idle_link() as link:
        out: dict = {}

        def consume() -> None:
            t0 = time.monotonic()
            out["got"] = list(link.messages(duration_s=0.3))
            out["elapsed"] = time.monotonic() - t0

        assert _in_thread(consume).wait(WAIT_S), "the iterator did not end at its deadline"
        assert out["got"] == [] and out["elapsed"] >= 0.3  # not before the deadline
        assert link.is_open and not link.connected  # open, no peer heard yet
        assert list(link.messages(duration_s=0.05)) == []


def test_close_from_another_thread_ends_the_iterator_promptly():
    link = _idle_link()
    link.open()
    out: dict = {}

    def consume() -> None:
        out["got"] = list(link.messages())
        out["t_end"] = time.monotonic()

    done = _in_thread(consume)
    # close while the loop waits (its first slice of waiting is under way or about to be)
    assert not done.wait(0.05)
    t_close = time.monotonic()
    link.close()
    assert done.wait(WAIT_S), "close did not end the iterator"
    assert out["got"] == []
    assert out["t_end"] - t_close < LOOP_TICK_S  # woken by the close, not by its own tick
    assert not link.is_open
    assert list(link.messages(duration_s=1.0)) == []  # closed: nothing more, at once
    with pytest.raises(RuntimeError, match="closed"):
        link.open()


def test_close_inside_the_loop_stops_after_the_current_message():
    port = free_udp_port()
    with (
        Link(LinkConfig(f"udpin:{LOCALHOST}:{port}")) as link,
        AutopilotPeer(UdpEndpoint(remote=(LOCALHOST, port)), attitude_hz=50.0),
    ):
        got = []
        for _t, msg in link.messages(duration_s=WAIT_S):
            got.append(msg)
            if len(got) == 3:
                link.close()
        assert len(got) == 3
        assert not link.is_open


def test_keyboard_interrupt_is_raised_promptly():
    with _idle_link() as link:
        main = threading.main_thread().ident
        assert main == threading.get_ident()
        fired: list[float] = []

        def interrupt() -> None:
            fired.append(time.monotonic())
            signal.pthread_kill(main, signal.SIGINT)

        interrupter = threading.Timer(0.2, interrupt)
        with pytest.raises(KeyboardInterrupt):
            interrupter.start()  # (in the block: a signal before the loop is caught too)
            for _ in link.messages(duration_s=WAIT_S):
                pass
        t_end = time.monotonic()
        interrupter.join()
        assert t_end - fired[0] < LOOP_TICK_S  # woken by the signal, not by its own tick
        # the link survives the interrupt and can be read again
        assert link.is_open
        assert list(link.messages(duration_s=0.05)) == []


def test_one_iterator_at_a_time():
    port = free_udp_port()
    endpoint = UdpEndpoint(remote=(LOCALHOST, port))
    mav = apm.MAVLink(None, srcSystem=1, srcComponent=1)
    with Link(LinkConfig(f"udpin:{LOCALHOST}:{port}", passive=True)) as link:
        inside, release = threading.Event(), threading.Event()

        def consume() -> None:
            for _ in link.messages(duration_s=WAIT_S):  # held at its first message
                inside.set()
                release.wait(WAIT_S)
                break

        t = threading.Thread(target=consume)
        t.start()
        endpoint.send(apm.MAVLink_attitude_message(1000, 0, 0, 0, 0, 0, 0).pack(mav))
        assert inside.wait(WAIT_S), "the first iterator got nothing"
        try:
            with pytest.raises(RuntimeError, match="already running"):
                next(link.messages(duration_s=0.1))
        finally:
            release.set()
            t.join()
    endpoint.close()


def test_bad_duration_is_refused():
    with _idle_link() as link, pytest.raises(ValueError, match="duration_s"):
        link.messages(duration_s=-1.0)


def test_a_gap_still_open_at_close_ends_at_the_close():
    port = free_tcp_port()  # nothing listens: the link cannot connect
    link = Link(LinkConfig(f"tcp:{LOCALHOST}:{port}", reconnect_initial_s=0.05))
    t_open = time.time()
    pump(link, lambda: bool(link.gaps), "the connect to fail")
    assert link.gaps[-1].end_unix_s is None and link.gaps[-1].duration_s is None
    t_close = time.time()
    link.close()
    gap = link.gaps[-1]
    assert t_open <= gap.start_unix_s <= t_close <= gap.end_unix_s <= time.time()
    assert gap.duration_s == gap.end_unix_s - gap.start_unix_s
