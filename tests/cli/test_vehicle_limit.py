"""One number of vehicles handled at once: the link's stream-request targets, the live monitor's
vehicles and ``live --max-vehicles`` default to the same constant (and default.toml says it)."""

from __future__ import annotations

import inspect
import tomllib

import typer

from mavframes.cli import app
from mavframes.config import DEFAULT_TOML, Config
from mavframes.ingest.link.link import LinkConfig
from mavframes.ingest.vehicles import MAX_VEHICLES
from mavframes.live.monitor import LiveMonitor
from mavframes.live.session import LiveSession


def test_the_link_the_monitor_and_live_take_one_vehicle_limit():
    assert LinkConfig().max_targets == Config().link.max_targets == MAX_VEHICLES
    toml = tomllib.loads(DEFAULT_TOML.read_text(encoding="utf-8"))
    assert toml["link"]["max_targets"] == MAX_VEHICLES
    for part in (LiveMonitor, LiveSession):
        assert inspect.signature(part).parameters["max_vehicles"].default == MAX_VEHICLES
    live = typer.main.get_command(app).commands["live"]
    [option] = [p for p in live.params if p.name == "max_vehicles"]
    assert option.default == MAX_VEHICLES
