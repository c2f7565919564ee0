"""Intact frames kept on damaged copies of the real logs: mavframes and pymavlink against the truth.

Usage: python bench/bench_damaged_logs.py [--copies 5] [--rate 0.01] [--type ATTITUDE]

Each intact shared log (every byte in a valid record) is written again ``--copies`` times with
damage at known places (``tests/support/tlog_damage.py``: about ``--rate`` of the records each
get bytes changed, are cut short, get random bytes in front, or a wrong timestamp), so the
intact frames of every copy are known. For each copy the script counts the intact frames of
``--type``, the rows ``mavframes.ingest.logs.tlog.decode_tlog`` returns and the messages pymavlink's
``mavlink_connection(...).recv_match(type=...)`` returns, and checks that mavframes returned
exactly the intact ones (exit status 1 otherwise). Not a timing benchmark.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # its helpers (support.*)

from mavframes.ingest.logs.tlog import decode_tlog  # noqa: E402

from support.shared import SHARED_TLOGS  # noqa: E402
from support.tlog_damage import damaged_copy, records_of  # noqa: E402

INTACT = [
    "ap_plane36_sitl_mavlink1.tlog",
    "ap_plane45_sitl_arspd.tlog",
    "ap_plane47_sitl_wind8_from270.tlog",
    "ap_quadplane310_sitl_uavlogviewer.tlog",
    "ap_tiltrotor46_sitl_ground.tlog",
]


def pymavlink_count(path: Path, msg_type: str) -> int:
    os.environ["MAVLINK20"] = "1"
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path), robust_parsing=True, dialect="ardupilotmega")
    n = 0
    while conn.recv_match(type=msg_type) is not None:
        n += 1
    conn.close()
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--copies", type=int, default=5)
    ap.add_argument("--rate", type=float, default=0.01)
    ap.add_argument("--type", default="ATTITUDE")
    args = ap.parse_args()
    totals = np.zeros(3, dtype=np.int64)  # intact, mavframes, pymavlink
    wrong = 0
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="mavframes-damaged-") as tmp:
        for name in INTACT:
            data = (SHARED_TLOGS / name).read_bytes()
            recs = records_of(data)
            path = Path(tmp) / "copy.tlog"
            path.write_bytes(data)
            whole = decode_tlog(path, types=[args.type]).messages[args.type]
            offsets = np.cumsum([0] + [len(r) for r in recs[:-1]])
            index = {int(o): i for i, o in enumerate(offsets)}
            of_type = np.array([index[int(k) // 2] for k in whole["file_order"]], dtype=np.intp)
            for seed in range(args.copies):
                copy = damaged_copy(recs, seed, args.rate)
                path.write_bytes(copy.data)
                intact = int(np.array(copy.intact)[of_type].sum())
                ours = len(decode_tlog(path, types=[args.type]).messages[args.type]["t_unix_s"])
                theirs = pymavlink_count(path, args.type)
                wrong += ours != intact
                totals += (intact, ours, theirs)
                print(f"{name} copy {seed}: {intact} intact, mavframes {ours}, pymavlink {theirs}")
    n = len(INTACT) * args.copies
    print(
        f"{n} damaged copies, {args.type}: {totals[0]} intact frames, mavframes returns "
        f"{totals[1]}, pymavlink {totals[2]} ({totals[0] - totals[2]} lost); "
        f"{time.perf_counter() - t0:.0f} s"
    )
    print("every intact frame returned" if wrong == 0 else f"{wrong} copies differ from the truth")
    return 0 if wrong == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
