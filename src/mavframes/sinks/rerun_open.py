"""Opening a recording on its sinks, and closing it so that nothing logged is lost.

:func:`open_recording` turns the command-line choices into rerun-sdk sinks, several at once
where rerun allows (``RecordingStream.set_sinks``):

* ``rrd_path`` (``--rrd PATH``): a file, written headless. rerun-sdk's :class:`rerun.FileSink`
  encodes the recording (header, chunks, footer) but does not report a failed write, so on
  Linux it writes into a pipe and :class:`RrdWriter` copies the bytes into the file, opened
  here by :mod:`~mavframes.sinks.output_files`' rule (never replacing an existing file without
  ``overwrite``, never following a symbolic link to replace its target): a write error (disk
  full, no permission, a file too large) is seen at once, the bytes already written stay a
  readable recording, and :meth:`OpenRecording.check` raises it as one line;
* ``spawn`` (``--spawn``): start the native viewer and stream to it. On Linux without a display
  (neither ``DISPLAY`` nor ``WAYLAND_DISPLAY`` set) the viewer could not open a window: this says
  so on stderr and records to a file instead (``rrd_path``, else a timestamped file in the
  working directory) rather than hang;
* ``serve`` (``--serve``): host rerun's gRPC server (:class:`rerun.GrpcServerSink`) plus the web
  viewer, both bound to ``bind`` (127.0.0.1 by default: this machine only). rerun-sdk 0.41's
  ``serve_web_viewer`` has no bind address and listens on every interface, so the web viewer is
  started as the ``rerun`` executable shipped with rerun-sdk (``rerun --serve-web --bind``,
  which only hosts the viewer's files when given our server's URL), stopped again on close;
* ``connect_url`` (``--connect URL``): a viewer or server already running (:class:`rerun.GrpcSink`).

:class:`StopOnSignals` is the context manager around the producer loop: it installs SIGINT
and SIGTERM handlers that only *ask* the loop to stop (``guard.stop``), and on leaving (normal
end, exception or signal) flushes the recording (blocking), disconnects it - the file gets its
footer and every row logged before the signal - and restores the previous handlers.
"""

from __future__ import annotations

import collections
import os
import signal
import socket
import stat
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from types import FrameType, TracebackType
from typing import TextIO
from urllib.parse import quote, urlparse

import rerun as rr

from mavframes.errors import UserError
from mavframes.sinks import GRPC_PORT, WEB_PORT
from mavframes.sinks.output_files import open_new
from mavframes.sinks.rerun_blueprint import default_blueprint
from mavframes.sinks.rerun_memory import SERVER_MEMORY_LIMIT, batcher_config
from mavframes.text import printable

#: Seconds to wait for the flush on close, and for a started web viewer to listen.
FLUSH_TIMEOUT_S = 60.0
START_TIMEOUT_S = 10.0


class SinkError(UserError, RuntimeError):
    """A sink could not be opened or written (the message is one line, for the user)."""


#: Bytes a read from the FileSink's pipe takes at most, and the pipe's size asked for.
PIPE_BYTES = 1 << 20
#: Where a process's open descriptors are files (Linux): the FileSink opens the pipe there.
_PROC_FD = Path("/proc/self/fd")


