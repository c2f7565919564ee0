"""pyarrow's pandas probe skipped where mavframes owns the process (``replay`` and ``demo``)."""

from __future__ import annotations

import subprocess
import sys

PROBE = (
    "import sys\n"
    "from mavframes.sinks.pandas_probe import skip_pandas_probe\n"
    "import pyarrow as pa\n"
    "print(skip_pandas_probe())\n"
    "pa.array(['a', 'b']); pa.array([[1.0, 2.0]])\n"
    "print('pandas' in sys.modules)\n"
    "df = pa.table({'x': [1, 2]}).to_pandas()\n"  # pandas-specific: imported when asked
    "print(type(df).__name__, df['x'].tolist())\n"
    "print(skip_pandas_probe())\n"  # pandas is there now: nothing to skip
)


def _run(code: str) -> list[str]:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return r.stdout.split("\n")[:-1]


def test_the_probe_finds_no_pandas_and_pandas_still_loads_when_asked():
    assert _run(PROBE) == ["True", "False", "DataFrame [1, 2]", "False"]


REPLAY = (
    "import sys\n"
    "from mavframes.cli import main\n"
    "sys.argv = ['mavframes', 'replay', {log!r}, '--rrd', {rrd!r}]\n"
    "try:\n"
    "    main({argv})\n"
    "except SystemExit as e:\n"
    "    assert e.code == 0, e.code\n"
    "print('pandas' in sys.modules)\n"
)


def test_replay_as_the_program_never_imports_pandas(sim_log, tmp_path):
    log = str(sim_log[0])
    own = REPLAY.format(log=log, rrd=str(tmp_path / "a.rrd"), argv="")
    assert _run(own)[-1] == "False"
    # Called from Python with arguments (a test, a script), the process is not its own: the
    # probe runs as pyarrow does it, and imports pandas (installed with the test extra).
    called = REPLAY.format(
        log=log,
        rrd=str(tmp_path / "b.rrd"),
        argv=f"['replay', {log!r}, '--rrd', {str(tmp_path / 'b.rrd')!r}]",
    )
    assert _run(called)[-1] == "True"
