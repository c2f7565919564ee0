"""How a command ends when it is stopped from outside: a signal, or a reader of its stdout gone.

* The file commands (:data:`FILE_COMMANDS`) end on SIGINT or SIGTERM with exit status 128 + the
  signal's number (130, 143), as the shell reports a process a signal ended, after their
  ``finally`` blocks have finalized or removed what they were writing: both signals raise
  :class:`KeyboardInterrupt` (SIGTERM would otherwise end the process with no clean-up at all).
* ``live`` and ``demo`` keep their own handlers
  (:class:`~mavframes.sinks.rerun_open.StopOnSignals`): a signal is their normal end, exit
  status 0 once the outputs are final.
* A closed stdout (``mavframes info LOG | head -1``) ends any command quietly: nothing on
  stderr, exit status 141 (128 + SIGPIPE).
"""

from __future__ import annotations

import functools
import os
import select
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import typer

#: The commands that read logs into files or reports and end with 130/143 on a signal.
FILE_COMMANDS = frozenset({"info", "export", "replay", "batch"})

#: Exit status of a command whose stdout was closed by its reader (128 + SIGPIPE).
CLOSED_STDOUT = 128 + signal.SIGPIPE


class Interrupted(KeyboardInterrupt):
    """A run ended by ``signum`` (SIGINT or SIGTERM) after its outputs were finalized, raised
    where a handler of its own took the signal (a paced replay)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


@contextmanager
def _signals_interrupt() -> Iterator[list[int]]:
    """SIGINT and SIGTERM raise :class:`KeyboardInterrupt` in the main thread (their numbers
    kept in the list given); the previous handlers come back after."""
    received: list[int] = []

    def handle(signum: int, frame: Any) -> None:
        received.append(signum)
        raise KeyboardInterrupt(signal.Signals(signum).name)

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for s in (signal.SIGINT, signal.SIGTERM):
            previous[s] = signal.signal(s, handle)
    try:
        yield received
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _stdout_closed() -> bool:
    """Whether the reader of stdout is gone (a pipe whose read end is closed reports POLLERR)."""
    try:
        poll = select.poll()
        poll.register(sys.__stdout__.fileno(), select.POLLOUT)
        return any(ev & select.POLLERR for _, ev in poll.poll(0))
    except (AttributeError, OSError, ValueError):
        return False


def _quiet_stdout() -> None:
    """Send what is left of stdout to /dev/null, so the flush at exit raises nothing."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.__stdout__.fileno())
    os.close(devnull)


def _flushed(result: Any) -> Any:
    """``result``, once what the command printed is out of Python's buffer (a closed stdout
    found here rather than at the interpreter's exit)."""
    sys.stdout.flush()
    return result


def ending(name: str, command: Callable[..., Any]) -> Callable[..., Any]:
    """``command`` (the function of ``mavframes NAME``) ending as the module docstring says."""
    file_command = name in FILE_COMMANDS

    @functools.wraps(command)
    def run(*args: Any, **kwargs: Any) -> Any:
        try:
            if not file_command:
                return _flushed(command(*args, **kwargs))
            with _signals_interrupt() as received:
                try:
                    return _flushed(command(*args, **kwargs))
                except KeyboardInterrupt as e:
                    signum = getattr(e, "signum", None) or (received or [signal.SIGINT])[-1]
            raise typer.Exit(128 + signum)  # said on stderr by mavframes.cli.main
        except BrokenPipeError:
            if not _stdout_closed():
                raise
            _quiet_stdout()
            raise typer.Exit(CLOSED_STDOUT) from None

    return run
