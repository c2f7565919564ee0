"""The options live, replay and demo share are declared once (:mod:`mavframes.cli.shared_options`)
and every one of the three commands has each of them, with the same flag, help and default."""

from __future__ import annotations

import dataclasses

import pytest
import typer

from mavframes.cli import app
from mavframes.cli.shared_options import GROUPS, SinkOptions, shared_options

from support.cli import mavframes

SHARING = ("live", "replay", "demo")


def _options(command: str) -> dict[str, object]:
    """The click parameters of ``mavframes COMMAND`` by name (the help option left out)."""
    cmd = typer.main.get_command(app).commands[command]
    return {p.name: p for p in cmd.params if p.name != "help"}


def test_the_three_commands_share_exactly_the_options_of_the_groups():
    fields = {f.name for group in GROUPS for f in dataclasses.fields(group)}
    assert {"rrd", "spawn", "connect", "overwrite", "config", "wind_source"} <= fields
    shared = set.intersection(*(set(_options(c)) for c in SHARING))
    assert shared == fields
    live, replay, demo = (_options(c) for c in SHARING)
    for name in fields:
        for other in (replay, demo):
            if other is demo and name == "rrd":  # the demo's own help ("Where to record.")
                assert demo[name].help == "Where to record." != live[name].help
                continue
            a, b = live[name], other[name]
            assert (a.opts, a.help, a.default) == (b.opts, b.help, b.default), name


def test_a_command_gets_the_group_built_from_its_options():
    """What the decorator hands the command: the group of the values typer parsed, and the
    command's own declaration of a field (here ``rrd``) standing in for the group's."""
    seen = {}

    @shared_options
    def probe(rrd: str | None = None, *, recording: SinkOptions, verbose: bool = False) -> None:
        seen.update(rrd=rrd, recording=recording)

    one = typer.Typer()
    one.command()(probe)
    one.command("other")(lambda: None)  # a group, so that the command is named
    typer.main.get_command(one).main(
        ["probe", "--rrd", "x.rrd", "--spawn", "--grpc-port", "1234"], standalone_mode=False
    )
    assert seen["rrd"] == "x.rrd"
    assert seen["recording"] == SinkOptions(rrd="x.rrd", spawn=True, grpc_port=1234)


def _wind_sources(stdout: str) -> set[str]:
    """The wind sources the summary says were used (``wind source: WIND 100%, ...``)."""
    [line] = [x for x in stdout.splitlines() if "wind source:" in x]
    return {part.split()[0] for part in line.split(":", 1)[1].split(",")}


@pytest.mark.parametrize(("choice", "used"), [("none", {"none"}), ("estimate", {"estimate"})])
def test_demo_takes_wind_source_as_replay_does(sim_log, tmp_path, choice, used):
    demo = mavframes("demo", "--duration", "30", "--wind-source", choice, cwd=tmp_path)
    assert demo.returncode == 0, demo.stderr
    replay = mavframes("replay", sim_log[0], "--wind-source", choice, cwd=tmp_path)
    assert replay.returncode == 0, replay.stderr
    for r in (demo, replay):  # the estimate is undefined (none) at the start of a flight
        assert used <= _wind_sources(r.stdout) <= used | {"none"}, r.stdout
    default = mavframes("demo", "--duration", "30", "--overwrite", cwd=tmp_path)
    assert _wind_sources(default.stdout) == {"WIND"}, default.stdout


def test_demo_refuses_a_wind_source_it_does_not_know(tmp_path):
    r = mavframes("demo", "--wind-source", "sky", cwd=tmp_path)
    assert r.returncode == 2 and "Invalid value for '--wind-source'" in r.stderr, r.stderr
    assert not (tmp_path / "demo.rrd").exists()
