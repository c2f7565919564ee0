"""Configuration of one simulated vehicle: :class:`SimConfig`.

Units are SI unless a name says otherwise (``_deg``, ``_s``, ``_mps``). Wind is given the
meteorological way: ``wind_from_deg`` is the direction the wind blows **from**, degrees clockwise
from true north; it veers (turns clockwise) linearly at ``wind_veer_deg_per_min``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

#: 2024-06-01T12:00:00Z: the default wall clock at boot, so generated files are reproducible.
DEFAULT_START_UNIX_S = 1_717_243_200.0
#: ArduPilot SITL's default home (Canberra Model Aircraft Club), latitude/longitude [deg], AMSL [m].
DEFAULT_HOME = (-35.363261, 149.165230, 584.0)


@dataclass(frozen=True)
class SimConfig:
    """One simulated fixed-wing aircraft and its flight.

    Parameters
    ----------
    duration_s
        Flight time [s]; the plan repeats (and keeps going) past its own length.
    airspeed_mps
        True airspeed V_a [m/s], constant through the flight.
    wind_speed_mps, wind_from_deg, wind_down_mps
        Horizontal wind speed [m/s], the direction it blows from [deg, clockwise from north] at
        t = 0, and the vertical wind (NED down component, positive when the air sinks) [m/s].
    wind_veer_deg_per_min
        Linear veer of ``wind_from_deg`` [deg/min] (positive clockwise).
    wind_swing_mps, wind_swing_period_s
        The wind speed swings sinusoidally by +-``wind_swing_mps`` about ``wind_speed_mps``
        with this period [s] (0: steady speed).
    turbulence_mps, turbulence_seed
        Light turbulence: a smooth random horizontal gust field of this RMS per axis [m/s]
        (a sum of sinusoids of periods 2-60 s with random phases from ``turbulence_seed``),
        added to the wind; part of the truth (0: none).
    home_lat_deg, home_lon_deg, home_alt_amsl_m
        Home (the local NED origin) position; the flight starts over home.
    start_alt_agl_m, start_heading_deg
        Height above home [m] and air-relative course chi_a [deg] at t = 0 (already flying).
    sysid, compid
        MAVLink system and component id of the vehicle.
    seed
        Seed of the noise in the secondary sensor messages (IMU, vibration); the flight and the
        primary messages are exact and do not depend on it.
    start_unix_s, boot_offset_s
        Wall clock [s since 1970] when the autopilot booted, and the boot-clock time [s] when
        the flight starts: at flight time t, ``time_boot_ms = 1000 (boot_offset_s + t)`` and the
        tlog wall clock is ``start_unix_s + boot_offset_s + t``. Both are whole milliseconds.
    plan
        Name of the flight plan in :data:`mavframes.sim.plan.PLANS` ("tour", "straight",
        "orbits").
    rates_hz
        Message name -> rate [Hz] overriding :data:`mavframes.sim.messages.DEFAULT_RATES_HZ`
        (0 switches a message off; e.g. ``{"ATTITUDE_QUATERNION": 10}`` switches one on).
    """

    duration_s: float = 300.0
    airspeed_mps: float = 22.0
    wind_speed_mps: float = 5.0
    wind_from_deg: float = 270.0
    wind_veer_deg_per_min: float = 0.0
    wind_down_mps: float = 0.0
    wind_swing_mps: float = 0.0
    wind_swing_period_s: float = 120.0
    turbulence_mps: float = 0.0
    turbulence_seed: int = 0
    home_lat_deg: float = DEFAULT_HOME[0]
    home_lon_deg: float = DEFAULT_HOME[1]
    home_alt_amsl_m: float = DEFAULT_HOME[2]
    start_alt_agl_m: float = 100.0
    start_heading_deg: float = 0.0
    sysid: int = 1
    compid: int = 1
    seed: int = 0
    start_unix_s: float = DEFAULT_START_UNIX_S
    boot_offset_s: float = 90.0
    plan: str = "tour"
    rates_hz: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"duration_s must be positive, got {self.duration_s}")
        if not self.airspeed_mps >= 5.0:
            raise ValueError(f"airspeed_mps must be at least 5 m/s, got {self.airspeed_mps}")
        if not 0 <= self.wind_speed_mps < self.airspeed_mps:
            raise ValueError(
                f"wind_speed_mps must be in [0, airspeed_mps), got {self.wind_speed_mps}"
            )
        if not 0 <= self.wind_swing_mps <= self.wind_speed_mps:
            raise ValueError(
                f"wind_swing_mps must be in [0, wind_speed_mps], got {self.wind_swing_mps}"
            )
        if not self.wind_swing_period_s > 0 or not self.turbulence_mps >= 0:
            raise ValueError("wind_swing_period_s must be positive and turbulence_mps >= 0")
        if not (1 <= self.sysid <= 255 and 0 <= self.compid <= 255):
            raise ValueError(
                f"sysid must be 1..255 and compid 0..255, got {self.sysid}, {self.compid}"
            )
        if self.boot_offset_s < 0:
            raise ValueError(f"boot_offset_s must be >= 0, got {self.boot_offset_s}")
        from mavframes.sim.plan import PLANS  # late: plan imports nothing from here

        if self.plan not in PLANS:
            raise ValueError(f"unknown plan {self.plan!r}; choose one of {sorted(PLANS)}")

    @property
    def boot_offset_ms(self) -> int:
        """``boot_offset_s`` in whole milliseconds."""
        return int(round(self.boot_offset_s * 1000.0))

    @property
    def start_unix_us(self) -> int:
        """``start_unix_s`` in whole microseconds (rounded to a millisecond)."""
        return int(round(self.start_unix_s * 1000.0)) * 1000
