"""Every numeric option of every command has its range: a value outside it (or NaN, or an
infinity) is one line naming the option and exit status 2, before anything is read or written.

The cases come from the commands' own options, so a new numeric option joins by itself (and
fails here until it has a range)."""

from __future__ import annotations

import pytest

from mavframes.cli import COMMANDS, _load_command, main

from support.cli import mavframes

#: Numeric options whose range is checked by the command rather than the parser: a value
#: outside it, each.
CHECKED_BY_THE_COMMAND = {("batch", "--workers"): "0"}
#: Values inside the parser's range that the command refuses all the same (a positive number).
ALSO_REFUSED = [("live", "--duration", "0"), ("replay", "--speed", "0")]

#: What each command needs besides the option tried: nothing that could start long work if a
#: value slipped through (a short flight, a link that ends, files in the test's folder).
BASE = {
    "live": ["udpin:127.0.0.1:9", "--duration", "0.5"],
    "replay": ["x.tlog"],
    "export": ["x.tlog", "--out", "x.parquet"],
    "info": ["x.tlog"],
    "batch": ["x.tlog", "--out", "fleet"],
    "simulate": ["--tlog", "x.tlog", "--duration", "1"],
    "demo": ["--duration", "1", "--rrd", "x.rrd"],
}

_NUMBERS = {"integer": int, "integer range": int, "float": float, "float range": float}


def _cases() -> list[tuple[str, str, str]]:
    cases = []
    for command in COMMANDS:
        for param in _load_command(command).params:
            kind = _NUMBERS.get(getattr(param.type, "name", None))
            if kind is None:
                continue
            option = max(param.opts, key=len)
            low, high = getattr(param.type, "min", None), getattr(param.type, "max", None)
            if low is None and high is None:
                cases.append((command, option, CHECKED_BY_THE_COMMAND.get((command, option), "?")))
            if low is not None:
                cases.append((command, option, str(kind(low - 1))))
            if high is not None:
                cases.append((command, option, str(kind(high + 1))))
            if kind is float:
                cases += [(command, option, "nan"), (command, option, "inf")]
    return cases + ALSO_REFUSED


@pytest.mark.parametrize(("command", "option", "value"), _cases(), ids=lambda x: str(x))
def test_a_numeric_option_out_of_its_range_is_one_line_and_status_2(
    command, option, value, tmp_path, monkeypatch, capsys
):
    assert value != "?", f"{command} {option} has no range"
    args = [command, *BASE[command], option, value]
    if command == "live":  # a value let through would listen until the timeout: a process
        r = mavframes(*args, cwd=tmp_path, timeout=60)
        code, out, err = r.returncode, r.stdout, r.stderr
    else:  # in this process: the parser's answer, without an interpreter's start-up each
        monkeypatch.chdir(tmp_path)
        with pytest.raises(SystemExit) as done:
            main(args)
        code, (out, err) = done.value.code, capsys.readouterr()
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2, (out, err)
    assert len(lines) == 1 and option in lines[0], err
    assert not any(tmp_path.iterdir())  # nothing was written
