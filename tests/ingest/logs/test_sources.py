"""The source registry: formats chosen by content, one clear error, light sniffers, time cuts."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from mavframes.ingest.dialect import wanted_types
from mavframes.ingest.inputs import to_si
from mavframes.ingest.logs import sources
from mavframes.ingest.logs.sources import SourceError, UnknownFormat, read_source, sniff
from mavframes.ingest.logs.tlog import decode_tlog

from support.shared import SHARED_TLOGS
from support.tlog import TlogBuilder, attitude, standard_mix

SHARED_DATA = SHARED_TLOGS.parent


def _mix_log(tmp_path, n=600, name="mix.dat"):
    b = TlogBuilder()
    for msg, kw in standard_mix(n):
        b.add(msg, **kw)
    return b.write(tmp_path / name), b


def test_every_shared_tlog_is_a_tlog_and_nothing_else_is(tlog_dir):
    for p in sorted(SHARED_DATA.glob("*/*")):
        fmt = sniff(p)
        if p.suffix == ".tlog":
            assert fmt is not None and fmt.name == "tlog", p
        elif p.suffix == ".md":
            assert fmt is None, p
        else:  # .bin / .ulg: never taken for a tlog
            assert fmt is None or fmt.name != "tlog", p


def test_format_is_chosen_by_content_not_by_name(tmp_path):
    path, b = _mix_log(tmp_path, name="flight.bin")  # a tlog under a misleading name
    log = read_source(path)
    assert log.format == "tlog"
    assert log.damage.records_kept == len(b.sent)
    # the SI columns are exactly to_si of the decoder's raw columns
    raw = decode_tlog(path, types=wanted_types()).messages
    assert set(log.messages) == {k for k, v in raw.items() if len(v["t_unix_s"])}
    for name, cols in log.messages.items():
        want = to_si(name, raw[name])
        assert cols.keys() == want.keys(), name
        for k in cols:
            np.testing.assert_array_equal(cols[k], want[k], err_msg=f"{name}.{k}")
    assert log.provenance["ATTITUDE"] == "MAVLink ATTITUDE (30)"
    assert log.records["ATTITUDE"] == sum(s.msg.get_type() == "ATTITUDE" for s in b.sent)


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"", "empty file"),
        (b"time,roll,pitch\n" * 300, "text file"),
        (bytes(range(256)) * 40, "first bytes 00 01 02"),
    ],
)
def test_unknown_content_is_one_clear_error(tmp_path, content, words):
    p = tmp_path / "flight.tlog"  # the name says tlog; the content does not
    p.write_bytes(content)
    with pytest.raises(UnknownFormat) as exc:
        read_source(p)
    text = str(exc.value)
    assert "\n" not in text and str(p) in text and words in text
    assert "MAVLink telemetry log (.tlog)" in text  # says what it does read


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(SourceError, match="no such file"):
        read_source(tmp_path / "nope.tlog")
    with pytest.raises(SourceError, match="is a directory"):
        read_source(tmp_path)


def test_sniffing_imports_no_numpy_pymavlink_or_rerun(tlog_dir, tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not a log\n")
    files = [str(p) for p in sorted(SHARED_DATA.glob("*/*"))] + [str(text)]
    code = (
        "import json, sys\n"
        "from mavframes.ingest.logs.sources import sniff\n"
        f"names = [getattr(sniff(p), 'name', None) for p in {files!r}]\n"
        "heavy = [m for m in ('numpy', 'pymavlink', 'rerun', 'pyulog') if m in sys.modules]\n"
        "print(json.dumps([names, heavy]))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    names, heavy = json.loads(r.stdout)
    assert heavy == []
    assert names.count("tlog") == len(list(SHARED_TLOGS.glob("*.tlog")))
    assert names[-1] is None


def test_every_registered_format_resolves():
    assert [f.name for f in sources.FORMATS][-1] == "tlog"  # exact magics first, structure last
    for fmt in sources.FORMATS:
        assert callable(fmt.sniffer()) and callable(fmt.reader())
        assert fmt.sniffer()(b"") is False


def _timed_log(tmp_path, n=500, dt_us=20_000):
    b = TlogBuilder()
    for i in range(n):
        b.add(attitude(i), dt_us=dt_us)
    return b.write(tmp_path / "timed.tlog"), b


def test_start_and_end_cut_by_seconds_from_the_log_start(tmp_path):
    path, b = _timed_log(tmp_path)  # 500 attitudes 0.02 s apart: 0 .. 9.98 s
    t_sent = np.array([s.t_us for s in b.sent]) * 1e-6
    rel = t_sent - t_sent[0]
    log = read_source(path, start_s=2.0, end_s=4.5)
    att = log.messages["ATTITUDE"]
    want = (rel >= 2.0 - 1e-9) & (rel <= 4.5 + 1e-9)
    np.testing.assert_allclose(att["t_unix_s"], t_sent[want])
    assert len(att["t_unix_s"]) == 126  # 2.00, 2.02, ..., 4.50
    assert log.range_s == (2.0, 4.5)
    assert log.t_first_s == pytest.approx(t_sent[0] + 2.0)
    only_start = read_source(path, start_s=9.0).messages["ATTITUDE"]
    assert len(only_start["t_unix_s"]) == 50
    only_end = read_source(path, end_s=1.0).messages["ATTITUDE"]
    assert len(only_end["t_unix_s"]) == 51


def test_bad_time_ranges(tmp_path):
    path, _ = _timed_log(tmp_path)
    with pytest.raises(SourceError, match="must be after"):
        read_source(path, start_s=5, end_s=5)
    with pytest.raises(SourceError, match="negative"):
        read_source(path, start_s=-1)
    with pytest.raises(SourceError, match=r"no data from 20-30 s \(the log spans 10\.0 s"):
        read_source(path, start_s=20, end_s=30)
