"""A flight whose truth comes from an independent flight-dynamics model: JSBSim.

:func:`fly` trims a JSBSim aircraft (``c172x`` by default: the bundled models include no small
UAV) in a steady wind that is set by construction, flies it with a small autopilot written here
(airspeed by throttle, altitude by pitch, bank by aileron, sideslip to zero by rudder) through a
schedule of straight legs and full turns, and records JSBSim's own state at a fixed rate as SI
arrays. :func:`write_tlog` encodes such a flight as an ArduPlane-like MAVLink 2 telemetry log
with pymavlink, so the whole pipeline can be held to JSBSim's truth.

JSBSim's wind is set through ``atmosphere/wind-north-fps`` and ``atmosphere/wind-east-fps``: the
velocity of the air mass over the ground in NED, the direction it blows **toward** (JSBSim's
``atmosphere/psiw-rad`` is that "toward" heading, ``atan2(w_e, w_n)``; FGWinds.cpp says so and
the sanity tests check it against ``velocities/v-north-fps`` minus the air velocity).

Frames and units follow the project: NED, radians, m, m/s, Pa, K; body axes x nose, y right
wing, z belly.
"""

from __future__ import annotations

import functools
import math
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mavframes import frames

F64 = NDArray[np.float64]

FT_M = 0.3048
PSF_PA = 47.88025898
SLUGFT3_KGPM3 = 515.3788184
KT_MPS = 1852.0 / 3600.0
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3

#: Simulation step [s] and the recording rate [Hz] (every 4th step).
DT_S = 0.01
RECORD_HZ = 25.0


@dataclass(frozen=True)
class Leg:
    """One piece of the flight plan.

    A straight leg (``bank_deg == 0``) lasts ``duration_s``. A turning leg holds ``bank_deg``
    (positive: right wing down, a right turn) until the heading has turned by ``turn_deg``
    (the magnitude counts; the direction follows the bank), then rolls out.

    ``beta_deg`` is the sideslip the rudder holds (0: coordinated). On a straight leg a
    non-zero one is a steady-heading slip: the ailerons then hold the leg's initial heading and
    the aircraft banks as much as the slip needs; in a turn it makes the turn uncoordinated.
    """

    bank_deg: float = 0.0
    turn_deg: float = 0.0
    duration_s: float = 0.0
    beta_deg: float = 0.0


def box_legs(
    leg_s: tuple[float, ...] = (75.0, 60.0, 90.0, 70.0),
    bank_deg: float = 25.0,
    slips_deg: tuple[float, ...] = (),
    skid_beta_deg: float = 0.0,
    laps: int = 1,
) -> tuple[Leg, ...]:
    """A survey box: straight legs of ``leg_s`` joined by 90 deg right turns at ``bank_deg``.

    ``slips_deg`` puts a 20 s steady-heading slip of that sideslip in the middle of the first
    legs (one per leg); ``skid_beta_deg`` flies the third turn with that sideslip.
    """
    legs: list[Leg] = []
    for _ in range(laps):
        for i, d in enumerate(leg_s):
            if i < len(slips_deg) and slips_deg[i]:
                half = (d - 20.0) / 2.0
                legs += [
                    Leg(duration_s=half),
                    Leg(duration_s=20.0, beta_deg=slips_deg[i]),
                    Leg(duration_s=half),
                ]
            else:
                legs.append(Leg(duration_s=d))
            beta = skid_beta_deg if i == 2 else 0.0
            legs.append(Leg(bank_deg=bank_deg, turn_deg=90.0, beta_deg=beta))
    return tuple(legs)


#: Default plan: straight, two full right turns, straight, one full left turn, straight.
DEFAULT_LEGS: tuple[Leg, ...] = (
    Leg(duration_s=20.0),
    Leg(bank_deg=30.0, turn_deg=720.0),
    Leg(duration_s=15.0),
    Leg(bank_deg=-30.0, turn_deg=360.0),
    Leg(duration_s=15.0),
)


