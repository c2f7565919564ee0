"""Text from the vehicle, the log or the file system is shown, never obeyed: STATUSTEXTs with
terminal escape sequences (clear screen, OSC 52 clipboard, a window title), PX4's ANSI-coloured
logged strings, bidirectional overrides, C1 controls, rich markup, file and parameter names
with escape characters. ``info`` (text), ``replay``'s and ``live``'s event logs show each such
character as its escape (``\\x1b``); ``info --json`` keeps the text as it came, which JSON
escapes itself. Every log is built here (pymavlink's encoder, the project's ULog writer), so
the text that went in is known."""

from __future__ import annotations

import json
import os
import re
import signal
import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest.logs.sources import read_source
from mavframes.sim.ulog import TOPICS, UlogWriter
from mavframes.text import for_markup, printable

from support.cli import mavframes, start
from support.fleet import mavframes_batch
from support.ports import free_udp_port
from support.rrd import Recording
from support.tlog import TlogBuilder, attitude

#: What a terminal would obey: C0 controls but newline and tab, DEL, C1, bidirectional
#: overrides and isolates.
RAW = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")

CLEAR = "clear\x1b[2J\x1b[Hscreen"
CLIPBOARD = "clip\x1b]52;c;aGVsbG8=\x07board"
TITLE = "ArduPlane V4.5.7 \x1b]0;owned\x07title"
MARKUP = "[bold red]x[/] and [link=http://a]y[/link]"
DEL = "rub\x7fout"
#: A STATUSTEXT of a tlog is ASCII (bytes above 0x7F are U+FFFD): these four come as they are.
STATUSTEXTS = (CLEAR, CLIPBOARD, TITLE, MARKUP, DEL)
#: PX4's logged strings are UTF-8: colours, a bidirectional override, a C1 CSI, letters.
ULOG_STRINGS = (
    "\x1b[31m[ekf2] yaw estimate error\x1b[0m",
    "tail \u202eevil\u202c end",
    "c1 \x9b2J csi",
    "Flugmodus geändert: 位置",
)
#: A file name with an escape sequence, markup and a bidirectional override.
EVIL_NAME = "flight\x1b[31m[red]\u202e"


def _no_raw(text: str) -> None:
    found = RAW.findall(text)
    assert not found, f"raw control characters {found!r} in {text!r}"


def test_printable_escapes_what_a_terminal_obeys_and_keeps_the_rest():
    assert printable(CLEAR) == "clear\\x1b[2J\\x1b[Hscreen"
    assert printable(CLIPBOARD) == "clip\\x1b]52;c;aGVsbG8=\\x07board"
    assert printable("a\u202eb\u2066c") == "a\\u202eb\\u2066c"
    assert printable("c1 \x9b2J") == "c1 \\x9b2J"
    assert printable("one\nline\tand a tab") == "one\\x0aline\\x09and a tab"
    assert printable(os.fsdecode(b"\xff\x9b.tlog")) == "\\xff\\x9b.tlog"  # undecodable bytes
    assert printable("\ud800") == "\\ud800"
    kept = "Flugmodus geändert: 位置, café, Ελλάδα, [bold] \\x1b"
    assert printable(kept) == kept
    assert for_markup(MARKUP) == "\\[bold red]x\\[/] and \\[link=http://a]y\\[/link]"


