"""The flight's story in the recording: event-log entries and markers on every plot, read back.

Truth: the events table (itself held to pymavlink's reader in ``tests/ingest/test_story.py``)
and the derived table the markers sit on.
"""

from __future__ import annotations

import numpy as np
import pytest

from mavframes.checks import check_vehicles
from mavframes.pipeline import read_log
from mavframes.sinks.rerun_events import GROUPS, PANELS, marker_path
from mavframes.sinks.rerun_flight import log_flight
from mavframes.sinks.rerun_open import open_recording
from mavframes.sinks.rerun_scene import paths

from support.rrd import Recording

LOG = "ap_plane47_sitl_wind8_from270.tlog"


@pytest.fixture(scope="module")
def recorded(shared_tlog, tmp_path_factory):
    flight = read_log(shared_tlog(LOG))
    out = tmp_path_factory.mktemp("events") / "p47.rrd"
    opened = open_recording("mavframes-test", rrd_path=out)
    log_flight(opened.rec, flight.vehicles, check_vehicles(flight.vehicles), events=flight.events)
    opened.close()
    return flight, Recording(out)


def _ns(t_s):
    return np.round(np.asarray(t_s) * 1e9).astype(np.int64)


def test_events_are_in_the_event_log_on_both_clocks(recorded):
    flight, rec = recorded
    (d,) = flight.vehicles
    ev = flight.events.of(1, 1)
    texts = rec.column(paths(d.vehicle).events, "TextLog:text")
    levels = rec.column(paths(d.vehicle).events, "TextLog:level")
    by_time = {}
    for cell, lvl, lt, bt in zip(
        texts.cells, levels.cells, texts.log_time_ns, texts.boot_time_ns, strict=True
    ):
        by_time.setdefault(int(lt), []).append((cell[0], lvl[0], int(bt)))
    want = {
        "mode": lambda t: f"sys1_comp1: mode {t}",
        "arm": lambda t: "sys1_comp1: ARMED",
        "disarm": lambda t: "sys1_comp1: DISARMED",
        "text": lambda t: f"sys1_comp1: {t}",
    }
    for kind, text, t_unix, t_boot, sev in zip(
        ev.kind, ev.text, ev.t_unix_s, ev.t_boot_s, ev.severity, strict=True
    ):
        entries = by_time[int(_ns(t_unix))]
        line = want[str(kind)](text)
        level = {4: "WARN", 5: "INFO", 6: "INFO"}.get(int(sev), "ERROR" if sev < 4 else "DEBUG")
        boot = int(_ns(t_boot)) if np.isfinite(t_boot) else -1
        assert (line, level, boot) in entries, (line, entries)
    assert {"sys1_comp1: mode AUTO", "sys1_comp1: ARMED", "sys1_comp1: DISARMED"} <= {
        c[0] for c in texts.cells
    }


def test_every_plot_has_the_mode_and_arming_markers(recorded):
    flight, rec = recorded
    (d,) = flight.vehicles
    ev = flight.events.of(1, 1, GROUPS["modes"][0])
    assert len(ev) == 5  # INITIALISING, MANUAL, AUTO, ARMED, DISARMED
    for plot in PANELS:
        col = rec.column(marker_path(plot, "sys1_comp1", "modes"), "Scalars:scalars")
        assert 0 < len(col) <= len(ev), plot
        assert set(col.log_time_ns) <= set(_ns(ev.t_unix_s)), plot
    # On the airspeed panel, each marker sits on V_a at the attitude sample nearest the event.
    col = rec.column(marker_path("airspeed", "sys1_comp1", "modes"), "Scalars:scalars")
    t = d.aligned.t_unix_s
    for value, t_ns in zip(col.values(), col.log_time_ns, strict=True):
        row = int(np.argmin(np.abs(t - t_ns * 1e-9)))
        first = next(
            v for v in (d.airspeed_tas[row], d.aligned.airspeed_reported[row]) if np.isfinite(v)
        )
        assert value == pytest.approx(first)
    messages = rec.column(marker_path("heading", "sys1_comp1", "messages"), "Scalars:scalars")
    assert len(messages) > 20  # the STATUSTEXT lines with a heading to sit on


def test_flag_entries_give_both_clocks(recorded):
    flight, rec = recorded
    (d,) = flight.vehicles
    texts = [c[0] for c in rec.column(paths(d.vehicle).events, "TextLog:text").cells]
    [flag] = [t for t in texts if "TRIANGLE_OPEN" in t]
    (f,) = [f for f in check_vehicles(flight.vehicles)["sys1_comp1"] if f.kind == "TRIANGLE_OPEN"]
    a = d.aligned
    assert f"boot {a.t_boot_s[f.start_row]:.1f}-{a.t_boot_s[f.stop_row - 1]:.1f} s" in flag
    utc = str(np.datetime64(int(round(a.t_unix_s[f.start_row] * 1e3)), "ms")).split("T")[1]
    assert f"log {utc[:10]}-" in flag and "UTC" in flag