class RrdFrames:
    """Where the messages of an ``.rrd`` byte stream end, fed as it comes.

    Rerun 0.41's stream: a 12-byte header (``RRF2``, version, options), then messages of a
    16-byte header (kind, payload length: little-endian u64) and the payload; after the end
    message (kind 0) a 32-byte footer. :attr:`end` is the offset just after the last whole
    message (or header, or footer) fed; :meth:`last_end` finds an earlier such offset. Bytes it
    cannot frame (another format) make every byte count as whole (:attr:`end` follows what is
    fed).
    """

    STREAM_HEADER = 12
    MESSAGE_HEADER = 16
    FOOTER = 32
    MAGIC = b"RRF2"
    KNOWN_KINDS = range(0, 16)

    def __init__(self) -> None:
        self.end = 0
        #: the ends of the whole messages fed, from the oldest not yet forgotten (:meth:`forget`)
        self._ends: collections.deque[int] = collections.deque()
        self._at = 0
        self._head = bytearray()
        self._want = self.STREAM_HEADER
        self._part = "stream"  # stream header, message header, payload, footer or raw
        self._left = 0
        self._kind = -1

    def feed(self, buf: bytes) -> None:
        view = memoryview(buf)
        while view:
            if self._part == "raw":
                self._at += len(view)
                self._mark()
                return
            if self._part == "payload":
                take = min(self._left, len(view))
                view, self._left, self._at = view[take:], self._left - take, self._at + take
                if self._left == 0:
                    self._done_message()
                continue
            take = min(self._want - len(self._head), len(view))
            self._head += view[:take]
            view, self._at = view[take:], self._at + take
            if len(self._head) < self._want:
                continue
            head = bytes(self._head)
            self._head.clear()
            if self._part == "stream":
                if not head.startswith(self.MAGIC):
                    self._raw()
                    continue
                self._mark()
                self._part, self._want = "header", self.MESSAGE_HEADER
            elif self._part == "header":
                self._kind, self._left = struct.unpack("<QQ", head)
                if self._kind not in self.KNOWN_KINDS:
                    self._raw()
                    continue
                self._part = "payload"
                if self._left == 0:
                    self._done_message()
            else:  # the footer: a next stream may follow
                self._mark()
                self._part, self._want = "stream", self.STREAM_HEADER

    def _mark(self) -> None:
        self.end = self._at
        self._ends.append(self._at)

    def last_end(self, offset: int) -> int:
        """The end of the last whole message at or before ``offset`` (0 if none is known)."""
        best = 0
        for end in self._ends:
            if end > offset:
                break
            best = end
        return best

    def forget(self, offset: int) -> None:
        """Drop the message ends before ``offset`` (kept: the last one at or before it)."""
        while len(self._ends) > 1 and self._ends[1] <= offset:
            self._ends.popleft()

    def _done_message(self) -> None:
        self._mark()
        if self._kind == 0:
            self._part, self._want = "footer", self.FOOTER
        else:
            self._part, self._want = "header", self.MESSAGE_HEADER

    def _raw(self) -> None:
        self._part = "raw"
        self._mark()