@dataclass(frozen=True)
class JSBSimFlight:
    """JSBSim's own state, N samples at :data:`RECORD_HZ`, SI units, frames named.

    ``wind_ned`` is the wind JSBSim applied (toward); ``v_air_body`` JSBSim's air-relative body
    velocity (``velocities/u|v|w-aero-fps``); ``alpha``, ``beta`` its ``aero/alpha-rad`` and
    ``aero/beta-rad``; ``tas_mps``, ``eas_mps``, ``cas_mps`` its true, equivalent and calibrated
    airspeeds. ``position_ned`` is the local NED position [m] from the first sample (a tangent
    plane at the first fix, from JSBSim's geodetic position). ``t_s`` starts at 0 at the first
    recorded sample; the trim run-in before it is not recorded.
    """

    aircraft: str
    t_s: F64  # (N,) [s]
    roll: F64  # (N,) phi [rad]
    pitch: F64  # (N,) theta [rad]
    yaw: F64  # (N,) psi [rad], (-pi, pi]
    omega_body: F64  # (N, 3) p, q, r [rad/s]
    v_ground_ned: F64  # (N, 3) [m/s]
    wind_ned: F64  # (N, 3) [m/s] toward
    v_air_body: F64  # (N, 3) (u_r, v_r, w_r) [m/s]
    alpha: F64  # (N,) [rad]
    beta: F64  # (N,) [rad]
    tas_mps: F64  # (N,)
    eas_mps: F64  # (N,)
    cas_mps: F64  # (N,)
    lat_deg: F64  # (N,) geodetic
    lon_deg: F64  # (N,)
    alt_amsl_m: F64  # (N,)
    position_ned: F64  # (N, 3) [m]
    press_abs_pa: F64  # (N,) static pressure
    qbar_pa: F64  # (N,) dynamic pressure
    temperature_k: F64  # (N,)
    density_kgpm3: F64  # (N,)
    throttle: F64  # (N,) 0..1
    bank_cmd: F64  # (N,) the autopilot's bank command [rad]
    psiw_rad: F64  # (N,) JSBSim's own wind heading atmosphere/psiw-rad, as it reports it
    #: (N, 3) specific force in body axes [m/s^2], what an IMU at the centre of gravity reads
    #: (JSBSim's load factors Nx, Ny, Nz times g; Nz is positive up, so z is -Nz g)
    accel_body_mps2: F64 = field(default_factory=lambda: np.zeros((0, 3)))
    legs: tuple[Leg, ...] = field(default=DEFAULT_LEGS)

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def R_body_from_ned(self) -> F64:
        """(N, 3, 3) attitude from JSBSim's Euler angles."""
        return frames.rot_body_from_ned(self.roll, self.pitch, self.yaw)


