"""The live logger draws the replay logger's scene, row by row, read back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavframes.sinks.rerun_columns import log_columns
from mavframes.sinks.rerun_live import CHECK_PLOT_HZ, CHECK_PLOTS, LiveLogger
from mavframes.sinks.rerun_open import open_recording
from mavframes.sinks.rerun_scene import paths
from mavframes.tables import take_rows


def _same(a, b) -> bool:
    """Cells equal, NaN equal to NaN (nested lists of numbers or strings)."""
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    return a == b


def _interleaved(flights):
    """The rows of several tables in the order a link would deliver them (by log time)."""
    singles = [
        (float(d.aligned.t_unix_s[i]), k, take_rows(d, slice(i, i + 1)))
        for k, d in enumerate(flights)
        for i in range(len(d))
    ]
    return [row for _, _, row in sorted(singles, key=lambda s: (s[0], s[1]))]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory, flight1, flight2, read_rrd):
    tmp = tmp_path_factory.mktemp("live")
    flights = [flight1[0], flight2[0]]
    out = {}
    opened = open_recording("mavframes-test", rrd_path=tmp / "replay.rrd")
    log_columns(opened.rec, flights)
    opened.close()
    out["replay"] = read_rrd(tmp / "replay.rrd")
    opened = open_recording("mavframes-test", rrd_path=tmp / "live.rrd")
    logger = LiveLogger(opened.rec)
    for row in _interleaved(flights):
        logger.log(row)
    logger.flush()
    out["live_rows"] = logger.rows_logged
    opened.close()
    out["live"] = read_rrd(tmp / "live.rrd")
    return out


def test_live_draws_exactly_the_replay_scene(recordings, flight1, flight2):
    replay, live = recordings["replay"], recordings["live"]
    assert recordings["live_rows"] == len(flight1[0]) + len(flight2[0])
    expected = replay.temporal_components()
    got = live.temporal_components()
    assert set(got) == set(expected)
    decimated = {paths(d.vehicle).plots[p] for d in (flight1[0], flight2[0]) for p in CHECK_PLOTS}
    for entity, components in expected.items():
        assert got[entity] == components, entity
        for component in components:
            a, b = replay.column(entity, component), live.column(entity, component)
            if entity in decimated:
                # Per sample, the slow cross-check plots are logged at most at CHECK_PLOT_HZ:
                # a subset of the replay's rows, with the same values at those times.
                assert 0 < len(b) < len(a), entity
                assert np.all(np.diff(b.log_time_ns) >= 1e9 / CHECK_PLOT_HZ - 1), entity
                at = np.searchsorted(a.log_time_ns, b.log_time_ns)
                np.testing.assert_array_equal(a.log_time_ns[at], b.log_time_ns)
                assert _same([a.cells[i] for i in at], b.cells), entity
                continue
            assert len(a) == len(b), (entity, component)
            np.testing.assert_array_equal(a.log_time_ns, b.log_time_ns)
            np.testing.assert_array_equal(a.boot_time_ns, b.boot_time_ns)
            assert _same(a.cells, b.cells), (entity, component)
    assert set(live.static) == set(replay.static)
    for entity, comps in replay.static.items():
        if entity != "/__properties":  # the recording's own start time (wall clock) differs
            assert _same(live.static[entity], comps), entity


def test_live_rows_keep_their_own_clocks(recordings, flight1):
    live = recordings["live"]
    d, truth = flight1
    body = live.column(paths(d.vehicle).frame_paths["body"], "Transform3D:quaternion")
    assert len(body) == len(d)
    assert (body.boot_time_ns[truth.no_boot_rows] == -1).all()
    np.testing.assert_allclose(body.boot_time_ns[20:] / 1e9, d.aligned.t_boot_s[20:], atol=1e-6)
    assert live.timelines == {"boot_time", "log_time"}  # no logger wall clock, no log_tick


def test_live_blueprint_includes_every_vehicle(recordings):
    views = recordings["live"].views()
    overrides = set()
    for v in views:
        if v["class"] == "3D":
            for entity in v["store"]:
                if entity.startswith(f"{v['entity']}/ViewContents/overrides/"):
                    overrides.add(entity.split("/overrides")[1].rsplit("/visualizers", 1)[0])
    assert {"/world/sys1_comp1/trail", "/world/sys2_comp1/trail"} <= overrides


def test_paced_rows_are_logged_when_due_and_all_on_flush(flight1):
    import rerun as rr

    d = flight1[0]
    logger = LiveLogger(rr.RecordingStream("mavframes-test"), pace_s=0.35)
    with pytest.raises(ValueError, match="pace_s"):
        LiveLogger(rr.RecordingStream("mavframes-test"), pace_s=-0.1)
    batch = take_rows(d, slice(100, 105))
    t = batch.aligned.t_unix_s
    logger.log(batch)
    assert logger.rows_logged == 0  # queued, none due yet
    logger.pump(t[0] + 0.35 - 1e-6)
    assert logger.rows_logged == 0
    logger.pump(t[2] + 0.35)
    assert logger.rows_logged == 3  # each row at its own arrival + pace_s, in order
    logger.flush()
    assert logger.rows_logged == 5


def test_paced_rows_of_several_vehicles_are_logged_in_due_order(flight1, flight2):
    """A vehicle's row is not held behind another vehicle's row queued before it but due later."""
    import dataclasses

    import rerun as rr

    late = take_rows(flight1[0], slice(100, 105))  # queued first, arrived 0.1 s apart
    t_a = late.aligned.t_unix_s
    early = take_rows(flight2[0], slice(100, 104))  # queued next, arrived 0.25 s before to
    t_b = t_a[0] + np.array([-0.25, -0.15, -0.05, 0.05])  # 0.05 s after a's first row
    early = dataclasses.replace(early, aligned=dataclasses.replace(early.aligned, t_unix_s=t_b))
    logger = LiveLogger(rr.RecordingStream("mavframes-test"), pace_s=0.35)
    logger.log(late)
    logger.log(early)
    logger.pump(t_a[0] + 0.35 - 1e-6)
    assert logger.rows_logged == 3  # b's rows due before a's first, logged without it
    logger.pump(t_a[0] + 0.35)
    assert logger.rows_logged == 4
    logger.pump(t_a[1] + 0.35)
    assert logger.rows_logged == 6  # b's last (between a's two rows), then a's second
    logger.flush()
    assert logger.rows_logged == 9


def _trails(store: dict) -> set[str]:
    """The trails given their whole-history override in one blueprint store."""
    return {
        e.split("/overrides")[1].rsplit("/visualizers", 1)[0]
        for e in store
        if "/ViewContents/overrides/" in e and e.split("/overrides")[1].startswith("/world/")
    }


def test_vehicles_appearing_together_share_one_layout(tmp_path, read_rrd, flight1):
    """8 vehicles in the same second: the first one's layout at once, then one with all 8
    (the layout is sent whole: one per vehicle would grow with the square of their number)."""
    import dataclasses

    d = take_rows(flight1[0], slice(0, 30))
    flights = [
        dataclasses.replace(
            d,
            aligned=dataclasses.replace(d.aligned, vehicle=dataclasses.replace(d.vehicle, sysid=k)),
        )
        for k in range(1, 9)
    ]
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "eight.rrd")
    logger = LiveLogger(opened.rec, pace_s=0.35)
    for row in _interleaved(flights):  # 3 s of rows; every vehicle's first row at one time
        logger.log(row)
        logger.pump(float(row.aligned.t_unix_s[-1]))
    logger.flush()
    opened.close()
    assert logger.vehicle_keys == [f"sys{k}_comp1" for k in range(1, 9)]
    assert logger.layouts_sent == 2
    stores = read_rrd(tmp_path / "eight.rrd").blueprints
    assert sorted(len(_trails(s)) for s in stores) == [1, 8]
    assert {f"/world/sys{k}_comp1/trail" for k in range(1, 9)} <= set().union(*map(_trails, stores))


def test_vehicles_coming_and_going_keep_the_layout_bounded(tmp_path, read_rrd, flight1):
    """30 vehicles one after another (each flies 2 s, then is silent): every layout lists at
    most ``layout_vehicles``, the latest ones; the first stays in it while it is among them."""
    import dataclasses

    d = take_rows(flight1[0], slice(0, 20))

    def vehicle(k: int):
        shifted = dataclasses.replace(
            d.aligned,
            vehicle=dataclasses.replace(d.vehicle, sysid=k),
            t_unix_s=d.aligned.t_unix_s + 2.0 * (k - 1),  # the next one starts as it ends
        )
        return dataclasses.replace(d, aligned=shifted)

    cap = 5
    opened = open_recording("mavframes-test", rrd_path=tmp_path / "many.rrd")
    logger = LiveLogger(opened.rec, pace_s=0.35, layout_vehicles=cap)
    layouts_with_first = 0
    for row in _interleaved([vehicle(k) for k in range(1, 31)]):
        logger.log(row)
        logger.pump(float(row.aligned.t_unix_s[-1]))
        keys = logger.layout_keys()
        assert len(keys) <= cap
        layouts_with_first += keys[0] == "sys1_comp1"
    logger.flush()
    opened.close()
    assert len(logger.vehicle_keys) == 30
    assert logger.layouts_sent > 20  # a layout for (nearly) every vehicle that came
    assert logger.layout_keys() == [f"sys{k}_comp1" for k in range(26, 31)]  # the latest
    assert 0 < layouts_with_first < 30 * len(d)  # the first listed, then left out
    stores = read_rrd(tmp_path / "many.rrd").blueprints
    assert len(stores) == logger.layouts_sent
    assert max(len(_trails(s)) for s in stores) == cap  # never more than the cap
    latest = {f"/world/sys{k}_comp1/trail" for k in range(26, 31)}
    assert latest in [_trails(s) for s in stores]  # the last layout: the 5 latest vehicles
