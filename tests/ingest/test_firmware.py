"""The firmware from AUTOPILOT_VERSION: hand-packed versions, pymavlink-encoded logs, shared logs.

Truth: MAVLink's packing of ``flight_sw_version`` (major, minor, patch, FIRMWARE_VERSION_TYPE
from the top byte), worked by hand; for the shared logs, the version the autopilot wrote in its
own STATUSTEXT in the same log.
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.flight_story import flight_story
from mavframes.ingest import firmware as fw
from mavframes.ingest.logs.sources import read_source

from support.cli import mavframes

T0_US = 1_700_000_000_000_000
DEV, ALPHA, BETA, RC, OFFICIAL = (
    mav2.FIRMWARE_VERSION_TYPE_DEV,
    mav2.FIRMWARE_VERSION_TYPE_ALPHA,
    mav2.FIRMWARE_VERSION_TYPE_BETA,
    mav2.FIRMWARE_VERSION_TYPE_RC,
    mav2.FIRMWARE_VERSION_TYPE_OFFICIAL,
)


def _packed(major: int, minor: int, patch: int, kind: int) -> int:
    return (major << 24) | (minor << 16) | (patch << 8) | kind


@pytest.mark.parametrize(
    ("packed", "text"),
    [
        (_packed(4, 5, 7, OFFICIAL), "4.5.7"),
        (_packed(4, 7, 0, DEV), "4.7.0-dev"),
        (_packed(3, 10, 0, DEV), "3.10.0-dev"),
        (_packed(1, 14, 0, ALPHA), "1.14.0-alpha"),
        (_packed(1, 14, 0, ALPHA + 1), "1.14.0-alpha2"),  # the spec: the second alpha is 65
        (_packed(4, 1, 1, BETA), "4.1.1-beta"),
        (_packed(1, 14, 0, RC + 2), "1.14.0-rc3"),
        (_packed(255, 255, 255, OFFICIAL), "255.255.255"),
        (0, None),  # unset
    ],
)
def test_the_packed_version_is_read_byte_by_byte(packed, text):
    assert fw.sw_version(packed) == text


def test_the_git_hash_as_ardupilot_and_px4_send_it():
    assert fw.git_hash(b"1b2c3d4e") == "1b2c3d4e"  # ArduPilot: the characters
    assert fw.git_hash(b"f2b4e06\0") == "f2b4e06"  # NUL-padded
    # PX4: the hash 8583f1da12345678... as a little-endian 64-bit number
    assert fw.git_hash(bytes.fromhex("78563412daf18385")) == "8583f1da"
    assert fw.git_hash(bytes(8)) is None


def _log(path, senders):
    """A tlog of 30 s at 10 Hz per ``(sysid, compid, mav_type, autopilot, version, custom,
    text)``: ATTITUDE and HEARTBEAT when it is a vehicle (mav_type not CAMERA), its
    AUTOPILOT_VERSION at 2 s and its STATUSTEXT ``text`` at 1 s (when given)."""
    out = bytearray()
    links = {(s, c): mav2.MAVLink(None, srcSystem=s, srcComponent=c) for s, c, *_ in senders}
    for i in range(300):
        for s, c, mav_type, autopilot, version, custom, text in senders:
            msgs = []
            if mav_type != mav2.MAV_TYPE_CAMERA:
                msgs.append(mav2.MAVLink_attitude_message(i * 100, 0.0, 0.05, 1.0, 0, 0, 0))
            if i % 10 == 0:
                msgs.append(mav2.MAVLink_heartbeat_message(mav_type, autopilot, 0, 0, 3, 3))
            if i == 10 and text:
                msgs.append(mav2.MAVLink_statustext_message(6, text))
            if i == 20:
                msgs.append(mav2.MAVLink_autopilot_version_message(
                    0, version, 0, 0, 0, list(custom), [0] * 8, [0] * 8, 0, 0, 0
                ))  # fmt: skip
            for m in msgs:
                out += struct.pack(">Q", T0_US + i * 100_000) + m.pack(links[(s, c)])
    path.write_bytes(bytes(out))
    return path


def test_a_built_plane_log_names_its_firmware_from_autopilot_version(tmp_path):
    """AUTOPILOT_VERSION wins over a STATUSTEXT naming another version, and a camera's own
    AUTOPILOT_VERSION (sent first) is not the vehicle's firmware."""
    path = _log(
        tmp_path / "plane.tlog",
        [
            (1, 100, mav2.MAV_TYPE_CAMERA, mav2.MAV_AUTOPILOT_INVALID,
             _packed(9, 9, 9, OFFICIAL), b"cafecafe", None),
            (1, 1, mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA,
             _packed(4, 5, 7, OFFICIAL), b"1b2c3d4e", b"ArduPlane V4.5.6 (deadbeef)"),
        ],
    )  # fmt: skip
    source = read_source(path)
    av = source.messages["AUTOPILOT_VERSION"]
    assert av["flight_custom_version"].shape == (2, 8)
    story = flight_story(source, [(1, 1)])
    assert story.firmware == "ArduPlane 4.5.7 (1b2c3d4e)"
    assert story.firmware_source == "AUTOPILOT_VERSION of 1:1"
    # without a vehicle given: the senders whose HEARTBEAT says autopilot, still not the camera
    assert flight_story(source, []).firmware == story.firmware
    r = mavframes("info", path, env={"COLUMNS": "200"})
    assert r.returncode == 0, r.stderr
    assert "firmware ArduPlane 4.5.7 (1b2c3d4e), read from AUTOPILOT_VERSION of 1:1" in r.stdout
    doc = json.loads(mavframes("info", path, "--json").stdout)["logs"][0]["story"]
    assert (doc["firmware"], doc["firmware_source"]) == (story.firmware, story.firmware_source)


