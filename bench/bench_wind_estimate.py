"""Wind-estimator throughput and memory: the recursive filter on a 1-hour log, the batch windows
on N samples, and both online forms.

Usage: python bench/bench_wind_estimate.py [N]   (default 1,000,000)

Goals (2 cores):

* the wind filter (the default estimator): causal and RTS-smoothed runs over a 1-hour flight
  with 25 Hz attitude (90,000 samples) each under 0.15 s, so that replaying that hour stays
  within the project's 2 s whole-process goal (the smoothed run is what replay does);
* each window batch mode (causal, centred) under 3 s for 1,000,000 samples with a peak of under
  1.5 GB of NumPy memory; the online forms under 1 ms per sample.

Exits 1 when a goal is missed.
"""

from __future__ import annotations

import sys
import time
import tracemalloc

import numpy as np

from mavframes import frames
from mavframes.frames import wind_filter as wf
from mavframes.frames.wind_estimate import OnlineWindEstimator, estimate_wind

G = 9.80665


def circling_flight(n: int, rate_hz: float = 25.0, seed: int = 0):
    """n samples of a 20 m/s aircraft turning at 30 deg of bank in a 6 m/s wind, with noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate_hz
    bank = np.deg2rad(30.0)
    chi = G * np.tan(bank) / 20.0 * t
    R = frames.rot_body_from_ned(bank, 0.05, chi)
    v_air_ned = frames.body_to_ned(R, np.broadcast_to([20.0, 0.0, 0.0], (n, 3)))
    wind = frames.wind_ned_from_meteo(6.0, 250.0)
    v_ground = v_air_ned + wind + rng.normal(0.0, 0.2, (n, 3))
    airspeed = 20.0 / 1.05 + rng.normal(0.0, 0.2, n)
    return t, v_ground, airspeed, R


def _batch(args, centred: bool, repeats: int) -> tuple[float, float]:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        estimate_wind(*args, centred=centred)
        best = min(best, time.perf_counter() - t0)
    tracemalloc.start()
    estimate_wind(*args, centred=centred)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return best, peak / 2**20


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


def main(n: int = 1_000_000, repeats: int = 3, n_online: int = 20_000) -> int:
    ok = _filter(repeats)
    args = circling_flight(n)
    estimate_wind(*(a[:1000] for a in args))  # warm up
    for centred in (False, True):
        best, peak_mib = _batch(args, centred, repeats)
        name = "centred" if centred else "causal"
        print(
            f"batch {name}: {n:,} samples in {best:.3f} s (best of {repeats}) = "
            f"{n / best:,.0f} samples/s; peak NumPy memory {peak_mib:,.0f} MiB"
        )
        met = best * 1e6 / n < 3.0 and peak_mib * 1e6 / n < 1536
        ok &= met
        print(f"  goal: < 3 s and < 1.5 GB per 1,000,000 samples: {'met' if met else 'NOT met'}")

    t, v, va, R = (a[:n_online] for a in args)
    online = OnlineWindEstimator()
    t0 = time.perf_counter()
    for i in range(n_online):
        online.update(t[i], v[i], va[i], R[i])
    per_sample_us = (time.perf_counter() - t0) / n_online * 1e6
    met = per_sample_us < 1000.0
    ok &= met
    print(f"online: {per_sample_us:.0f} us per sample ({n_online:,} samples)")
    print(f"  goal: < 1 ms per sample: {'met' if met else 'NOT met'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000))
