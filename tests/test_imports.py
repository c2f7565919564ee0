"""The import contract: data flows one way, and the imports show it (import-linter).

The contracts are in ``pyproject.toml`` (``[tool.importlinter]``): the layers of the package
(``frames`` imports no other part; ``ingest`` none of config, derive, checks, sinks, live, fleet
or cli; the sinks take shared types from ``tables``, never from ``ingest``; only the entry point
imports the command line), the rooms inside ``ingest``, and the simulator's independence.
At run time, ``frames`` and ``tables`` load neither pymavlink nor rerun.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import mavframes

PROJECT = Path(__file__).resolve().parents[1]
LINT_IMPORTS = Path(sys.executable).parent / "lint-imports"


def _lint(package_parent: Path) -> subprocess.CompletedProcess:
    """import-linter over the package found in ``package_parent`` (its ``mavframes`` folder)."""
    env = {**os.environ, "PYTHONPATH": str(package_parent)}
    return subprocess.run(
        [str(LINT_IMPORTS), "--no-cache", str(PROJECT / "pyproject.toml")],
        cwd=PROJECT, env=env, capture_output=True, text=True, check=False, timeout=300,
    )  # fmt: skip


def test_the_package_keeps_every_import_contract():
    done = _lint(Path(mavframes.__file__).parent.parent)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "0 broken" in done.stdout


def test_a_mistaken_import_breaks_the_contract(tmp_path):
    """The contract can fail: the same package with one import against the flow is refused,
    and the report names the import."""
    copy = tmp_path / "mavframes"
    shutil.copytree(Path(mavframes.__file__).parent, copy, ignore=shutil.ignore_patterns("*.pyc"))
    rotations = copy / "frames" / "rotations.py"
    rotations.write_text(rotations.read_text() + "\nfrom mavframes.sinks import style  # noqa\n")
    done = _lint(tmp_path)
    assert done.returncode != 0
    assert "BROKEN" in done.stdout
    assert "mavframes.frames.rotations -> mavframes.sinks.style" in done.stdout


def test_frames_import_neither_mavlink_nor_rerun():
    code = (
        "import sys, mavframes.frames, mavframes.tables; "
        "bad = [m for m in ('pymavlink', 'rerun') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
