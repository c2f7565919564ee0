"""The tlog decoder tests' pieces (:mod:`support.tlog`) do what they say."""

from __future__ import annotations

import os

import numpy as np

from support.tlog import TlogBuilder, attitude, differences, pymavlink_read, standard_mix


def test_builder_writes_what_pymavlink_reads(tmp_path):
    b = TlogBuilder()
    for msg, kw in standard_mix(60):
        b.add(msg, **kw)
    path = b.write(tmp_path / "mix.tlog")
    got = pymavlink_read(path, ["ATTITUDE", "GLOBAL_POSITION_INT", "STATUSTEXT"])
    sent_att = [s for s in b.sent if s.msg.get_type() == "ATTITUDE"]
    assert [m.time_boot_ms for m in got["ATTITUDE"]] == [s.msg.time_boot_ms for s in sent_att]
    assert [m._timestamp for m in got["ATTITUDE"]] == [s.t_us * 1e-6 for s in sent_att]
    assert [m.text for m in got["STATUSTEXT"]][:2] == ["mode 6", "mode 16"]
    v1 = [s.v2 for s in b.sent if s.msg.get_type() == "GLOBAL_POSITION_INT"]
    assert not all(v1) and any(v1)  # both protocol versions present


def test_reference_reader_restores_pymavlink_state(tmp_path):
    from pymavlink import mavutil

    before = (mavutil.mavlink, mavutil.current_dialect, os.environ.get("MAVLINK20"))
    b = TlogBuilder()
    b.add(attitude(1))
    pymavlink_read(b.write(tmp_path / "one.tlog"), ["ATTITUDE"])
    assert (mavutil.mavlink, mavutil.current_dialect, os.environ.get("MAVLINK20")) == before


def test_differences_sees_a_changed_value(tmp_path):
    b = TlogBuilder()
    for i in range(5):
        b.add(attitude(i))
    msgs = pymavlink_read(b.write(tmp_path / "a.tlog"), ["ATTITUDE"])["ATTITUDE"]
    cols = {
        "t_unix_s": np.array([m._timestamp for m in msgs]),
        "sysid": np.ones(5, np.uint8),
        "compid": np.ones(5, np.uint8),
        **{f: np.array([getattr(m, f) for m in msgs]) for f in msgs[0].get_fieldnames()},
    }
    assert differences(cols, msgs) == []
    cols["roll"] = cols["roll"].copy()
    cols["roll"][2] += 1e-3
    assert differences(cols, msgs) == ["field roll"]