class RrdWriter:
    """The ``.rrd`` file of a recording, written here so that every write error is seen.

    rerun-sdk's :class:`rerun.FileSink` is given the write end of a pipe (``/proc/self/fd/N``,
    opened when the sinks are set); a thread copies what comes out of it into ``path``. The
    bytes are exactly the FileSink's (the same header, chunks and footer). The first
    ``OSError`` of a write is kept in :attr:`error` and passed to ``on_error``; the pipe is then
    drained and dropped, so the recording never blocks, and the file keeps what was written
    before (a recording without its footer, as after SIGKILL, which rerun reads). Without
    ``/proc`` (not Linux) the FileSink writes the file itself and errors go unseen
    (:attr:`detects_errors` is False).

    Raises :class:`SinkError` (one line) if ``path`` cannot be opened (see
    :func:`~mavframes.sinks.output_files.open_new`).
    """

    def __init__(self, path: Path, overwrite: bool = False) -> None:
        self.path = path
        self.error: OSError | None = None
        self.on_error: Callable[[OSError], None] | None = None
        self.written = 0
        self._frames = RrdFrames()  # where the messages copied end
        self._read_fd = self._write_fd = -1
        self._thread: threading.Thread | None = None
        try:
            self._fd = open_new(path, overwrite)
        except FileExistsError:
            raise SinkError(f"{path} is already there; give --overwrite to replace it") from None
        except OSError as e:
            raise SinkError(f"cannot record to {path}: {e.strerror or e}") from None
        self.detects_errors = _PROC_FD.is_dir()
        if not self.detects_errors:
            os.close(self._fd)
            self._fd = -1
            return
        self._read_fd, self._write_fd = os.pipe()
        try:
            import fcntl

            fcntl.fcntl(self._write_fd, getattr(fcntl, "F_SETPIPE_SZ", 1031), PIPE_BYTES)
        except OSError:
            pass  # the default pipe size only means more wake-ups
        self._thread = threading.Thread(target=self._copy, name="rrd-writer", daemon=True)
        self._thread.start()

    def sink(self, footer: bool = True) -> rr.FileSink:
        """The FileSink to give the recording (opens the pipe, or the file, when set).

        ``footer=False``: no footer at the close, so rerun-sdk keeps no index entry per chunk in
        memory (:mod:`~mavframes.sinks.rerun_memory`); rerun reads the file all the same."""
        if not self.detects_errors:
            return rr.FileSink(str(self.path), write_footer=footer)
        return rr.FileSink(str(_PROC_FD / str(self._write_fd)), write_footer=footer)

    def attached(self) -> None:
        """Call once the sinks are set: the FileSink holds the pipe's write end now, so ours is
        closed (its end of file is then the FileSink's)."""
        if self._write_fd >= 0:
            os.close(self._write_fd)
            self._write_fd = -1

    def _copy(self) -> None:
        frames = self._frames
        pending = bytearray()  # read, not yet a whole message
        while True:
            try:
                buf = os.read(self._read_fd, PIPE_BYTES)
            except InterruptedError:
                continue
            if self.error is not None:
                if not buf:
                    return
                continue  # drained and dropped: the recording must never block
            try:
                if buf:
                    frames.feed(buf)
                    if not pending and frames.end - self.written == len(buf):
                        self._write(buf)  # whole messages, as they mostly come: no copy
                        continue
                    pending += buf
                # whole messages only: the file always ends where a message ends (SIGKILL too)
                upto = len(pending) if not buf else frames.end - self.written
                if upto > 0:
                    self._write(bytes(pending[:upto]))
                    del pending[:upto]
            except Exception as e:  # never leave the pipe unread: the recording would block
                self._failed(e if isinstance(e, OSError) else OSError(f"{type(e).__name__}: {e}"))
            if not buf:
                return

    def _write(self, data: bytes) -> None:
        """Write ``data`` (whole messages); on an error keep every whole message written."""
        done = 0
        try:
            while done < len(data):
                done += os.write(self._fd, data[done:] if done else data)
        except OSError as e:
            # drop only the message cut short: what is kept ends on the last whole message
            kept = max(self._frames.last_end(self.written + done), self.written)
            try:
                if stat.S_ISREG(os.fstat(self._fd).st_mode):
                    os.ftruncate(self._fd, kept)
                    self.written = kept
            except OSError:
                pass
            self._failed(e)
            return
        self.written += len(data)
        self._frames.forget(self.written)

    def _failed(self, e: OSError) -> None:
        if self.error is None:
            self.error = e
            if self.on_error is not None:
                self.on_error(e)

    def close(self, timeout_s: float = FLUSH_TIMEOUT_S) -> None:
        """After the recording is disconnected: wait for the last bytes, sync and close."""
        self.attached()
        if self._thread is not None:
            self._thread.join(timeout=timeout_s)
            if self._thread.is_alive() and self.error is None:
                self.error = TimeoutError(f"the recording did not end in {timeout_s:g} s")
        if self._fd >= 0:
            try:
                if self.error is None and stat.S_ISREG(os.fstat(self._fd).st_mode):
                    os.fsync(self._fd)
            except OSError as e:
                self.error = e
            finally:
                os.close(self._fd)
                self._fd = -1
        if self._read_fd >= 0 and (self._thread is None or not self._thread.is_alive()):
            os.close(self._read_fd)
            self._read_fd = -1


def has_display(environ: dict[str, str] | None = None, platform: str = sys.platform) -> bool:
    """Whether a native viewer window could open: on Linux, DISPLAY or WAYLAND_DISPLAY is set."""
    env = os.environ if environ is None else environ
    if platform.startswith("linux"):
        return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))
    return True


def rerun_executable() -> Path:
    """The native ``rerun`` executable shipped with rerun-sdk (not the Python wrapper script)."""
    import rerun_cli  # part of the rerun-sdk wheel

    exe = Path(rerun_cli.__file__).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if not exe.is_file():
        raise SinkError(f"the rerun executable is missing from rerun-sdk (looked for {exe})")
    return exe