_PROPS = {
    "roll": "attitude/phi-rad",
    "pitch": "attitude/theta-rad",
    "yaw": "attitude/psi-rad",
    "p": "velocities/p-rad_sec",
    "q": "velocities/q-rad_sec",
    "r": "velocities/r-rad_sec",
    "vn": "velocities/v-north-fps",
    "ve": "velocities/v-east-fps",
    "vd": "velocities/v-down-fps",
    "wn": "atmosphere/total-wind-north-fps",
    "we": "atmosphere/total-wind-east-fps",
    "wd": "atmosphere/total-wind-down-fps",
    "ur": "velocities/u-aero-fps",
    "vr": "velocities/v-aero-fps",
    "wr": "velocities/w-aero-fps",
    "alpha": "aero/alpha-rad",
    "beta": "aero/beta-rad",
    "tas": "velocities/vtrue-fps",
    "eas": "velocities/ve-fps",
    "cas": "velocities/vc-fps",
    "lat": "position/lat-geod-deg",
    "lon": "position/long-gc-deg",
    "alt": "position/h-sl-ft",
    "p_static": "atmosphere/P-psf",
    "qbar": "aero/qbar-psf",
    "temp": "atmosphere/T-R",
    "rho": "atmosphere/rho-slugs_ft3",
    "throttle": "fcs/throttle-cmd-norm",
    "psiw": "atmosphere/psiw-rad",
    "nx": "accelerations/Nx",
    "ny": "accelerations/Ny",
    "nz": "accelerations/Nz",
}


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class _Autopilot:
    """PI/PD loops: throttle holds TAS, pitch holds altitude, aileron holds bank, rudder beta=0."""

    def __init__(self, fdm, airspeed_mps: float, alt_m: float) -> None:
        self.fdm = fdm
        self.v_cmd = airspeed_mps
        self.h_cmd = alt_m
        self.trim = {
            k: fdm[f"fcs/{k}-cmd-norm"] for k in ("aileron", "elevator", "rudder", "throttle")
        }
        self.theta0 = fdm["attitude/theta-rad"]
        self.i_v = self.i_hdot = self.i_beta = 0.0
        self.bank_cmd = 0.0

    def step(self, bank_target: float, dt: float, beta_cmd: float = 0.0) -> None:
        f = self.fdm
        # Roll toward the target bank at most 10 deg/s.
        step = math.radians(10.0) * dt
        self.bank_cmd += _clip(bank_target - self.bank_cmd, -step, step)
        phi, theta = f["attitude/phi-rad"], f["attitude/theta-rad"]
        p, q = f["velocities/p-rad_sec"], f["velocities/q-rad_sec"]
        beta = f["aero/beta-rad"]
        v = f["velocities/vtrue-fps"] * FT_M
        h = f["position/h-sl-ft"] * FT_M
        hdot = -f["velocities/v-down-fps"] * FT_M

        ail = self.trim["aileron"] + 2.0 * (self.bank_cmd - phi) - 0.3 * p
        self.i_beta += (beta - beta_cmd) * dt
        rud = self.trim["rudder"] - 4.0 * (beta - beta_cmd) - 2.0 * self.i_beta
        hdot_cmd = _clip(0.25 * (self.h_cmd - h), -3.0, 3.0)
        e_hdot = hdot_cmd - hdot
        self.i_hdot += e_hdot * dt
        theta_cmd = self.theta0 + 0.01 * e_hdot + 0.01 * self.i_hdot
        elev = self.trim["elevator"] - 4.0 * (theta_cmd - theta) + 0.8 * q
        e_v = self.v_cmd - v
        self.i_v += e_v * dt
        thr = self.trim["throttle"] + 0.08 * e_v + 0.02 * self.i_v

        f["fcs/aileron-cmd-norm"] = _clip(ail, -1.0, 1.0)
        f["fcs/rudder-cmd-norm"] = _clip(rud, -1.0, 1.0)
        f["fcs/elevator-cmd-norm"] = _clip(elev, -1.0, 1.0)
        f["fcs/throttle-cmd-norm"] = _clip(thr, 0.0, 1.0)


def _set_wind(fdm, wind_ned: F64) -> None:
    fdm["atmosphere/wind-north-fps"] = float(wind_ned[0]) / FT_M
    fdm["atmosphere/wind-east-fps"] = float(wind_ned[1]) / FT_M
    fdm["atmosphere/wind-down-fps"] = float(wind_ned[2]) / FT_M


