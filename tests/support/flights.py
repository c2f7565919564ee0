"""Synthetic flights as Derived tables, and an .rrd reader, with their fixtures (``flight1``,
``flight2``, ``read_rrd``, ``ns_of``: a plugin, registered in ``tests/conftest.py``).

The flights are built with the frames core from chosen truths (airspeed, heading, climb, bank,
sideslip, wind), so tests can assert on values known before anything is logged. The reader
opens a recording with rerun-sdk's own ``rerun.chunk.RrdReader`` (no viewer) and gives its
columns as NumPy arrays.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from mavframes import frames
from mavframes.derive import no_estimate
from mavframes.frames.geodetic import geodetic_from_local_ned
from mavframes.tables import WIND_SOURCES, Aligned, Derived, Residuals, Sources, Undefined, Vehicle

from support.rrd import Recording

G = 9.80665
T_UNIX0 = 1_700_000_000.0
T_BOOT0 = 120.0
#: Where the synthetic flights' local origin is on the map (lat, lon) [deg].
MAP_ORIGIN_DEG = (47.4, 8.5)

#: Vehicle 1: rows of the NaN stretches, known before the flight is built.
LOW_SPEED_ROWS = slice(0, 80)  # airspeed 1 -> 5 m/s: alpha, beta undefined
NO_WIND_ROWS = slice(300, 350)  # no wind source: V_a, alpha, beta undefined
NO_BOOT_ROWS = slice(5, 10)  # boot clock unknown: log_time only


@dataclass(frozen=True)
class FlightTruth:
    """The chosen truth of a synthetic flight (what the tables were built from)."""

    airspeed: np.ndarray  # (N,) [m/s]
    heading: np.ndarray  # (N,) psi [rad]
    wind_ned: np.ndarray  # (N, 3) [m/s] toward, NaN where no source
    wind_speed_mps: float
    wind_from_deg: float
    # airspeed below 5 m/s: alpha, beta undefined
    low_speed_rows: slice = field(default_factory=lambda: LOW_SPEED_ROWS)
    # no wind source, boot clock unknown (empty slices for a flight without gaps)
    no_wind_rows: slice = field(default_factory=lambda: NO_WIND_ROWS)
    no_boot_rows: slice = field(default_factory=lambda: NO_BOOT_ROWS)


def synthetic_flight(
    sysid: int,
    n: int,
    *,
    dt: float = 0.1,
    va_max: float = 21.0,
    psi0_deg: float = 20.0,
    turn_rate: float = 0.08,
    climb_deg: float = 5.0,
    alpha0_deg: float = 4.0,
    sideslip_deg: float = 2.0,
    wind_speed: float = 6.0,
    wind_from_deg: float = 270.0,
    wind_source: str = "WIND",
    start_ned: tuple[float, float, float] = (0.0, 0.0, 0.0),
    with_gaps: bool = True,
    with_aoa_ssa: bool = True,
) -> tuple[Derived, FlightTruth]:
    """A climbing turn through a steady wind, as the Derived table ``derive()`` would give.

    Airspeed ramps from 1 m/s to ``va_max`` (so the first rows are below the 5 m/s alpha/beta
    threshold), the heading turns at ``turn_rate`` after 15 s, the air velocity climbs at
    ``climb_deg`` after 10 s and points ``sideslip_deg`` right of the heading. With
    ``with_gaps``, :data:`NO_WIND_ROWS` have no wind source and :data:`NO_BOOT_ROWS` no boot time.
    """
    t = np.arange(n) * dt
    va = np.clip(1.0 + 0.5 * t, 0.0, va_max)
    psi = frames.wrap_pi(np.deg2rad(psi0_deg) + turn_rate * np.clip(t - 15.0, 0.0, None))
    gamma_a = np.where(t > 10.0, np.deg2rad(climb_deg), 0.0)
    rate = np.where(t > 15.0, turn_rate, 0.0)
    phi = np.arctan(va * rate / G)
    theta = gamma_a + np.deg2rad(alpha0_deg)
    track = psi + np.deg2rad(sideslip_deg)
    v_air_ned = va[:, None] * np.stack(
        [np.cos(gamma_a) * np.cos(track), np.cos(gamma_a) * np.sin(track), -np.sin(gamma_a)], axis=1
    )
    wind_true = np.broadcast_to(frames.wind_ned_from_meteo(wind_speed, wind_from_deg), (n, 3))
    v_ground = v_air_ned + wind_true
    position = np.asarray(start_ned) + np.cumsum(v_ground * dt, axis=0) - v_ground[0] * dt

    source = np.full(n, WIND_SOURCES.index(wind_source), dtype=np.int8)
    wind = np.array(wind_true, dtype=np.float64)
    t_boot = T_BOOT0 + t
    if with_gaps:
        source[NO_WIND_ROWS] = 0
        wind[NO_WIND_ROWS] = np.nan
        t_boot[NO_BOOT_ROWS] = np.nan

    R = frames.rot_body_from_ned(phi, theta, psi)
    ad = frames.air_data(R, v_ground, wind)
    course = frames.course(v_ground)
    wind_speed_h, wind_from = frames.meteo_from_wind_ned(wind)
    undefined = np.zeros(n, dtype=np.uint32)
    with np.errstate(invalid="ignore"):
        undefined[ad.airspeed < frames.MIN_AIRSPEED_MPS] |= np.uint32(Undefined.LOW_AIRSPEED)
    undefined[source == 0] |= np.uint32(Undefined.NO_WIND)
    if not with_aoa_ssa:
        undefined |= np.uint32(Undefined.NO_AOA_SSA)
    nan = np.full(n, np.nan)
    lat_deg, lon_deg = geodetic_from_local_ned(*MAP_ORIGIN_DEG, position[:, 0], position[:, 1])
    aligned = Aligned(
        vehicle=Vehicle(
            sysid=sysid,
            compid=1,
            mav_type=1,
            autopilot=3,
            type_name="FIXED_WING",
            autopilot_name="ARDUPILOTMEGA",
        ),
        sources=Sources(
            attitude="ATTITUDE_QUATERNION",
            velocity=("LOCAL_POSITION_NED",),
            position="LOCAL_POSITION_NED",
            airspeed="VFR_HUD",
            airspeed_kind="EAS",
            wind=(wind_source,),
            aoa_ssa="AOA_SSA" if with_aoa_ssa else "none",
        ),
        t_unix_s=T_UNIX0 + t,
        t_boot_s=t_boot,
        segment=np.zeros(n, dtype=np.int32),
        roll=phi,
        pitch=theta,
        yaw=psi,
        omega_body=np.zeros((n, 3)),
        q_wxyz=frames.quat_from_euler(phi, theta, psi),
        position_ned=position,
        v_ground_ned=v_ground,
        wind_autopilot_ned=wind,
        wind_autopilot_source=source,
        airspeed_reported=0.97 * va,
        groundspeed_reported=np.hypot(v_ground[:, 0], v_ground[:, 1]),
        aoa_autopilot=ad.alpha + np.deg2rad(0.3) if with_aoa_ssa else nan,
        ssa_autopilot=ad.beta - np.deg2rad(0.2) if with_aoa_ssa else nan,
        press_abs_pa=nan,
        temperature_k=nan,
        alt_amsl_m=100.0 - position[:, 2],
        lat_deg=lat_deg,
        lon_deg=lon_deg,
        gps_groundspeed_mps=nan,
        gps_course_rad=nan,
        sim_roll=nan,
        sim_pitch=nan,
        sim_yaw=nan,
        lateral_accel_mps2=nan,
        undefined=undefined.copy(),
    )
    derived = Derived(
        aligned=aligned,
        R_body_from_ned=R,
        v_ground_body=ad.v_ground_body,
        wind_ned=wind,
        wind_source=source,
        wind_body=ad.wind_body,
        v_air_body=ad.v_air_body,
        v_air_ned=ad.v_air_ned,
        groundspeed_3d=frames.speed(v_ground),
        airspeed_tas=ad.airspeed,
        airspeed_reported_tas=nan,
        alpha=ad.alpha,
        beta=ad.beta,
        course=course,
        crab=frames.crab_angle(course, psi),
        flight_path=frames.flight_path_angle(v_ground),
        air_flight_path=ad.air_flight_path,
        air_flight_path_wings_level=theta - ad.alpha,
        wind_speed_horizontal=wind_speed_h,
        wind_from_deg=wind_from,
        wind_estimate=no_estimate(n),
        residuals=Residuals(nan, nan, nan, nan),
        undefined=undefined,
    )
    gaps = {} if with_gaps else {"no_wind_rows": slice(0, 0), "no_boot_rows": slice(0, 0)}
    return derived, FlightTruth(va, psi, wind, wind_speed, wind_from_deg, **gaps)


def flight_one() -> tuple[Derived, FlightTruth]:
    """Vehicle sys1: 600 rows (60 s), wind 6 m/s from 270 deg (WIND), with the NaN stretches."""
    return synthetic_flight(1, 600)


def flight_two() -> tuple[Derived, FlightTruth]:
    """Vehicle sys2: 400 rows, a gentler turn elsewhere, WIND_COV from 200 deg, no AOA_SSA."""
    return synthetic_flight(
        2,
        400,
        va_max=18.0,
        psi0_deg=135.0,
        turn_rate=0.05,
        climb_deg=2.0,
        sideslip_deg=-1.0,
        wind_speed=4.0,
        wind_from_deg=200.0,
        wind_source="WIND_COV",
        start_ned=(300.0, -200.0, -80.0),
        with_gaps=False,
        with_aoa_ssa=False,
    )


@pytest.fixture(scope="session")
def flight1() -> tuple[Derived, FlightTruth]:
    return flight_one()


@pytest.fixture(scope="session")
def flight2() -> tuple[Derived, FlightTruth]:
    return flight_two()


# ---------------------------------------------------------------------------------------------
# Reading a recording back.


@pytest.fixture(scope="session")
def read_rrd():
    """Callable: path of a .rrd -> :class:`Recording`."""
    return Recording


@pytest.fixture(scope="session")
def ns_of():
    """Callable: seconds -> the int64 nanoseconds of a Rerun timeline."""
    return log_time_ns


def log_time_ns(t_unix_s: np.ndarray) -> np.ndarray:
    """The int64 nanoseconds Rerun stores for a ``timestamp=`` time column of seconds."""
    return np.round(np.asarray(t_unix_s) * 1e9).astype(np.int64)
