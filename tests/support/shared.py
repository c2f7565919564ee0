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


#: The shared telemetry logs, as ``../shared/data/tlogs/MANIFEST.md`` lists them: tests are
#: parametrized over this list, not over what the folder holds, so a missing log fails in CI
#: instead of leaving an empty (skipped) parameter set.
SHARED_TLOG_NAMES = (
    "ap_plane36_sitl_mavlink1.tlog",
    "ap_plane45_sitl_arspd.tlog",
    "ap_plane47_sitl_wind8_from270.tlog",
    "ap_quadplane310_sitl_uavlogviewer.tlog",
    "ap_tiltrotor46_sitl_ground.tlog",
    "matrixpilot_udb_fw_crcerrs.tlog",
    "real_copter_dronekit_flight.tlog",
    "real_plane_bench_dronekit2014.tlog",
    "real_plane_bench_rbunge.tlog",
    "real_sub_badframes.tlog",
    "real_sub_small.tlog",
    "rover_sitl_wind3_speedup.tlog",
)


def shared_tlog_names() -> list[str]:
    """Names of the shared logs (the manifest's list, whether or not the folder is there)."""
    return list(SHARED_TLOG_NAMES)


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