class _Wind:
    """The wind of a flight, computed a block of steps at a time (vectorised).

    The mean wind veers at ``veer_deg_per_min`` and its speed swings sinusoidally by
    ``swing_mps`` with period ``swing_period_s``; light turbulence adds a smooth random gust
    field of ``turbulence_mps`` RMS per horizontal axis (12 sinusoids of periods 2-60 s, random
    phases from ``seed``), as the built-in simulator does.
    """

    BLOCK = 4096

    def __init__(
        self,
        speed_mps: float,
        from_deg: float,
        veer_deg_per_min: float = 0.0,
        swing_mps: float = 0.0,
        swing_period_s: float = 120.0,
        turbulence_mps: float = 0.0,
        seed: int = 0,
    ) -> None:
        self.speed, self.from_deg, self.rate = speed_mps, from_deg, veer_deg_per_min
        self.swing, self.omega_swing = swing_mps, 2.0 * math.pi / swing_period_s
        periods = np.geomspace(2.0, 60.0, 12)
        amp = np.sqrt(periods)
        self.gust_amp = amp * (turbulence_mps / np.sqrt(0.5 * np.sum(amp**2)))
        self.gust_omega = 2.0 * np.pi / periods
        self.gust_phase = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, (12, 2))
        self.steady = not (veer_deg_per_min or swing_mps or turbulence_mps)
        self.block = -1
        self.table = np.empty((0, 3))

    def at(self, step_i: int) -> F64:
        block, i = divmod(step_i, self.BLOCK)
        if block != self.block:
            t_s = (block * self.BLOCK + np.arange(self.BLOCK)) * DT_S
            speed = self.speed + self.swing * np.sin(self.omega_swing * t_s)
            self.table = frames.wind_ned_from_meteo(speed, self.from_deg + self.rate * t_s / 60.0)
            arg = self.gust_omega[None, :, None] * t_s[:, None, None] + self.gust_phase[None]
            self.table[:, :2] += np.einsum("k,nkj->nj", self.gust_amp, np.sin(arg))
            self.block = block
        return self.table[i]


def _local_ned(lat_deg: F64, lon_deg: F64, alt_m: F64) -> F64:
    """Tangent-plane NED [m] of geodetic points, origin at the first (WGS-84 radii there)."""
    lat0 = np.deg2rad(lat_deg[0])
    s2 = np.sin(lat0) ** 2
    r_meridian = WGS84_A_M * (1 - WGS84_E2) / (1 - WGS84_E2 * s2) ** 1.5
    r_normal = WGS84_A_M / np.sqrt(1 - WGS84_E2 * s2)
    north = np.deg2rad(lat_deg - lat_deg[0]) * (r_meridian + alt_m[0])
    east = np.deg2rad(lon_deg - lon_deg[0]) * (r_normal + alt_m[0]) * np.cos(lat0)
    return np.stack([north, east, -(alt_m - alt_m[0])], axis=-1)


