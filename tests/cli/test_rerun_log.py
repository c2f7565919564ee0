"""rerun-sdk's warning about a live run's footer-less .rrd (on purpose) is not shown by the
program; importing the package changes no environment variable, and a RUST_LOG of the user's
own is kept."""

from __future__ import annotations

import os
import subprocess
import sys

from support.cli import mavframes

WARNING = "write_footer"  # rerun-sdk's: "`write_footer=false` - the resulting RRD stream ..."


def test_importing_the_sinks_sets_no_environment_variable():
    code = (
        "import os; before = dict(os.environ)\n"
        "import mavframes.sinks, mavframes.sinks.rerun_open, mavframes.cli.common\n"
        "assert dict(os.environ) == before, set(os.environ.items()) ^ set(before.items())\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "RUST_LOG"}
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_a_paced_replay_writes_its_footerless_rrd_without_the_warning(sim_log, tmp_path):
    args = ("replay", sim_log[0], "--speed", "200", "--end", "10", "--rrd", tmp_path / "p.rrd")
    r = mavframes(*args, env={"RUST_LOG": None})  # as a user's shell has it
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "p.rrd").is_file()
    assert WARNING not in r.stderr and "WARN" not in r.stderr, r.stderr
    # the user's own filter is theirs: rerun-sdk's warning is back
    again = mavframes(*args, "--overwrite", env={"RUST_LOG": "warn"})
    assert again.returncode == 0, again.stderr
    assert WARNING in again.stderr, again.stderr
