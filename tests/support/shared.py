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


#: The real ArduPilot DataFlash logs (``../shared/data/dataflash``, see its MANIFEST.md).
SHARED_DATAFLASH = Path(
    os.environ.get(
        "MAVFRAMES_SHARED_DATAFLASH", PROJECT_ROOT.parent / "shared" / "data" / "dataflash"
    )
)
#: ArduPlane 4.5 autotest SITL flight (26 s) and ArduPlane 4.7 SITL in 8 m/s wind from 270 deg.
PLANE45_BIN = "ap_plane45_autotest_flying.BIN"
PLANE47_WIND_BIN = "ap_plane47_sitl_wind8_from270.BIN"