def fly(
    *,
    aircraft: str = "c172x",
    wind_speed_mps: float = 8.0,
    wind_from_deg: float = 250.0,
    wind_veer_deg_per_min: float = 0.0,
    wind_swing_mps: float = 0.0,
    wind_swing_period_s: float = 120.0,
    turbulence_mps: float = 0.0,
    turbulence_seed: int = 0,
    airspeed_mps: float = 40.0,
    alt_m: float = 1000.0,
    heading_deg: float = 0.0,
    legs: tuple[Leg, ...] = DEFAULT_LEGS,
    run_in_s: float = 30.0,
    lat0_deg: float = 47.0,
    lon0_deg: float = 8.0,
) -> JSBSimFlight:
    """Trim, settle for ``run_in_s`` (not recorded), then fly ``legs`` and record at 25 Hz.

    The wind is horizontal, ``wind_speed_mps`` from ``wind_from_deg`` (meteorological), turned
    clockwise at ``wind_veer_deg_per_min`` from the first recorded sample on, its speed swinging
    and gusting as :class:`_Wind` says (all part of the recorded truth). ``airspeed_mps`` is
    the true airspeed the autopilot holds, ``alt_m`` the altitude above mean sea level.
    """
    import jsbsim  # a test dependency: imported here so the module loads without it

    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model(aircraft)
    # The model's own <output> would write a CSV into the working folder.
    fdm.set_output_filename(0, os.devnull)
    fdm.disable_output()
    fdm.set_dt(DT_S)
    fdm["ic/h-sl-ft"] = alt_m / FT_M
    fdm["ic/vt-fps"] = airspeed_mps / FT_M
    fdm["ic/psi-true-deg"] = heading_deg
    fdm["ic/lat-geod-deg"] = lat0_deg
    fdm["ic/long-gc-deg"] = lon0_deg
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    # Trimmed in calm air (a trim in a crosswind needs a large sideslip and often fails; the
    # trim also restarts from the initial conditions, wind included), then the wind is ramped
    # in over the first half of the run-in while the autopilot settles.
    fdm["simulation/do_simple_trim"] = 1
    ap = _Autopilot(fdm, airspeed_mps, alt_m)
    wind0 = frames.wind_ned_from_meteo(wind_speed_mps, wind_from_deg)
    n_run_in = int(round(run_in_s / DT_S))
    for i in range(n_run_in):
        _set_wind(fdm, wind0 * min(1.0, 2.0 * (i + 1) / n_run_in))
        ap.step(0.0, DT_S)
        fdm.run()

    every = int(round(1.0 / (RECORD_HZ * DT_S)))
    wind = _Wind(
        wind_speed_mps,
        wind_from_deg,
        wind_veer_deg_per_min,
        wind_swing_mps,
        wind_swing_period_s,
        turbulence_mps,
        turbulence_seed,
    )
    rec: dict[str, list[float]] = {k: [] for k in _PROPS}
    rec["bank_cmd"] = []
    step_i = 0
    for leg in legs:
        bank = math.radians(leg.bank_deg)
        beta_cmd = math.radians(leg.beta_deg)
        psi_prev = psi_hold = fdm["attitude/psi-rad"]
        turned = 0.0
        t_leg = 0.0
        while True:
            if bank == 0.0:
                if t_leg >= leg.duration_s:
                    break
            elif turned >= math.radians(abs(leg.turn_deg)):
                break
            if step_i % every == 0:
                for k, prop in _PROPS.items():
                    rec[k].append(fdm[prop])
                rec["bank_cmd"].append(ap.bank_cmd)
            if not wind.steady:
                _set_wind(fdm, wind.at(step_i))
            target = bank
            if bank == 0.0 and beta_cmd:  # steady-heading slip: the ailerons hold the heading
                err = math.remainder(psi_hold - fdm["attitude/psi-rad"], 2.0 * math.pi)
                target = _clip(1.5 * err - 0.8 * fdm["velocities/r-rad_sec"], -0.5, 0.5)
            ap.step(target, DT_S, beta_cmd)
            fdm.run()
            step_i += 1
            t_leg += DT_S
            psi = fdm["attitude/psi-rad"]
            turned += abs(math.remainder(psi - psi_prev, 2.0 * math.pi))
            psi_prev = psi

    a = {k: np.asarray(v, dtype=np.float64) for k, v in rec.items()}
    n = a["roll"].shape[0]
    alt = a["alt"] * FT_M
    return JSBSimFlight(
        aircraft=aircraft,
        t_s=np.arange(n) / RECORD_HZ,
        roll=a["roll"],
        pitch=a["pitch"],
        yaw=frames.wrap_pi(a["yaw"]),
        omega_body=np.stack([a["p"], a["q"], a["r"]], axis=-1),
        v_ground_ned=np.stack([a["vn"], a["ve"], a["vd"]], axis=-1) * FT_M,
        wind_ned=np.stack([a["wn"], a["we"], a["wd"]], axis=-1) * FT_M,
        v_air_body=np.stack([a["ur"], a["vr"], a["wr"]], axis=-1) * FT_M,
        alpha=a["alpha"],
        beta=a["beta"],
        tas_mps=a["tas"] * FT_M,
        eas_mps=a["eas"] * FT_M,
        cas_mps=a["cas"] * FT_M,
        lat_deg=a["lat"],
        lon_deg=a["lon"],
        alt_amsl_m=alt,
        position_ned=_local_ned(a["lat"], a["lon"], alt),
        press_abs_pa=a["p_static"] * PSF_PA,
        qbar_pa=a["qbar"] * PSF_PA,
        temperature_k=a["temp"] * (5.0 / 9.0),
        density_kgpm3=a["rho"] * SLUGFT3_KGPM3,
        throttle=a["throttle"],
        bank_cmd=a["bank_cmd"],
        psiw_rad=a["psiw"],
        accel_body_mps2=np.stack([a["nx"], a["ny"], -a["nz"]], axis=-1) * 9.80665,
        legs=legs,
    )


