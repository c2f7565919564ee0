"""The log formats' file name suffixes are the registry's (ingest/logs/sources.py): the batch's
discovery, the live link's refusal of a log given as a connection and the help texts read them
from there."""

from __future__ import annotations

import subprocess
import sys

import pytest

from mavframes.fleet import discover
from mavframes.ingest.link.connection import ConnectionStringError, parse_connection
from mavframes.ingest.logs import sources

from support.cli import mavframes

#: What earlier versions listed by hand, each in its own place.
READABLE = {".tlog", ".bin", ".ulg"}
NOT_DEVICES = {".rlog", ".log", ".mavlink", ".raw", ".rrd"}


def test_every_format_names_its_suffixes():
    for fmt in sources.FORMATS:
        assert fmt.suffixes, fmt.name
        assert all(s.startswith(".") and s == s.lower() for s in fmt.suffixes), fmt.name
    assert set(sources.SUFFIXES) == READABLE and len(sources.SUFFIXES) == len(READABLE)
    # the one-line "it reads ..." of an unknown file is as before
    assert [f.description for f in sources.FORMATS] == [
        "PX4 ULog (.ulg)", "ArduPilot DataFlash log (.bin)", "MAVLink telemetry log (.tlog)"
    ]  # fmt: skip


def test_the_batch_takes_the_registry_suffixes(tmp_path):
    assert discover.LOG_SUFFIXES == frozenset(sources.SUFFIXES)
    for suffix in sorted(READABLE) + [".ULG"]:  # any case
        (tmp_path / f"notes{suffix}").write_text("not a log\n")
    (tmp_path / "notes.txt").write_text("not a log\n")
    found = discover.find_logs([tmp_path])
    assert sorted(p.rsplit("/", 1)[1] for p in found.logs) == sorted(
        ["notes.ULG"] + [f"notes{s}" for s in READABLE]
    )
    assert found.ignored == 1


@pytest.mark.parametrize("suffix", sorted(READABLE | NOT_DEVICES))
def test_a_log_file_is_no_connection(suffix):
    with pytest.raises(ConnectionStringError, match="this is a log file, not a live link"):
        parse_connection(f"/data/flight{suffix.upper()}")


def test_a_serial_device_is_still_one():
    assert parse_connection("/dev/ttyUSB0,57600").kind == "serial"
    assert parse_connection("/dev/serial/by-id/usb-radio.bin0").kind == "serial"


def test_the_help_texts_list_the_registered_formats():
    text = " ".join(mavframes("info", "--help", env={"COLUMNS": "300"}).stdout.split())
    loader = subprocess.run([sys.executable, "-m", "mavframes.rerun_loader", "--help"],
                            capture_output=True, text=True, timeout=60)  # fmt: skip
    for fmt in sources.FORMATS:
        assert fmt.description in text
        assert fmt.description in " ".join(loader.stdout.split())