def _loopback(host: str) -> str:
    """The address to reach a server bound to ``host`` from this machine."""
    return "127.0.0.1" if host in ("0.0.0.0", "", "::") else host


def _url_host(host: str) -> str:
    return f"[{host}]" if ":" in host else host


def _check_free(host: str, port: int, what: str) -> None:
    """Raise :class:`SinkError` if ``host:port`` cannot be listened on (rerun-sdk would only log
    an error from its server thread and carry on)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError as e:
            raise SinkError(f"cannot serve the {what} on {host}:{port}: {e.strerror}") from e


def _check_reachable(url: str) -> None:
    """Raise :class:`SinkError` unless something accepts TCP connections at ``url``'s host:port.

    rerun-sdk would connect in the background and only fail at the final flush.
    """
    parsed = urlparse(url)
    if parsed.scheme not in ("rerun", "rerun+http", "rerun+https") or parsed.port is None:
        raise SinkError(f"not a Rerun URL: {url} (e.g. rerun+http://127.0.0.1:9876/proxy)")
    try:
        with socket.create_connection((parsed.hostname, parsed.port), timeout=2.0):
            pass
    except OSError as e:
        raise SinkError(f"no Rerun viewer or server at {url}: {e.strerror or e}") from e


def _wait_listening(host: str, port: int, proc: subprocess.Popen, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        try:
            with socket.create_connection((_loopback(host), port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


@dataclass
class OpenRecording:
    """A recording and the sinks it streams to (see :func:`open_recording`)."""

    rec: rr.RecordingStream
    rrd_path: Path | None = None  # the file being written (explicit or the spawn fallback)
    grpc_url: str | None = None  # --serve: what viewers connect to
    web_url: str | None = None  # --serve: what a browser opens
    viewer_url: str | None = None  # --spawn / --connect: where the data goes
    children: list[subprocess.Popen] = field(default_factory=list)  # started here, stopped on close
    writer: RrdWriter | None = None  # the .rrd file, written here (see RrdWriter)
    closed: bool = False

    @property
    def failure(self) -> OSError | None:
        """The write error of the ``.rrd`` file, if one happened (the run should stop)."""
        return self.writer.error if self.writer is not None else None

    def on_failure(self, callback: Callable[[], None]) -> None:
        """Call ``callback`` (from the writer's thread) when the ``.rrd`` file fails to be
        written, or at once if it already has."""
        if self.writer is not None:
            self.writer.on_error = lambda e: callback()
            if self.writer.error is not None:
                callback()

    def check(self) -> None:
        """Raise :class:`SinkError` (one line) if writing the ``.rrd`` file failed."""
        e = self.failure
        if e is not None:
            n = self.writer.written if self.writer is not None else 0
            kept = f"the recording up to then is kept ({n} bytes)" if n else "nothing recorded"
            raise SinkError(f"cannot write {self.rrd_path}: {e.strerror or e}; {kept}")

    def close(self, timeout_s: float = FLUSH_TIMEOUT_S) -> None:
        """Flush (blocking), disconnect every sink and stop what was started here. Idempotent.

        Raises :class:`SinkError` if the flush failed (e.g. a viewer went away); the other
        sinks are closed all the same.
        """
        if self.closed:
            return
        self.closed = True
        try:
            self.rec.flush(timeout_sec=timeout_s)
        except RuntimeError as e:
            raise SinkError(f"the recording could not be flushed to every sink: {e}") from e
        finally:
            self.rec.disconnect()
            if self.writer is not None:
                self.writer.close(timeout_s)
            for proc in self.children:
                if proc.poll() is None:
                    proc.terminate()
                    try:
                        proc.wait(timeout=5.0)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait()

    def __enter__(self) -> OpenRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _fallback_rrd(app_id: str) -> Path:
    return Path.cwd() / f"{app_id}-{datetime.now().strftime('%Y%m%d-%H%M%S')}.rrd"


def open_recording(
    app_id: str,
    rrd_path: str | Path | None = None,
    spawn: bool = False,
    serve: bool = False,
    bind: str = "127.0.0.1",
    connect_url: str | None = None,
    *,
    grpc_port: int = GRPC_PORT,
    web_port: int | None = WEB_PORT,
    spawn_port: int = GRPC_PORT,
    recording_id: str | None = None,
    send_blueprint: bool = False,
    spawn_fallback_rrd: str | Path | None = None,
    overwrite: bool = False,
    footer: bool = True,
    stderr: TextIO | None = None,
) -> OpenRecording:
    """A new recording streaming to every sink asked for.

    Parameters
    ----------
    app_id
        Rerun application id (recordings of one id share their blueprint in the viewer).
    rrd_path
        Write an ``.rrd`` file (headless).
    spawn
        Start the native viewer (on ``spawn_port``) and stream to it; without a display, say so
        on ``stderr`` and record to ``rrd_path``, else ``spawn_fallback_rrd`` (e.g. the log's
        name), else ``<app_id>-<date>-<time>.rrd`` instead.
    serve
        Host the gRPC server on ``bind:grpc_port`` and the web viewer on ``bind:web_port``
        (``web_port=None``: the gRPC server only).
    bind
        Address the servers listen on; ``"0.0.0.0"`` opens them to the network.
    connect_url
        Stream to a running viewer or server, e.g. ``rerun+http://127.0.0.1:9876/proxy``.
    recording_id
        Rerun recording id (several processes logging one recording share it); random if None.
    send_blueprint
        Send the default layout without vehicles at once (the loggers send it with theirs
        anyway; this only gives a viewer the layout before the first sample).
    overwrite
        Replace a file (or symbolic link) already at the ``.rrd`` path; without it such a path
        is refused (:mod:`~mavframes.sinks.output_files`).
    footer
        Close the ``.rrd`` with rerun's footer (a manifest of every chunk, for fast random
        access). A live run passes False: the footer's index would grow in memory with every
        chunk of a flight of unknown length (``rerun rrd optimize`` adds one afterwards).

    Raises
    ------
    SinkError
        No sink was asked for, or one could not be opened (a one-line reason).
    """
    err = sys.stderr if stderr is None else stderr
    if not (rrd_path or spawn or serve or connect_url):
        raise SinkError("no Rerun sink: give an .rrd path, spawn, serve or a connect URL")
    viewer = bool((spawn and has_display()) or serve or connect_url)  # else files only
    rec = rr.RecordingStream(
        app_id, recording_id=recording_id, batcher_config=batcher_config(viewer)
    )
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    opened = OpenRecording(rec=rec, rrd_path=Path(rrd_path) if rrd_path else None)
    sinks: list[rr.FileSink | rr.GrpcSink | rr.GrpcServerSink] = []
    try:
        if spawn:
            if has_display():
                try:
                    rr.spawn(port=spawn_port, connect=False, hide_welcome_screen=True)
                except Exception as e:  # the viewer's own error, one line
                    raise SinkError(f"cannot start the Rerun viewer: {e}") from e
                opened.viewer_url = f"rerun+http://127.0.0.1:{spawn_port}/proxy"
                sinks.append(rr.GrpcSink(opened.viewer_url))
            else:
                if opened.rrd_path is None:
                    opened.rrd_path = (
                        Path(spawn_fallback_rrd) if spawn_fallback_rrd else _fallback_rrd(app_id)
                    )
                print(
                    "mavframes: no display (DISPLAY and WAYLAND_DISPLAY are unset): not starting "
                    f"the Rerun viewer; recording to {printable(str(opened.rrd_path))} instead",
                    file=err,
                )
        if connect_url:
            _check_reachable(connect_url)
            try:
                sinks.append(rr.GrpcSink(connect_url))
            except Exception as e:
                raise SinkError(f"cannot connect to {connect_url}: {e}") from e
            opened.viewer_url = connect_url
        if serve:
            _check_free(bind, grpc_port, "gRPC server")
            if web_port is not None:
                _check_free(bind, web_port, "web viewer")
            try:
                server = rr.GrpcServerSink(
                    bind_ip=bind, port=grpc_port, server_memory_limit=SERVER_MEMORY_LIMIT
                )
            except Exception as e:
                raise SinkError(f"cannot serve gRPC on {bind}:{grpc_port}: {e}") from e
            sinks.append(server)
            opened.grpc_url = f"rerun+http://{_url_host(_loopback(bind))}:{grpc_port}/proxy"
        if opened.rrd_path is not None:  # last: a sink refused above leaves no file behind
            opened.writer = RrdWriter(opened.rrd_path, overwrite)
            sinks.append(opened.writer.sink(footer))
        try:
            rec.set_sinks(*sinks)
        except Exception as e:
            raise SinkError(f"cannot open the Rerun sinks: {e}") from e
        if opened.writer is not None:
            opened.writer.attached()
        if serve and web_port is not None:
            _start_web_viewer(opened, bind, web_port)
        if send_blueprint:
            rec.send_blueprint(default_blueprint(()), make_active=True, make_default=True)
    except BaseException:
        opened.close(timeout_s=1.0)
        raise
    return opened


def _start_web_viewer(opened: OpenRecording, bind: str, web_port: int) -> None:
    """Host the web viewer's files on ``bind:web_port`` with the rerun executable."""
    assert opened.grpc_url is not None
    cmd = [
        str(rerun_executable()),
        "--serve-web",
        "--bind",
        bind,
        "--web-viewer-port",
        str(web_port),
        opened.grpc_url,
    ]
    proc = subprocess.Popen(
        cmd,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env={**os.environ, "RERUN_APP_ONLY": "true"},
    )
    opened.children.append(proc)
    if not _wait_listening(bind, web_port, proc, START_TIMEOUT_S):
        raise SinkError(f"the web viewer did not start on {bind}:{web_port}")
    host = _url_host(_loopback(bind))
    opened.web_url = f"http://{host}:{web_port}/?url={quote(opened.grpc_url, safe='')}"


