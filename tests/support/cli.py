"""Running the command line through its real entry point (``python -m mavframes``)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

from mavframes.sim import SimConfig

#: The simulated flight the CLI tests read: 2 minutes of the tour (straight, then the first
#: 360 deg turn), wind 8 m/s from 300 deg.
SIM = SimConfig(duration_s=120.0, wind_speed_mps=8.0, wind_from_deg=300.0)


def _env(changes: dict[str, str | None] | None) -> dict[str, str]:
    """The environment with ``changes`` applied (None removes a variable)."""
    env = dict(os.environ)
    for k, v in (changes or {}).items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = v
    return env


def mavframes(
    *args: str, cwd: Path | None = None, timeout: float = 120.0, env=None, preexec_fn=None
):
    """Run ``python -m mavframes ARGS``; the completed process (stdout and stderr as text).

    ``preexec_fn`` runs in the child before it starts (e.g. :func:`unprivileged`).
    """
    return subprocess.run(
        [sys.executable, "-m", "mavframes", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=_env(env),
        preexec_fn=preexec_fn,
    )


#: Every process :func:`spawn` started; :func:`stop_leftovers` ends those still running.
_SPAWNED: list[subprocess.Popen] = []


def spawn(*args: str, cwd: Path | None = None, env=None, preexec_fn=None) -> subprocess.Popen:
    """Start ``python -m mavframes ARGS`` in the background (stdout/stderr piped, text)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "mavframes", *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(env),
        preexec_fn=preexec_fn,
    )
    _SPAWNED.append(proc)
    return proc


def stop_leftovers() -> int:
    """Kill every spawned process still running (a test that failed before it stopped its
    process, or one left stopped by SIGSTOP); how many there were."""
    left = [p for p in _SPAWNED if p.poll() is None]
    for p in left:
        p.send_signal(signal.SIGCONT)
        p.kill()
        p.wait()
    _SPAWNED.clear()
    return len(left)


def start(*args: str, cwd: Path | None = None, env=None, preexec_fn=None):
    """Start ``python -m mavframes ARGS``; a :class:`support.proc.Running` to wait on its lines."""
    from support.proc import Running

    return Running(spawn(*args, cwd=cwd, env=env, preexec_fn=preexec_fn))


#: Linux capabilities that let root ignore file permissions and ownership: CAP_DAC_OVERRIDE,
#: CAP_DAC_READ_SEARCH, CAP_FOWNER (linux/capability.h), and prctl's PR_CAPBSET_DROP.
_DAC_CAPS = (1, 2, 3)
_PR_CAPBSET_DROP = 24


def unprivileged() -> None:
    """A ``preexec_fn``: the child is held to file permissions as an ordinary user is.

    Run as root (as CI runs), a read-only folder or another user's file does not stop the
    process; dropping the capabilities that override permissions and ownership from the
    child's bounding set before it starts does (it keeps uid 0, so it can still read the
    interpreter under a private home). As another user nothing needs dropping.
    """
    if os.geteuid() != 0:
        return
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    for cap in _DAC_CAPS:
        if libc.prctl(_PR_CAPBSET_DROP, cap, 0, 0, 0) != 0:
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def export_angle_errors_deg(t: dict, truth, rows=slice(None)) -> dict[str, float]:
    """Largest |export - truth| [deg] of each angle column of an export, over ``rows``.

    ``t`` is the export as a column dict, ``truth`` the simulator's Truth at its boot times.
    """
    import numpy as np

    from mavframes import frames

    pairs = {
        "alpha_deg": np.rad2deg(truth.alpha),
        "beta_deg": np.rad2deg(truth.beta),
        "course_deg": np.rad2deg(truth.course),
        "crab_deg": np.rad2deg(truth.crab),
        "flight_path_deg": np.rad2deg(truth.flight_path),
        "air_flight_path_deg": np.rad2deg(truth.air_flight_path),
        "wind_from_deg": truth.wind_from_deg,
    }
    return {
        col: float(np.max(np.abs(frames.wrap_180_deg(np.asarray(t[col])[rows] - true[rows]))))
        for col, true in pairs.items()
    }


def one_line_error(r) -> str:
    """The one line a command wrote to stderr as it exited 2 (no traceback)."""
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    return lines[0]


#: The entity of the vehicle's body frame in a recording of one vehicle (sys1_comp1).
BODY = "/world/sys1_comp1/vehicle/v1/v2/body"


def shared_file_log(fmt: str, which: str = "") -> Path:
    """A shared real log of format ``bin`` or ``ulg``: ``which`` names the .bin (PLANE45_BIN
    by default); fails in CI and skips elsewhere when it is missing."""
    from support.dataflash import shared_bin
    from support.shared import PLANE45_BIN, PX4_BENCH_ULG, SHARED_ULOG, shared_log

    if fmt == "bin":
        return shared_bin(which or PLANE45_BIN)
    assert fmt == "ulg", fmt
    return shared_log(SHARED_ULOG / PX4_BENCH_ULG)


def json_of(r) -> dict:
    """The JSON a command printed as it exited 0 (``info --json``)."""
    import json

    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)