@pytest.fixture(scope="module")
def hostile_tlog(tmp_path_factory):
    b = TlogBuilder()
    b.add(mav2.MAVLink_heartbeat_message(1, 3, 81, 10, 4, 3))
    for i in range(50):
        b.add(attitude(i))
        if i % 10 == 5:
            text = STATUSTEXTS[i // 10].encode()
            b.add(mav2.MAVLink_statustext_message(4, text))
    b.add(mav2.MAVLink_param_value_message(b"EVIL\x1b[5mP", 1.5, 9, 100, 1))
    return b.write(tmp_path_factory.mktemp("hostile") / f"{EVIL_NAME}.tlog")


def test_info_shows_the_vehicles_text_and_the_file_name_escaped(hostile_tlog):
    r = mavframes("info", hostile_tlog, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    _no_raw(r.stdout)
    _no_raw(r.stderr)
    for text in STATUSTEXTS:
        assert printable(text) in r.stdout, text
    assert "clear\\x1b[2J\\x1b[Hscreen" in r.stdout  # shown, with its backslash
    assert "[bold red]x[/] and [link=http://a]y[/link]" in r.stdout  # no markup
    assert "flight\\x1b[31m[red]\\u202e.tlog: tlog" in r.stdout  # the heading: the file name
    assert "firmware ArduPlane 4.5.7, read from STATUSTEXT" in r.stdout


def test_info_json_keeps_the_text_as_it_came(hostile_tlog):
    r = mavframes("info", hostile_tlog, "--json")
    assert r.returncode == 0, r.stderr
    _no_raw(r.stdout)  # JSON escapes control characters (\u001b) itself
    doc = json.loads(r.stdout)["logs"][0]
    assert [m["text"] for m in doc["story"]["messages"]] == list(STATUSTEXTS)
    assert doc["path"] == str(hostile_tlog)


def test_replays_event_log_shows_the_text_escaped(hostile_tlog, tmp_path):
    rrd = tmp_path / "hostile.rrd"
    r = mavframes("replay", hostile_tlog, "--rrd", rrd, timeout=180)
    assert r.returncode == 0, r.stderr
    _no_raw(r.stdout)
    _no_raw(r.stderr)
    assert "flight\\x1b[31m[red]\\u202e.tlog: tlog" in r.stdout  # the summary's title
    texts = [c[0] for c in Recording(rrd).column("/events/sys1_comp1", "TextLog:text").cells]
    for t in texts:
        _no_raw(t)
    for text in STATUSTEXTS:
        assert f"sys1_comp1: {printable(text)}" in texts, text


def _ulog(path) -> None:
    topic = TOPICS["vehicle_attitude"]
    t_us = np.arange(1_000_000, 3_000_000, 100_000, dtype=np.uint64)
    att = np.zeros(len(t_us), dtype=topic.dtype)
    att["timestamp"] = t_us
    att["q"] = (1.0, 0.0, 0.0, 0.0)
    strings = [(ord("3"), int(t_us[2 + 3 * i]), s) for i, s in enumerate(ULOG_STRINGS)]
    with open(path, "wb") as f:
        w = UlogWriter(f, int(t_us[0]))
        w.info("ver_sw", "char", "\x1b]0;title\x07")
        w.parameter("MAV_SYS_ID", 1)
        w.parameter("EVIL\x1b[5m", 2)
        w.write_data([(topic, att)], strings)


def test_info_on_a_ulog_shows_px4s_coloured_strings_escaped(tmp_path):
    path = tmp_path / "colours.ulg"
    _ulog(path)
    r = mavframes("info", path, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    _no_raw(r.stdout)
    _no_raw(r.stderr)
    assert "\\x1b[31m[ekf2] yaw estimate error\\x1b[0m" in r.stdout
    assert "tail \\u202eevil\\u202c end" in r.stdout
    assert "c1 \\x9b2J csi" in r.stdout
    assert "Flugmodus geändert: 位置" in r.stdout  # letters of any script, as they are
    # the reader keeps them as they came: they are escaped where they are shown
    assert read_source(path).messages["STATUSTEXT"]["text"].tolist() == list(ULOG_STRINGS)


def test_info_shows_a_file_name_that_is_not_utf8_escaped(hostile_tlog, tmp_path):
    path = tmp_path / os.fsdecode(b"bad\xff\x9b.tlog")
    path.write_bytes(hostile_tlog.read_bytes())
    r = mavframes("info", path)
    assert r.returncode == 0, r.stderr
    _no_raw(r.stdout)
    assert "bad\\xff\\x9b.tlog: tlog" in r.stdout


def test_an_error_naming_a_hostile_file_is_escaped(tmp_path):
    path = tmp_path / f"{EVIL_NAME}.tlog"
    path.write_bytes(b"not a log at all " * 10)
    r = mavframes("info", path)
    assert r.returncode == 2
    _no_raw(r.stderr)
    assert "flight\\x1b[31m[red]\\u202e.tlog" in r.stderr
    missing = mavframes("info", tmp_path / f"gone{EVIL_NAME}.tlog")
    assert missing.returncode == 2
    _no_raw(missing.stderr)
    assert "gone" in missing.stderr and "\\x1b[31m[red]\\u202e" in missing.stderr


def test_batch_names_hostile_files_escaped(hostile_tlog, tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / hostile_tlog.name).write_bytes(hostile_tlog.read_bytes())
    (logs / f"broken{EVIL_NAME}.tlog").write_bytes(hostile_tlog.read_bytes()[:40])
    r = mavframes_batch(logs, "--out", tmp_path / "fleet", "--workers", "1")
    assert r.returncode == 0, r.stderr
    _no_raw(r.stdout)
    _no_raw(r.stderr)
    assert "flight\\x1b[31m[red]\\u202e.tlog" in r.stderr  # its line: done
    assert "brokenflight\\x1b[31m[red]\\u202e.tlog" in r.stderr  # its line: error


def _pack(mav, msg) -> bytes:
    frame = msg.pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return frame


def test_live_shows_a_statustext_sent_over_udp_escaped(tmp_path):
    cfg = tmp_path / "unbatched.toml"
    cfg.write_text("[align]\nlive_batch_s = 0.0\n")
    rrd = tmp_path / "live.rrd"
    port = free_udp_port()
    mon = start("live", f"udpin:127.0.0.1:{port}", "--rrd", rrd, "--passive", "--config", cfg)
    mon.wait_for("listening on")
    plane = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [_pack(plane, mav2.MAVLink_heartbeat_message(1, 3, 81, 10, 4, 3))]
    for k in range(40):
        frames.append(_pack(plane, mav2.MAVLink_attitude_message(40 * k, 0.1, 0, 0.5, 0, 0, 0)))
        if k % 5 == 2 and k // 5 < len(STATUSTEXTS):
            text = STATUSTEXTS[k // 5].encode()
            frames.append(_pack(plane, mav2.MAVLink_statustext_message(4, text)))
    marker = mav2.MAVLink(None, srcSystem=2, srcComponent=1)  # after the flight: all was read
    frames.append(_pack(marker, mav2.MAVLink_heartbeat_message(1, 3, 81, 0, 4, 3)))
    frames += [
        _pack(marker, mav2.MAVLink_attitude_message(40 * i, 0, 0, 0, 0, 0, 0)) for i in range(3)
    ]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for frame in frames:
            s.sendto(frame, ("127.0.0.1", port))
        mon.wait_for("receiving sys2_comp1")
    mon.signal(signal.SIGINT)
    out, err = mon.finish()
    assert mon.returncode == 0, err
    _no_raw(out)
    _no_raw(err)
    texts = [c[0] for c in Recording(rrd, footer=False).column("/events/sys1_comp1",
                                                               "TextLog:text").cells]  # fmt: skip
    for t in texts:
        _no_raw(t)
    for text in STATUSTEXTS:
        assert f"sys1_comp1: {printable(text)}" in texts, text
