"""Frames-core throughput: every chapter-2 quantity of N attitude samples.

Times :func:`mavframes.derive.derive` (the frame chain's matrix, ground / wind / air velocity in
body axes, V_a, alpha, beta, course, crab, gamma, gamma_a and theta - alpha, wind speed and
direction, the undefined flags) on a synthetic table of N rows, in its chunked thread pool and
on one thread. The wind estimate is left out (no reported airspeed): it has its own benchmark.

Usage: python bench/bench_frames.py [N]   (default 1,000,000; goal: under 0.5 s on 2 cores)
"""

from __future__ import annotations

import dataclasses
import sys
import time

import numpy as np

from mavframes.derive import DeriveConfig, derive
from mavframes.tables import Aligned, Sources, Vehicle


def synthetic(n: int) -> Aligned:
    rng = np.random.default_rng(0)
    nan = np.full(n, np.nan)
    return Aligned(
        vehicle=Vehicle(1, 1, 1, 3, "FIXED_WING", "ARDUPILOTMEGA"),
        sources=Sources(velocity=("LOCAL_POSITION_NED",), wind=("WIND",)),
        t_unix_s=1.7e9 + np.arange(n) * 0.04,
        t_boot_s=np.arange(n) * 0.04,
        segment=np.zeros(n, np.int32),
        roll=rng.uniform(-1, 1, n),
        pitch=rng.uniform(-0.5, 0.5, n),
        yaw=rng.uniform(-3, 3, n),
        omega_body=rng.normal(0, 0.2, (n, 3)),
        q_wxyz=np.full((n, 4), np.nan),
        position_ned=rng.normal(0, 500, (n, 3)),
        v_ground_ned=rng.normal(0, 15, (n, 3)),
        wind_autopilot_ned=rng.normal(0, 5, (n, 3)),
        wind_autopilot_source=np.ones(n, np.int8),
        airspeed_reported=nan,
        groundspeed_reported=nan,
        aoa_autopilot=nan,
        ssa_autopilot=nan,
        press_abs_pa=nan,
        temperature_k=nan,
        alt_amsl_m=nan,
        lat_deg=nan,
        lon_deg=nan,
        gps_groundspeed_mps=nan,
        gps_course_rad=nan,
        sim_roll=nan,
        sim_pitch=nan,
        sim_yaw=nan,
        undefined=np.zeros(n, np.uint32),
    )


def best_of(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(n: int = 1_000_000, repeats: int = 5) -> float:
    table = synthetic(n)
    cfg = DeriveConfig()
    derive(synthetic(1000), cfg)  # warm-up
    pooled = best_of(lambda: derive(table, cfg), repeats)
    single = best_of(lambda: derive(table, dataclasses.replace(cfg, workers=1)), repeats)
    print(f"derive, {cfg.workers} threads: {n:,} samples in {pooled:.3f} s = {n / pooled:,.0f}/s")
    print(f"derive, 1 thread:  {n:,} samples in {single:.3f} s = {n / single:,.0f}/s")
    verdict = "met" if pooled * 1e6 / n < 0.5 else "NOT met"
    print(f"goal: under 0.5 s for 1,000,000 samples: {verdict}")
    return pooled


if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    sys.exit(0 if main(n) * 1e6 / n < 0.5 else 1)