class StopOnSignals:
    """Context manager around a producer loop: stop on SIGINT/SIGTERM, then flush and close.

    ``with StopOnSignals(opened) as guard:`` installs handlers for ``signals`` (main thread
    only; elsewhere none are installed) that set :attr:`stop` and record :attr:`signum` (a
    write error of the ``.rrd`` file sets :attr:`stop` too, see :meth:`OpenRecording.check`); the
    loop checks ``guard.stop.is_set()`` between samples (a loop blocked in a read should use
    a timeout). A second signal raises :class:`KeyboardInterrupt` to break out of a stuck loop.
    On leaving, whatever the reason, ``before_close`` runs (e.g. a buffering
    :meth:`~mavframes.sinks.rerun_live.LiveLogger.flush`), the recording is flushed (blocking)
    and closed and the previous handlers come back.
    """

    def __init__(
        self,
        opened: OpenRecording,
        signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM),
        before_close: Callable[[], None] | None = None,
    ) -> None:
        self.opened = opened
        self.signals = signals
        self.before_close = before_close
        self.stop = threading.Event()
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    @property
    def rec(self) -> rr.RecordingStream:
        return self.opened.rec

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.stop.is_set():
            raise KeyboardInterrupt(f"second signal {signal.Signals(signum).name}")
        self.signum = signum
        self.stop.set()

    def __enter__(self) -> StopOnSignals:
        self.catch(self.signals)
        self.opened.on_failure(self.stop.set)  # a failing .rrd file ends the run, as a signal
        return self

    def catch(self, signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)) -> None:
        """Install the handlers for ``signals`` not caught yet (main thread only): e.g. for a
        guard entered with none, whose loop begins later (see
        :func:`~mavframes.sinks.record.record_flight`)."""
        if threading.current_thread() is threading.main_thread():
            for s in signals:
                if s not in self._previous:
                    self._previous[s] = signal.signal(s, self._handle)

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        try:
            if self.before_close is not None:
                self.before_close()
        finally:
            try:
                self.opened.close()
            finally:
                self._restore()

    def _restore(self) -> None:
        for s, handler in self._previous.items():
            signal.signal(s, handler)  # type: ignore[arg-type]
        self._previous.clear()
