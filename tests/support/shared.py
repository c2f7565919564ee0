"""Where the real telemetry logs are: ``../shared/data/tlogs`` beside the project (read-only).

``MAVFRAMES_SHARED_TLOGS`` points elsewhere.
"""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]
SHARED_TLOGS = Path(
    os.environ.get("MAVFRAMES_SHARED_TLOGS", PROJECT_ROOT.parent / "shared" / "data" / "tlogs")
)


def shared_tlog_names() -> list[str]:
    """Names of the shared logs (empty when the folder is missing)."""
    if not SHARED_TLOGS.is_dir():
        return []
    return sorted(p.name for p in SHARED_TLOGS.glob("*.tlog"))
