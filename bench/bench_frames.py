"""Frames-core throughput: every chapter-2 quantity for N samples, vectorised.

Usage: python bench/bench_frames.py [N]   (default 1,000,000; goal: under 0.5 s on 2 cores)
"""

from __future__ import annotations

import sys
import time

import numpy as np

from mavframes import frames as fr


def derive_all(roll, pitch, yaw, v_ground_ned, wind_ned):
    R = fr.rot_body_from_ned(roll, pitch, yaw)
    ad = fr.air_data(R, v_ground_ned, wind_ned)
    chi = fr.course(v_ground_ned)
    return dict(
        R=R,
        ad=ad,
        course=chi,
        crab=fr.crab_angle(chi, yaw),
        gamma=fr.flight_path_angle(v_ground_ned),
        gamma_a_wings_level=pitch - ad.alpha,
        groundspeed=fr.speed(v_ground_ned),
        wind=fr.meteo_from_wind_ned(wind_ned),
    )


def main(n: int = 1_000_000, repeats: int = 5) -> float:
    rng = np.random.default_rng(0)
    roll, pitch, yaw = rng.uniform(-1, 1, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-3, 3, n)
    v_ground_ned = rng.normal(0, 15, (n, 3))
    wind_ned = rng.normal(0, 5, (n, 3))
    derive_all(roll[:1000], pitch[:1000], yaw[:1000], v_ground_ned[:1000], wind_ned[:1000])
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        derive_all(roll, pitch, yaw, v_ground_ned, wind_ned)
        best = min(best, time.perf_counter() - t0)
    print(f"frames core: {n:,} samples in {best:.3f} s (best of {repeats}) = {n / best:,.0f} samples/s")
    print("goal: < 0.5 s for 1,000,000 samples:", "met" if best * 1e6 / n < 0.5 else "NOT met")
    return best


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000)
