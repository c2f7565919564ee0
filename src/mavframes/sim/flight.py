"""Kinematic fixed-wing flight after Beard & McLain, with its truth known by construction.

Frames and conventions are those of :mod:`mavframes.frames` (NED, passive matrices, 3-2-1 Euler
angles, radians, m/s). The attitude is built **from the aerodynamic angles**, so alpha and beta
are exact by construction:

* the air velocity has direction (air course chi_a, air flight path gamma_a) and the wind frame is
  banked by mu about it: ``R_wind_from_ned = rot_body_from_ned(mu, gamma_a, chi_a)``;
* ``R_body_from_ned = rot_body_from_wind(alpha, beta) @ R_wind_from_ned``, hence
  ``v_air_body = R_body_from_wind (V_a, 0, 0) = V_a (ca cb, sb, sa cb)``;
* coordinated turns: ``tan(mu_turn) = V_a chi_a_dot / g``; in a steady-heading sideslip the wings
  also bank into the slip, ``mu = mu_turn + k beta`` (``k`` =
  :data:`~mavframes.sim.plan.SLIP_BANK_PER_BETA`);
* alpha from a linear lift curve at constant dynamic pressure: ``alpha = alpha_0 + (alpha_trim -
  alpha_0) n`` with the load factor ``n = cos(gamma_a) / cos(mu)``;
* ``v_ground_ned = v_air_ned + wind_ned``; the position integrates ``v_ground_ned`` (Simpson's rule
  on a 0.05 s grid, cubic Hermite between knots: error far below a millimetre per hour);
* body rates from the analytic time derivative of the attitude:
  ``omega_body = R_body_from_wind omega_wind + (beta_dot sa, alpha_dot, -beta_dot ca)``, with
  ``omega_wind`` the Euler-rate kinematics of (mu, gamma_a, chi_a).

Latitude/longitude come from the NED offset from home on a flat earth with ArduPilot's scale
(0.011131884502145034 m per 1e-7 deg of latitude, longitude scaled by cos(home latitude)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes import frames
from mavframes.frames.atmosphere import G0
from mavframes.sim.config import SimConfig
from mavframes.sim.plan import PLANS, SLIP_BANK_PER_BETA, Profile, Segment

F64 = NDArray[np.float64]

#: Angle of attack at a load factor of 1 (trim, straight and level) [deg].
ALPHA_TRIM_DEG = 4.0
#: Zero-lift angle of attack [deg] of the linear lift curve.
ALPHA_ZERO_LIFT_DEG = -1.0
#: Metres per 1e-7 degree of latitude (ArduPilot's LOCATION_SCALING_FACTOR).
M_PER_1E7_DEG = 0.011131884502145034
#: Knot spacing [s] of the position integration.
POSITION_STEP_S = 0.05
_BLOCK_KNOTS = 2400  # position integration is extended in blocks of 120 s


@dataclass(frozen=True)
class Truth:
    """The simulated aircraft's exact state at N times (SI, radians; NED; body x nose).

    Shapes are ``(N,)`` unless given. Angles: roll/pitch/yaw are the 3-2-1 Euler angles of
    ``R_body_from_ned`` (yaw in (-pi, pi]); course, crab in (-pi, pi]; ``wind_from_deg`` is
    meteorological, [0, 360). ``airspeed`` is the true airspeed, ``eas`` the equivalent airspeed
    at the ISA density of the altitude.
    """

    t_s: F64  # flight time [s] since the start of the flight
    t_boot_s: F64  # autopilot boot clock [s]
    t_unix_s: F64  # wall clock [s since 1970]
    segment: NDArray[np.int64]  # index into Flight.segments
    lap: NDArray[np.int64]  # repetition of the plan
    position_ned: F64  # (N, 3) [m] from home
    lat_deg: F64
    lon_deg: F64
    alt_amsl_m: F64
    v_ground_ned: F64  # (N, 3) [m/s]
    accel_ned: F64  # (N, 3) d/dt v_ground_ned [m/s^2]
    v_air_ned: F64  # (N, 3) V_g - V_w [m/s]
    v_air_body: F64  # (N, 3) (u_r, v_r, w_r) [m/s]
    wind_ned: F64  # (N, 3) toward [m/s]
    R_body_from_ned: F64  # (N, 3, 3)
    roll: F64
    pitch: F64
    yaw: F64
    q_wxyz: F64  # (N, 4) body -> NED, w >= 0
    omega_body: F64  # (N, 3) p, q, r [rad/s]
    airspeed: F64  # TAS [m/s]
    eas: F64  # EAS [m/s]
    alpha: F64
    beta: F64
    bank_wind: F64  # mu, bank of the wind frame about the air velocity
    air_course: F64  # chi_a, (-pi, pi]
    course: F64  # chi
    crab: F64  # chi - psi
    flight_path: F64  # gamma
    air_flight_path: F64  # gamma_a
    load_factor: F64  # n = cos(gamma_a) / cos(mu)
    wind_speed: F64  # horizontal [m/s]
    wind_from_deg: F64  # [0, 360); NaN in a calm (no direction)
    pressure_pa: F64  # ISA static pressure at the altitude
    temperature_k: F64  # ISA temperature at the altitude

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def take(self, index: NDArray[np.integer] | slice) -> Truth:
        """The same truth at a subset of its samples (every array indexed along axis 0)."""
        return Truth(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


class Flight:
    """One simulated flight of a :class:`~mavframes.sim.config.SimConfig`.

    The plan repeats for as long as asked: any flight time ``t >= 0`` can be evaluated (the
    position integration is extended on demand and cached).
    """

    def __init__(self, config: SimConfig | None = None):
        self.config = config if config is not None else SimConfig()
        c = self.config
        self.segments: tuple[Segment, ...] = PLANS[c.plan](c.airspeed_mps)
        self.profile = Profile(self.segments)
        self._chi0 = math.radians(c.start_heading_deg)
        self._knot_t = np.zeros(1)
        self._knot_p = np.array([[0.0, 0.0, -c.start_alt_agl_m]])
        self._knot_v = self._v_ground(np.zeros(1))

    @property
    def duration_s(self) -> float:
        return float(self.config.duration_s)

    # -- analytic kinematics -------------------------------------------------------------
    def _angles(self, t: F64) -> dict[str, F64]:
        """Aerodynamic angles and their rates at flight times t."""
        c = self.config
        ch = self.profile(t)
        T, beta, gamma_a = ch.value[:, 0], ch.value[:, 1], ch.value[:, 2]
        T_dot, beta_dot, gamma_a_dot = ch.rate[:, 0], ch.rate[:, 1], ch.rate[:, 2]
        va = c.airspeed_mps
        chi_a = self._chi0 + G0 / va * ch.tan_mu_integral
        chi_a_dot = G0 / va * T
        mu = np.arctan(T) + SLIP_BANK_PER_BETA * beta
        mu_dot = T_dot / (1.0 + T * T) + SLIP_BANK_PER_BETA * beta_dot
        cm, sm = np.cos(mu), np.sin(mu)
        cg, sg = np.cos(gamma_a), np.sin(gamma_a)
        n = cg / cm
        n_dot = (-sg * gamma_a_dot * cm + cg * sm * mu_dot) / (cm * cm)
        k = math.radians(ALPHA_TRIM_DEG - ALPHA_ZERO_LIFT_DEG)
        alpha = math.radians(ALPHA_ZERO_LIFT_DEG) + k * n
        alpha_dot = k * n_dot
        return dict(
            chi_a=chi_a,
            chi_a_dot=chi_a_dot,
            gamma_a=gamma_a,
            gamma_a_dot=gamma_a_dot,
            mu=mu,
            mu_dot=mu_dot,
            alpha=alpha,
            alpha_dot=alpha_dot,
            beta=beta,
            beta_dot=beta_dot,
            n=n,
            segment=ch.segment,
            lap=ch.lap,
        )

    def _wind(self, t: F64) -> tuple[F64, F64, F64]:
        """Wind (toward, NED) [m/s], its time derivative, and the from-direction [deg].

        The mean wind veers linearly and its speed swings sinusoidally; the turbulence (a sum
        of sinusoids, see :class:`~mavframes.sim.config.SimConfig`) is added to the horizontal
        axes. ``from_deg`` is the mean wind's direction.
        """
        c = self.config
        from_deg = c.wind_from_deg + c.wind_veer_deg_per_min * t / 60.0
        om = 2.0 * math.pi / c.wind_swing_period_s
        s = c.wind_speed_mps + c.wind_swing_mps * np.sin(om * t)
        s_dot = c.wind_swing_mps * om * np.cos(om * t)
        wind = frames.wind_ned_from_meteo(s, from_deg, c.wind_down_mps)
        w = np.array(np.broadcast_to(wind, (t.shape[0], 3)))
        rate = math.radians(c.wind_veer_deg_per_min) / 60.0  # d(from)/dt [rad/s]
        d = np.deg2rad(from_deg)
        # toward = -s (cos d, sin d): its derivative by the speed and by the direction
        w_dot = np.stack(
            [
                -s_dot * np.cos(d) + s * np.sin(d) * rate,
                -s_dot * np.sin(d) - s * np.cos(d) * rate,
                np.zeros_like(d),
            ],
            axis=-1,
        )
        if c.turbulence_mps > 0:
            amp, omega, phase = self._gust_components
            arg = omega[None, :, None] * t[:, None, None] + phase[None, :, :]
            w[:, :2] += np.einsum("k,nkj->nj", amp, np.sin(arg))
            w_dot[:, :2] += np.einsum("k,nkj->nj", amp * omega, np.cos(arg))
        return w, w_dot, from_deg

    @property
    def _gust_components(self) -> tuple[F64, F64, F64]:
        """Amplitudes (K,), angular frequencies (K,) and phases (K, 2) of the gust field."""
        c = self.config
        periods = np.geomspace(2.0, 60.0, 12)
        omega = 2.0 * np.pi / periods
        # a spectrum falling with frequency (amplitude ~ sqrt(period)), scaled to the RMS
        amp = np.sqrt(periods)
        amp = amp * (c.turbulence_mps / np.sqrt(0.5 * np.sum(amp**2)))
        phase = np.random.default_rng(c.turbulence_seed).uniform(0.0, 2.0 * np.pi, (12, 2))
        return amp, omega, phase

    def _v_air_ned(self, chi_a: F64, gamma_a: F64) -> F64:
        va = self.config.airspeed_mps
        cg = np.cos(gamma_a)
        return va * np.stack([cg * np.cos(chi_a), cg * np.sin(chi_a), -np.sin(gamma_a)], axis=-1)

    def _v_ground(self, t: F64) -> F64:
        a = self._angles(t)
        return self._v_air_ned(a["chi_a"], a["gamma_a"]) + self._wind(t)[0]

    # -- position ------------------------------------------------------------------------
    def _extend(self, t_max: float) -> None:
        h = POSITION_STEP_S
        while self._knot_t[-1] < t_max:
            t0 = self._knot_t[-1]
            tk = t0 + h * np.arange(1, _BLOCK_KNOTS + 1)
            tm = tk - h / 2.0
            vk = self._v_ground(tk)
            vm = self._v_ground(tm)
            v_prev = np.concatenate([self._knot_v[-1:], vk[:-1]])
            dp = h / 6.0 * (v_prev + 4.0 * vm + vk)
            pk = self._knot_p[-1] + np.cumsum(dp, axis=0)
            self._knot_t = np.concatenate([self._knot_t, tk])
            self._knot_p = np.concatenate([self._knot_p, pk])
            self._knot_v = np.concatenate([self._knot_v, vk])

    def position_ned(self, t_s: ArrayLike) -> F64:
        """Position [m] from home, NED, ``(N, 3)``, at flight times ``t_s`` (>= 0)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64)).ravel()
        if t.size == 0:
            return np.zeros((0, 3))
        if np.any(t < 0) or not np.all(np.isfinite(t)):
            raise ValueError("flight times must be finite and >= 0")
        self._extend(float(t.max()))
        h = POSITION_STEP_S
        i = np.minimum((t / h).astype(np.int64), self._knot_t.shape[0] - 2)
        s = ((t - self._knot_t[i]) / h)[:, None]
        p0, p1 = self._knot_p[i], self._knot_p[i + 1]
        v0, v1 = self._knot_v[i], self._knot_v[i + 1]
        s2, s3 = s * s, s * s * s
        return (
            (2 * s3 - 3 * s2 + 1) * p0
            + (s3 - 2 * s2 + s) * h * v0
            + (-2 * s3 + 3 * s2) * p1
            + (s3 - s2) * h * v1
        )

    # -- the truth -----------------------------------------------------------------------
    def truth(self, t_s: ArrayLike) -> Truth:
        """Every true quantity at flight times ``t_s`` [s] (flattened to ``(N,)``, t >= 0)."""
        c = self.config
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64)).ravel()
        a = self._angles(t)
        mu, gamma_a, chi_a = a["mu"], a["gamma_a"], a["chi_a"]
        alpha, beta = a["alpha"], a["beta"]
        R_wind_from_ned = frames.rot_body_from_ned(mu, gamma_a, chi_a)
        R_body_from_wind = frames.rot_body_from_wind(alpha, beta)
        R_body_from_ned = R_body_from_wind @ R_wind_from_ned
        va = np.full_like(t, c.airspeed_mps)
        v_air_ned = self._v_air_ned(chi_a, gamma_a)
        v_air_body = R_body_from_wind[..., :, 0] * va[:, None]
        wind, wind_dot, from_deg = self._wind(t)
        v_ground = v_air_ned + wind
        # acceleration: d/dt of V_a (cg cx, cg sx, -sg) plus the veering wind
        cg, sg = np.cos(gamma_a), np.sin(gamma_a)
        cx, sx = np.cos(chi_a), np.sin(chi_a)
        gd, xd = a["gamma_a_dot"], a["chi_a_dot"]
        accel = (
            c.airspeed_mps
            * np.stack(
                [-sg * gd * cx - cg * sx * xd, -sg * gd * sx + cg * cx * xd, -cg * gd], axis=-1
            )
            + wind_dot
        )
        # body rates: wind frame relative to NED (3-2-1 Euler kinematics of mu, gamma_a, chi_a),
        # then body relative to the wind frame (alpha about j^s, -beta about k^w)
        cm, sm = np.cos(mu), np.sin(mu)
        omega_wind = np.stack(
            [
                a["mu_dot"] - xd * sg,
                gd * cm + xd * sm * cg,
                -gd * sm + xd * cm * cg,
            ],
            axis=-1,
        )
        ca, sa = np.cos(alpha), np.sin(alpha)
        omega_b_w = np.stack([a["beta_dot"] * sa, a["alpha_dot"], -a["beta_dot"] * ca], axis=-1)
        omega_body = np.einsum("nij,nj->ni", R_body_from_wind, omega_wind) + omega_b_w
        roll, pitch, yaw = frames.euler_from_rot_body_from_ned(R_body_from_ned)
        pos = self.position_ned(t)
        lat = c.home_lat_deg + pos[:, 0] * 1e-7 / M_PER_1E7_DEG
        lon = c.home_lon_deg + pos[:, 1] * 1e-7 / (
            M_PER_1E7_DEG * math.cos(math.radians(c.home_lat_deg))
        )
        alt = c.home_alt_amsl_m - pos[:, 2]
        p_pa, t_k, rho = frames.isa(alt)
        course = frames.course(v_ground)
        wind_speed = np.hypot(wind[:, 0], wind[:, 1])
        if c.turbulence_mps > 0:  # the direction of the wind as it blows, gusts included
            from_deg = frames.meteo_from_wind_ned(wind)[1]
        t_boot = c.boot_offset_ms / 1000.0 + t
        return Truth(
            t_s=t,
            t_boot_s=t_boot,
            t_unix_s=c.start_unix_us / 1e6 + t_boot,
            segment=a["segment"],
            lap=a["lap"],
            position_ned=pos,
            lat_deg=lat,
            lon_deg=lon,
            alt_amsl_m=alt,
            v_ground_ned=v_ground,
            accel_ned=accel,
            v_air_ned=v_air_ned,
            v_air_body=v_air_body,
            wind_ned=np.array(wind),
            R_body_from_ned=R_body_from_ned,
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            q_wxyz=frames.quat_from_rot_body_from_ned(R_body_from_ned),
            omega_body=omega_body,
            airspeed=va,
            eas=frames.eas_from_tas(va, rho),
            alpha=alpha,
            beta=beta,
            bank_wind=frames.wrap_pi(mu),
            air_course=frames.wrap_pi(chi_a),
            course=course,
            crab=frames.crab_angle(course, yaw),
            flight_path=frames.flight_path_angle(v_ground),
            air_flight_path=gamma_a,
            load_factor=a["n"],
            wind_speed=wind_speed,
            wind_from_deg=np.where(wind_speed > 0, frames.wrap_360_deg(from_deg), np.nan),
            pressure_pa=p_pa,
            temperature_k=t_k,
        )