def test_a_built_px4_log_and_one_without_autopilot_version(tmp_path):
    px4 = _log(
        tmp_path / "px4.tlog",
        [(1, 1, mav2.MAV_TYPE_FIXED_WING, mav2.MAV_AUTOPILOT_PX4, _packed(1, 14, 0, RC + 1),
          bytes.fromhex("78563412daf18385"), None)],
    )  # fmt: skip
    story = flight_story(read_source(px4), [(1, 1)])
    assert (story.firmware, story.firmware_source) == (
        "PX4 1.14.0-rc2 (8583f1da)",
        "AUTOPILOT_VERSION of 1:1",
    )
    unset = _log(
        tmp_path / "unset.tlog",
        [(1, 1, mav2.MAV_TYPE_QUADROTOR, mav2.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, bytes(8),
          b"ArduCopter V4.5.1 (0a1b2c3d)")],
    )  # fmt: skip
    story = flight_story(read_source(unset), [(1, 1)])  # version 0: unset, the text is used
    assert (story.firmware, story.firmware_source) == (
        "ArduCopter 4.5.1 (0a1b2c3d)",
        "STATUSTEXT of 1:1",
    )


#: log -> (what its AUTOPILOT_VERSION decodes to, the autopilot's own STATUSTEXT in the log).
#: The text is the truth for name, version and hash; AUTOPILOT_VERSION adds the release type
#: the text of 4.1.1 writes as "BETA5" (ArduPilot sends FIRMWARE_VERSION_TYPE_BETA for every
#: beta), and ArduPlane 3.10 sent only 7 of the hash's characters.
SHARED = {
    "ap_quadplane310_sitl_uavlogviewer.tlog": (
        "ArduPlane 3.10.0-dev (f2b4e06)",
        "ArduPlane V3.10.0-dev (f2b4e06a)",
    ),
    "real_sub_badframes.tlog": ("ArduSub 4.1.0 (89639005)", "ArduSub V4.1.0 (89639005)"),
    "real_sub_small.tlog": ("ArduSub 4.1.1-beta (66c674c1)", "ArduSub V4.1.1 BETA5 (66c674c1)"),
}


@pytest.mark.parametrize("name", sorted(SHARED))
def test_the_shared_logs_that_carry_autopilot_version(shared_tlog, name):
    want, text = SHARED[name]
    source = read_source(shared_tlog(name))
    texts = set(np.asarray(source.messages["STATUSTEXT"]["text"]).tolist())
    assert text in texts  # the truth is in the log itself
    story = flight_story(source, [(1, 1)])
    assert (story.firmware, story.firmware_source) == (want, "AUTOPILOT_VERSION of 1:1")


def test_the_rover_log_names_its_firmware_only_in_autopilot_version(shared_tlog):
    """No STATUSTEXT of the rover names a version; pymavlink reads its AUTOPILOT_VERSION as
    ``flight_sw_version`` 0x04070000 (4.7.0, type 0: dev) and ``flight_custom_version``
    b"38f6448d"; its HEARTBEAT says ground rover and boat."""
    story = flight_story(read_source(shared_tlog("rover_sitl_wind3_speedup.tlog")), [(1, 1)])
    assert story.firmware == "ArduRover 4.7.0-dev (38f6448d)"
    assert story.firmware_source == "AUTOPILOT_VERSION of 1:1"


def test_a_firmware_not_from_mavlink_says_what_it_was_made_from():
    """A DataFlash log's version comes from its MSG records (turned into STATUSTEXT): the
    source names them; its first MSG reads "ArduPlane V4.5.0-dev (b4f9992a)"."""
    from support.dataflash import shared_bin
    from support.shared import PLANE45_BIN

    source = read_source(shared_bin(PLANE45_BIN))
    assert "ArduPlane V4.5.0-dev (b4f9992a)" in set(source.messages["STATUSTEXT"]["text"].tolist())
    story = flight_story(source, [(1, 1)])
    assert story.firmware == "ArduPlane 4.5.0-dev (b4f9992a)"
    assert story.firmware_source == "STATUSTEXT of 1:1 (DataFlash MSG)"
