"""Waiting on real processes and sockets by their own signals, never by the clock.

A started process's stderr is read line by line on a thread, so a test waits for the line
that says the process is ready ("listening on ...", "serving ...") with a generous deadline
that only bounds a failure. Socket probes wait for a port to be bound or to accept.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable

#: The longest a test waits for a readiness signal before failing [s] (a bound, not a pace).
READY_TIMEOUT_S = 90.0


class Running:
    """A started process whose stdout and stderr are collected on threads."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.proc = proc
        self.err_lines: list[str] = []
        self.out_lines: list[str] = []
        self._changed = threading.Condition()
        self._readers = [
            threading.Thread(target=self._read, args=(proc.stderr, self.err_lines), daemon=True),
            threading.Thread(target=self._read, args=(proc.stdout, self.out_lines), daemon=True),
        ]
        for r in self._readers:
            r.start()

    def _read(self, stream, lines: list[str]) -> None:
        for line in stream:
            with self._changed:
                lines.append(line)
                self._changed.notify_all()
        with self._changed:
            self._changed.notify_all()

    def wait_for(self, text: str, timeout_s: float = READY_TIMEOUT_S, stdout: bool = False) -> str:
        """The first stderr line (``stdout``: stdout line) holding ``text``; fails if the
        process ends without one."""
        deadline = time.monotonic() + timeout_s
        lines, reader = (self.out_lines, 1) if stdout else (self.err_lines, 0)
        with self._changed:
            while True:
                for line in lines:
                    if text in line:
                        return line
                left = deadline - time.monotonic()
                ended = not self._readers[reader].is_alive()  # closed: the process ended
                if ended or left <= 0:
                    raise AssertionError(
                        f"no line with {text!r}; stdout: {self.out_lines}, stderr: {self.err_lines}"
                    )
                self._changed.wait(min(left, 1.0))

    def signal(self, sig: int = signal.SIGINT) -> None:
        self.proc.send_signal(sig)

    def finish(self, timeout_s: float = READY_TIMEOUT_S) -> tuple[str, str]:
        """Wait for the process to end; its whole stdout and stderr."""
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for r in self._readers:
            r.join(timeout=10)
        return "".join(self.out_lines), "".join(self.err_lines)

    @property
    def returncode(self) -> int | None:
        return self.proc.returncode


def wait_until(
    condition: Callable[[], bool], what: str, timeout_s: float = READY_TIMEOUT_S, poll_s=0.05
) -> None:
    """Poll ``condition`` (a probe of state, not of time) until true; fail after the deadline."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(poll_s)


def accepts(port: int, host: str = "127.0.0.1") -> bool:
    """Whether something accepts TCP connections on ``host:port``."""
    with socket.socket() as s:
        return s.connect_ex((host, port)) == 0


def bound(port: int, kind: int = socket.SOCK_DGRAM, host: str = "127.0.0.1") -> bool:
    """Whether ``host:port`` is bound (a TCP socket listening on it): the probe for a listener
    that must not be connected to, e.g. a UDP ``udpin`` or a TCP server that treats a probe as a
    client. It reads the kernel's socket table and binds nothing, so it cannot take the port
    from the listener it waits for."""
    import psutil

    for c in psutil.net_connections("tcp4" if kind == socket.SOCK_STREAM else "udp4"):
        if c.laddr and c.laddr.port == port and c.laddr.ip in (host, "0.0.0.0"):
            if kind != socket.SOCK_STREAM or c.status == psutil.CONN_LISTEN:
                return True
    return False
