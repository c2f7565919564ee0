"""Opening sinks for real: files, the no-display fallback of --spawn, --serve, --connect.

Servers and receivers are real processes on 127.0.0.1 (the rerun executable that ships with
rerun-sdk, saving what it receives); every process started here is stopped by its PID.
"""

from __future__ import annotations

import io
import os
import socket
import subprocess
import time
import urllib.request
from pathlib import Path

import psutil
import pytest

from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_open import (
    SinkError,
    has_display,
    open_recording,
    rerun_executable,
)
from mavframes.sinks.rerun_scene import paths

from support.ports import free_tcp_port
from support.proc import accepts, wait_until
from support.rrd import rows_saved


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [str(rerun_executable()), *args],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=log.open("w"),
        env={**os.environ, "RERUN_APP_ONLY": "true"},
    )


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(2)  # SIGINT: the receiver finishes its file
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _wait_port(port: int) -> None:
    wait_until(lambda: accepts(port), f"a listener on 127.0.0.1:{port}")


def _listen_addresses(pid: int) -> dict[int, str]:
    """Port -> address of every TCP socket a process (or its children) listens on."""
    procs = [psutil.Process(pid), *psutil.Process(pid).children(recursive=True)]
    out = {}
    for p in procs:
        for c in p.net_connections(kind="tcp"):
            if c.status == psutil.CONN_LISTEN:
                out[c.laddr.port] = c.laddr.ip
    return out


def _body_rows(rec, key: str = "sys1_comp1") -> int:
    return len(rec.column(paths(key).frame_paths["body"], "Transform3D:quaternion"))


def test_no_sink_is_a_clear_error():
    with pytest.raises(SinkError, match="no Rerun sink"):
        open_recording("mavframes-test")


def test_rrd_file(tmp_path, flight1, read_rrd):
    path = tmp_path / "f.rrd"
    with open_recording("mavframes-test", rrd_path=path) as opened:
        assert opened.rrd_path == path and opened.grpc_url is None
        log_columns(opened.rec, [flight1[0]])
    assert opened.closed
    assert _body_rows(read_rrd(path)) == len(flight1[0])


@pytest.mark.parametrize(
    ("env", "platform", "expected"),
    [
        ({}, "linux", False),
        ({"DISPLAY": ":0"}, "linux", True),
        ({"WAYLAND_DISPLAY": "wayland-0"}, "linux", True),
        ({"DISPLAY": ""}, "linux", False),
        ({}, "darwin", True),
        ({}, "win32", True),
    ],
)
def test_has_display(env, platform, expected):
    assert has_display(env, platform) is expected


def test_spawn_without_display_records_to_a_file_instead(tmp_path, monkeypatch, flight1, read_rrd):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    err = io.StringIO()
    started = time.monotonic()
    opened = open_recording("mavframes-test", spawn=True, stderr=err)
    assert time.monotonic() - started < 5.0  # no hanging on a viewer that cannot start
    log_columns(opened.rec, [flight1[0]])
    opened.close()
    message = err.getvalue()
    assert message.count("\n") == 1 and "no display" in message and str(opened.rrd_path) in message
    assert opened.rrd_path.parent == tmp_path and opened.rrd_path.suffix == ".rrd"
    assert opened.viewer_url is None
    assert _body_rows(read_rrd(opened.rrd_path)) == len(flight1[0])


def test_spawn_without_display_uses_the_given_file(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    err = io.StringIO()
    path = tmp_path / "given.rrd"
    with open_recording("mavframes-test", rrd_path=path, spawn=True, stderr=err) as opened:
        assert opened.rrd_path == path
    assert str(path) in err.getvalue() and path.is_file()


def test_serve_binds_loopback_and_a_real_viewer_receives(tmp_path, flight1, read_rrd):
    grpc_port, web_port, client_port = free_tcp_port(), free_tcp_port(), free_tcp_port()
    opened = open_recording("mavframes-test", serve=True, grpc_port=grpc_port, web_port=web_port)
    client = None
    try:
        assert opened.grpc_url == f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        assert opened.web_url.startswith(f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp")
        listening = _listen_addresses(os.getpid())
        assert listening[grpc_port] == "127.0.0.1" and listening[web_port] == "127.0.0.1"
        with urllib.request.urlopen(f"http://127.0.0.1:{web_port}/", timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read(4096).lower()
        log_columns(opened.rec, [flight1[0]])
        opened.rec.flush()
        # a viewer connecting late gets everything the server buffered
        saved = tmp_path / "received.rrd"
        client = _start(
            [
                opened.grpc_url,
                "--save",
                str(saved),
                "--bind",
                "127.0.0.1",
                "--port",
                str(client_port),
            ],
            tmp_path / "client.log",
        )
        body = paths("sys1_comp1").frame_paths["body"]
        wait_until(lambda: rows_saved(saved, body) >= len(flight1[0]), "the client's rows")
        _stop(client)
        assert _body_rows(read_rrd(saved, footer=False)) == len(flight1[0])
    finally:
        if client is not None:
            _stop(client)
        web = list(opened.children)
        opened.close()
    assert all(p.poll() is not None for p in web)  # the web viewer was stopped with it
    assert grpc_port not in _listen_addresses(os.getpid())


def test_serve_refuses_a_busy_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(SinkError, match=f"127.0.0.1:{port}"):
            open_recording("mavframes-test", serve=True, grpc_port=port, web_port=None)


def test_connect_to_a_running_viewer_and_a_file_at_once(tmp_path, flight1, read_rrd):
    port = free_tcp_port()
    saved = tmp_path / "viewer.rrd"
    viewer = _start(
        ["--port", str(port), "--bind", "127.0.0.1", "--save", str(saved)], tmp_path / "viewer.log"
    )
    try:
        _wait_port(port)
        url = f"rerun+http://127.0.0.1:{port}/proxy"
        with open_recording(
            "mavframes-test", rrd_path=tmp_path / "also.rrd", connect_url=url
        ) as opened:
            assert opened.viewer_url == url
            log_columns(opened.rec, [flight1[0]])
        body = paths("sys1_comp1").frame_paths["body"]
        wait_until(lambda: rows_saved(saved, body) >= len(flight1[0]), "the viewer's rows")
    finally:
        _stop(viewer)
    assert _body_rows(read_rrd(saved, footer=False)) == len(flight1[0])
    assert _body_rows(read_rrd(tmp_path / "also.rrd")) == len(flight1[0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"connect_url": "http://127.0.0.1:9876"}, "not a Rerun URL"),
        ({"rrd_path": "/nonexistent-dir/f.rrd"}, "No such file or directory"),
    ],
)
def test_bad_sinks_are_one_line_errors(kwargs, message):
    with pytest.raises(SinkError, match=message) as info:
        open_recording("mavframes-test", **kwargs)
    assert "\n" not in str(info.value)


def test_connect_to_nothing_is_refused_at_once():
    port = free_tcp_port()
    started = time.monotonic()
    with pytest.raises(SinkError, match=f"no Rerun viewer or server at .*:{port}"):
        open_recording("mavframes-test", connect_url=f"rerun+http://127.0.0.1:{port}/proxy")
    assert time.monotonic() - started < 3.0
