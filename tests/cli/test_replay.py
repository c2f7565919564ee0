"""``replay``: where the recording goes (also with ``--spawn`` and no display), paced replay
through the live path, several logs, one read with ``--export``, logs of every format, and a log
without GPS time."""

from __future__ import annotations

import numpy as np
import pyarrow.parquet as pq
import pytest

from support.cli import BODY, mavframes, shared_file_log
from support.modes import mode_log, three_modes
from support.rrd import Recording


def test_replay_without_a_sink_writes_the_tlog_name_rrd_here(sim_log, tmp_path):
    path, res = sim_log
    r = mavframes("replay", path, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rrd = tmp_path / "flight.rrd"
    assert rrd.is_file() and f"wrote {rrd}" in r.stdout and "rerun" in r.stdout
    assert "alpha/beta defined on 100%" in r.stdout  # the summary
    rec = Recording(rrd)
    assert len(rec.column(BODY, "Transform3D:quaternion")) == res.counts[1]["ATTITUDE"]


def test_replay_to_a_named_rrd_and_at_a_paced_speed(sim_log, tmp_path):
    path, res = sim_log
    r = mavframes("replay", path, "--rrd", tmp_path / "named.rrd", cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "named.rrd").is_file()
    assert not (tmp_path / "flight.rrd").exists()
    # --speed 40: 120 s of flight take about 3 s, through the live path.
    import time

    t0 = time.monotonic()
    r = mavframes("replay", path, "--speed", "40", "--rrd", tmp_path / "paced.rrd")
    wall = time.monotonic() - t0
    assert r.returncode == 0, r.stderr
    assert wall > 120.0 / 40.0
    paced = Recording(tmp_path / "paced.rrd", footer=False).column(BODY, "Transform3D:quaternion")
    fast = Recording(tmp_path / "named.rrd").column(BODY, "Transform3D:quaternion")
    assert len(paced) == len(fast) == res.counts[1]["ATTITUDE"]
    np.testing.assert_array_equal(paced.boot_time_ns, fast.boot_time_ns)
    np.testing.assert_allclose(np.array(paced.cells), np.array(fast.cells), atol=1e-6)
    # a replay's .rrd is closed with rerun's footer; the live path's (a run of unknown length,
    # whose footer index would grow in memory) is not
    with pytest.warns(Warning, match="no footer"), pytest.raises(Exception, match="(?i)footer"):
        Recording(tmp_path / "paced.rrd")


@pytest.mark.parametrize(
    ("fmt", "entities"),
    [
        pytest.param("bin", {BODY + "/axes"}, id="bin"),
        pytest.param("ulg", {BODY + "/axes", "/events/sys1_comp1"}, id="ulg"),
    ],
)
def test_replay_of_a_real_log(fmt, entities, tmp_path):
    r = mavframes("replay", shared_file_log(fmt), "--rrd", tmp_path / "p.rrd")
    assert r.returncode == 0, r.stderr
    rec = Recording(tmp_path / "p.rrd")
    assert entities <= set(rec.entities)


def test_a_ulog_without_gps_replays_on_the_boot_clock(tmp_path):
    from mavframes.sim import SimConfig
    from mavframes.sim.ulog import write_ulog

    path = tmp_path / "nogps.ulg"
    write_ulog(path, config=SimConfig(duration_s=20.0), without=("vehicle_gps_position",))
    r = mavframes("replay", path, "--rrd", tmp_path / "n.rrd")
    assert r.returncode == 0, r.stderr
    assert "no GPS UTC time" in r.stdout
    rec = Recording(tmp_path / "n.rrd")
    assert BODY + "/axes" in rec.entities


def test_replay_of_several_logs_gives_one_subtree_per_log(tmp_path, sim_log):
    a, _ = sim_log
    b = mode_log(tmp_path / "b.tlog", three_modes)
    rrd = tmp_path / "two.rrd"
    r = mavframes("replay", a, b, "--rrd", rrd)
    assert r.returncode == 0, r.stderr
    ents = Recording(rrd).entities
    roots = {e.split("/")[2] for e in ents if e.startswith("/logs/")}
    assert roots == {"flight.tlog", "b.tlog"}
    assert not [e for e in ents if not e.startswith(("/logs/", "/__properties")) and e != "/"]
    assert "plays one log at a time" in mavframes("replay", a, b, "--speed", "50").stderr


def test_replay_with_export_reads_the_log_once(sim_log, tmp_path, monkeypatch):
    """``replay --export`` records and exports the same tables from one read of the log."""
    import mavframes.pipeline as pipeline
    from mavframes.cli import main

    path, _ = sim_log
    reads = []
    real = pipeline.read_log

    def counted(*args, **kwargs):
        reads.append(args[0])
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline, "read_log", counted)
    out = tmp_path / "t.parquet"
    with pytest.raises(SystemExit) as done:
        main(["replay", str(path), "--rrd", str(tmp_path / "r.rrd"), "--export", str(out)])
    assert done.value.code in (0, None)
    assert len(reads) == 1
    separate = tmp_path / "separate.parquet"
    assert mavframes("export", path, "--out", separate).returncode == 0
    a, b = pq.read_table(out), pq.read_table(separate)
    assert a.schema == b.schema and a.num_rows == b.num_rows
    for name in a.column_names:  # NaN equal to NaN (pyarrow's equals says NaN != NaN)
        x, y = a[name].to_numpy(zero_copy_only=False), b[name].to_numpy(zero_copy_only=False)
        if x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=name)
        else:
            assert x.tolist() == y.tolist(), name


def test_spawn_without_a_display_records_to_the_log_name(sim_log, tmp_path):
    path, _ = sim_log
    r = mavframes(
        "replay", path, "--spawn", cwd=tmp_path, env={"DISPLAY": None, "WAYLAND_DISPLAY": None}
    )
    assert r.returncode == 0, r.stderr
    assert (tmp_path / f"{path.stem}.rrd").is_file()
    assert [p.name for p in tmp_path.iterdir()] == [f"{path.stem}.rrd"]  # no dated file
    assert f"{path.stem}.rrd" in r.stderr
