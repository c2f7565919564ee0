"""Message layouts from pymavlink's dialect classes, held to pymavlink's encoder and its XML."""

from __future__ import annotations

import contextlib
import io
import os

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav2

from mavframes.ingest import dialect as d


class _Sink:
    last = b""

    def write(self, buf):
        self.last = bytes(buf)


def _random_args(lay: d.MessageLayout, rng: np.random.Generator) -> dict:
    """Random constructor arguments for every field (floats exact in float32 / float64)."""
    args = {}
    for f in lay.fields:
        n = max(f.count, 1)
        if f.dtype.kind == "S":
            k = int(rng.integers(0, f.dtype.itemsize + 1))
            args[f.name] = bytes(rng.integers(0x20, 0x7F, k, dtype=np.uint8))
            continue
        if f.dtype.kind == "f":
            vals = rng.normal(0, 1e3, n).astype(f.dtype).astype(float).tolist()
        else:
            info = np.iinfo(f.dtype)
            vals = rng.integers(info.min, info.max, n, dtype=f.dtype, endpoint=True).tolist()
        args[f.name] = vals if f.count else vals[0]
    return args


def test_wanted_types_are_all_in_ardupilotmega():
    assert d.wanted_types("ardupilotmega") == d.WANTED
    assert set(d.WANTED) <= set(d.layouts_by_name("ardupilotmega"))


def test_wanted_types_drops_the_ardupilot_messages_common_lacks():
    assert d.wanted_types("common") == tuple(
        n for n in d.WANTED if n not in ("WIND", "AOA_SSA", "SIMSTATE")
    )


def test_load_dialect_is_the_mavlink2_module():
    assert d.load_dialect() is mav2
    with pytest.raises(ValueError, match="no MAVLink 2 dialect 'nosuchdialect'"):
        d.load_dialect("nosuchdialect")
    with pytest.raises(ValueError, match="invalid MAVLink dialect name"):
        d.load_dialect("../common")


def test_layouts_cover_every_message_of_the_dialect():
    lays = d.layouts()
    assert set(lays) == set(mav2.mavlink_map)
    for mid, lay in lays.items():
        cls = mav2.mavlink_map[mid]
        assert (lay.name, lay.msgid, lay.crc_extra) == (cls.msgname, cls.id, cls.crc_extra)
        assert lay.dtype.itemsize == lay.wire_length_v2 == cls.unpacker.size
        assert lay.field_names == tuple(cls.ordered_fieldnames)


def test_every_layout_decodes_what_pymavlink_encodes():
    """Random values through pymavlink's encoder (MAVLink 2, zero tail truncated) and back."""
    rng = np.random.default_rng(7)
    sink = _Sink()
    mav = mav2.MAVLink(sink, srcSystem=1, srcComponent=1)
    for lay in d.layouts().values():
        cls = lay.message_class
        args = _random_args(lay, rng)
        mav.send(cls(**args))
        frame = sink.last
        payload = frame[10 : 10 + frame[1]]
        assert len(payload) <= lay.wire_length_v2
        padded = payload + bytes(lay.wire_length_v2 - len(payload))
        rec = np.frombuffer(padded, dtype=lay.dtype)[0]
        for f in lay.fields:
            got, want = rec[f.name], args[f.name]
            if f.dtype.kind == "S":
                assert got == want.rstrip(b"\0"), (lay.name, f.name)
            else:  # exact: integers as integers, floats were chosen exact in their type
                assert np.array_equal(got, np.asarray(want, dtype=f.dtype)), (lay.name, f.name)


def _xml_messages() -> dict[int, object]:
    """The dialect's messages as pymavlink's XML parser (mavparse) reads them, includes too."""
    from pymavlink.generator import mavparse

    folder = os.path.dirname(mav2.__file__)
    seen: dict[str, object] = {}

    def load(name: str) -> None:
        if name in seen:
            return
        with contextlib.redirect_stdout(io.StringIO()):  # mavparse prints enum warnings
            seen[name] = mavparse.MAVXML(os.path.join(folder, name), mavparse.PROTOCOL_2_0)
        for inc in seen[name].include:
            load(inc)

    load("ardupilotmega.xml")
    return {m.id: m for x in seen.values() for m in x.message}


def test_lengths_extensions_and_crc_extra_agree_with_the_xml():
    xml = _xml_messages()
    lays = d.layouts()
    assert set(xml) == set(lays)
    for mid, lay in lays.items():
        m = xml[mid]
        assert lay.wire_length == m.wire_min_length, lay.name
        assert lay.wire_length_v2 == m.wire_length, lay.name
        assert lay.crc_extra == m.crc_extra, lay.name
        assert lay.field_names == tuple(f.name for f in m.ordered_fields), lay.name
        n_ext = len(m.fields) - m.extensions_start if m.extensions_start is not None else 0
        assert sum(f.extension for f in lay.fields) == n_ext, lay.name


def test_array_and_char_fields():
    q = d.layouts_by_name()["ATTITUDE_QUATERNION"]
    rep = {f.name: f for f in q.fields}["repr_offset_q"]
    assert (rep.count, rep.dtype, rep.extension) == (4, np.dtype("<f4"), True)
    assert (q.wire_length, q.wire_length_v2) == (32, 48)
    text = {f.name: f for f in d.layouts_by_name()["STATUSTEXT"].fields}["text"]
    assert (text.dtype, text.count) == (np.dtype("S50"), 0)


def test_chars_as_str_follows_the_installed_pymavlink():
    st = d.layouts_by_name()["STATUSTEXT"]
    msg = mav2.MAVLink_statustext_message(6, b"ab\x00cd")
    assert st.chars_as_str == isinstance(msg.text, str)
    assert d.layouts_by_name()["ATTITUDE"].chars_as_str is False