@functools.lru_cache(maxsize=4)
def standard_flight(wind_veer_deg_per_min: float = 0.0) -> JSBSimFlight:
    """The default flight (8 m/s from 250 deg, 40 m/s TAS at 1000 m), cached per process."""
    return fly(wind_veer_deg_per_min=wind_veer_deg_per_min)


class _TlogFile:
    """File-like sink for ``MAVLink.send``: each frame is written after its 8-byte timestamp."""

    def __init__(self, fh) -> None:
        self.fh = fh
        self.t_unix_us = 0

    def write(self, buf: bytes) -> None:
        self.fh.write(struct.pack(">Q", self.t_unix_us) + bytes(buf))


#: Messages per recorded sample: these every sample (25 Hz), the rest less often.
EVERY_SAMPLE = ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "VFR_HUD", "AOA_SSA")
SCALED_PRESSURE_EVERY = 5  # 5 Hz
WIND_EVERY = 5  # 5 Hz
HEARTBEAT_EVERY = 25  # 1 Hz


def write_tlog(
    path: str | Path,
    flight: JSBSimFlight,
    with_wind: bool = False,
    *,
    t0_unix_s: float = 1_700_000_000.0,
    boot_s: float = 120.0,
    sysid: int = 1,
    compid: int = 1,
    eas_scale: float = 1.0,
    params: dict[str, float] | None = None,
    with_imu: bool = False,
) -> dict[str, int]:
    """Encode ``flight`` as an ArduPlane-like MAVLink 2 ``.tlog``; the count of each message.

    Each record is an 8-byte big-endian timestamp (microseconds since 1970; sample ``i`` at
    ``t0_unix_s + t_s[i]``) followed by one MAVLink 2 frame (ardupilotmega dialect, encoded by
    pymavlink). The autopilot clock reads ``boot_s + t_s``. Per sample: ATTITUDE,
    GLOBAL_POSITION_INT (home = the first sample), LOCAL_POSITION_NED, VFR_HUD (airspeed = EAS
    as ArduPlane sends it, heading in integer degrees), AOA_SSA (JSBSim's alpha and beta in
    degrees); at 5 Hz SCALED_PRESSURE (hPa, cdegC) and, with ``with_wind``, WIND (direction the
    wind comes from in -180..180 as ArduPilot sends it, horizontal speed, ``speed_z`` the down
    component); a fixed-wing ArduPilot HEARTBEAT at 1 Hz (armed, AUTO).

    ``eas_scale`` makes the pitot read wrong: VFR_HUD.airspeed and SCALED_PRESSURE's
    differential pressure report ``eas_scale`` times the true EAS (so the true airspeed scale
    of the log is ``1 / eas_scale``). ``params`` are sent once as PARAM_VALUE messages at the
    start, as a ground station's parameter download would have logged them. ``with_imu`` adds
    RAW_IMU per sample: JSBSim's specific force at the centre of gravity [mG] and body rates
    [mrad/s], as ArduPilot sends them.
    """
    from pymavlink.dialects.v20 import ardupilotmega as apm  # test dependency, loaded lazily

    f = flight
    yaw_deg = frames.wrap_360_deg(np.rad2deg(f.yaw))
    wind_speed, wind_from_deg = frames.meteo_from_wind_ned(f.wind_ned)
    wind_dir = np.nan_to_num(frames.wrap_180_deg(wind_from_deg), nan=0.0)
    alpha_deg, beta_deg = np.rad2deg(f.alpha), np.rad2deg(f.beta)
    ground_speed = np.hypot(f.v_ground_ned[:, 0], f.v_ground_ned[:, 1])
    home_alt = f.alt_amsl_m[0]
    counts: dict[str, int] = {}

    with open(path, "wb") as fh:
        sink = _TlogFile(fh)
        mav = apm.MAVLink(sink, srcSystem=sysid, srcComponent=compid)

        def send(msg) -> None:
            mav.send(msg)
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1

        for j, (name, value) in enumerate((params or {}).items()):
            sink.t_unix_us = int(round(t0_unix_s * 1e6))
            send(
                mav.param_value_encode(
                    name.encode(), float(value), apm.MAV_PARAM_TYPE_REAL32, len(params), j
                )
            )
        for i in range(len(f)):
            t = float(f.t_s[i])
            sink.t_unix_us = int(round((t0_unix_s + t) * 1e6))
            boot_ms = int(round((boot_s + t) * 1e3))
            vn, ve, vd = (float(x) for x in f.v_ground_ned[i])
            if i % HEARTBEAT_EVERY == 0:
                send(
                    mav.heartbeat_encode(
                        apm.MAV_TYPE_FIXED_WING,
                        apm.MAV_AUTOPILOT_ARDUPILOTMEGA,
                        apm.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | apm.MAV_MODE_FLAG_SAFETY_ARMED,
                        10,  # ArduPlane AUTO
                        apm.MAV_STATE_ACTIVE,
                    )
                )
            p, q, r = (float(x) for x in f.omega_body[i])
            send(mav.attitude_encode(boot_ms, f.roll[i], f.pitch[i], f.yaw[i], p, q, r))
            send(
                mav.global_position_int_encode(
                    boot_ms,
                    int(round(f.lat_deg[i] * 1e7)),
                    int(round(f.lon_deg[i] * 1e7)),
                    int(round(f.alt_amsl_m[i] * 1e3)),
                    int(round((f.alt_amsl_m[i] - home_alt) * 1e3)),
                    int(round(vn * 100)),
                    int(round(ve * 100)),
                    int(round(vd * 100)),
                    int(round(yaw_deg[i] * 100)) % 36000,
                )
            )
            x, y, z = (float(c) for c in f.position_ned[i])
            send(mav.local_position_ned_encode(boot_ms, x, y, z, vn, ve, vd))
            send(
                mav.vfr_hud_encode(
                    float(f.eas_mps[i] * eas_scale),
                    float(ground_speed[i]),
                    int(round(yaw_deg[i])) % 360,
                    int(round(100 * f.throttle[i])),
                    float(f.alt_amsl_m[i]),
                    -vd,
                )
            )
            send(mav.aoa_ssa_encode(boot_ms * 1000, float(alpha_deg[i]), float(beta_deg[i])))
            if with_imu and len(f.accel_body_mps2):
                acc = [int(round(x / 9.80665 * 1000.0)) for x in f.accel_body_mps2[i]]
                gyr = [int(round(x * 1000.0)) for x in f.omega_body[i]]
                send(mav.raw_imu_encode(boot_ms * 1000, *acc, *gyr, 0, 0, 0))
            if i % SCALED_PRESSURE_EVERY == 0:
                send(
                    mav.scaled_pressure_encode(
                        boot_ms,
                        float(f.press_abs_pa[i]) / 100.0,
                        float(f.qbar_pa[i]) * eas_scale**2 / 100.0,
                        int(round((f.temperature_k[i] - 273.15) * 100)),
                    )
                )
            if with_wind and i % WIND_EVERY == 0:
                send(
                    mav.wind_encode(
                        float(wind_dir[i]), float(wind_speed[i]), float(f.wind_ned[i, 2])
                    )
                )
    return counts
