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

#: The real PX4 ULog (``../shared/data/ulog``, see its MANIFEST.md): a VTOL on the bench.
SHARED_ULOG = Path(
    os.environ.get("MAVFRAMES_SHARED_ULOG", PROJECT_ROOT.parent / "shared" / "data" / "ulog")
)
PX4_BENCH_ULG = "px4_vtol_bench_cubeorange.ulg"


def shared_log(path: Path) -> Path:
    """``path`` of a shared real log; fails in CI and skips the test elsewhere when missing."""
    import pytest

    if not path.is_file():
        msg = f"real log not found at {path}"
        if os.environ.get("CI"):
            pytest.fail(msg + " (CI must provide ../shared/data)")
        pytest.skip(msg)
    return path
