"""Running the command line through its real entry point (``python -m mavframes``)."""

from __future__ import annotations

import os
import socket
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


def mavframes(*args: str, cwd: Path | None = None, timeout: float = 120.0, env=None):
    """Run ``python -m mavframes ARGS``; the completed process (stdout and stderr as text)."""
    return subprocess.run(
        [sys.executable, "-m", "mavframes", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=_env(env),
    )


def spawn(*args: str, cwd: Path | None = None, env=None) -> subprocess.Popen:
    """Start ``python -m mavframes ARGS`` in the background (stdout/stderr piped, text)."""
    return subprocess.Popen(
        [sys.executable, "-m", "mavframes", *map(str, args)],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(env),
    )


def start(*args: str, cwd: Path | None = None, env=None):
    """Start ``python -m mavframes ARGS``; a :class:`support.proc.Running` to wait on its lines."""
    from support.proc import Running

    return Running(spawn(*args, cwd=cwd, env=env))


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
