"""Wind-filter throughput: the recursive filter on a 1-hour log, batch and online.

Usage: python bench/bench_wind_estimate.py

Goals (2 cores): causal and RTS-smoothed runs over a 1-hour flight with 25 Hz attitude (90,000
samples) each under 0.15 s, so that replaying that hour stays within the project's whole-process
goal (the smoothed run is what replay does); the online form under 1 ms per sample.

Exits 1 when a goal is missed.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from mavframes.frames import wind_filter as wf


def _filter(repeats: int) -> bool:
    """The wind filter, causal and smoothed, on a 1-hour 25 Hz box flight with slips."""
    from mavframes.sim.config import SimConfig
    from mavframes.sim.flight import Flight

    cfg = SimConfig(duration_s=3600.0, plan="box_slips", wind_speed_mps=9.0, turbulence_mps=0.3)
    tr = Flight(cfg).truth(np.arange(0.0, 3600.0, 0.04))
    imb = wf.lateral_imbalance_mps2(tr.roll, tr.pitch, tr.omega_body, tr.airspeed)
    args = (
        tr.t_s,
        tr.v_ground_ned,
        tr.airspeed,
        tr.R_body_from_ned,
        imb,
        None,
        tr.omega_body[:, 0],
    )
    ok = True
    for smooth in (False, True):
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            wf.filter_wind(*args, smooth=smooth)
            best = min(best, time.perf_counter() - t0)
        name = "smoothed (replay)" if smooth else "causal"
        met = best < 0.15
        ok &= met
        print(
            f"wind filter {name}: 1 h at 25 Hz ({len(tr):,} samples) in {best * 1000:.0f} ms"
            f" (best of {repeats}); goal < 150 ms: {'met' if met else 'NOT met'}"
        )
    online = wf.OnlineWindFilter()
    n_live = 25 * 600  # ten minutes, fed as the live path does: 0.2 s batches of 5 samples
    t0 = time.perf_counter()
    for i in range(0, n_live, 5):
        online.update_many(*(a[i : i + 5] if a is not None else None for a in args))
    per_sample_us = (time.perf_counter() - t0) / n_live * 1e6
    met = per_sample_us < 1000.0
    ok &= met
    print(f"wind filter online: {per_sample_us:.0f} us per sample in 5-sample batches")
    print(f"  goal: < 1 ms per sample: {'met' if met else 'NOT met'}")
    return ok


def main(repeats: int = 3) -> int:
    return 0 if _filter(repeats) else 1


if __name__ == "__main__":
    sys.exit(main())
