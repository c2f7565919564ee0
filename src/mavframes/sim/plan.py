"""Flight plans: segments of steady flight joined by smooth transitions.

A segment holds three "channels" steady for its duration:

* ``tan(mu_turn)``, the tangent of the coordinated-turn bank about the air velocity (positive
  right), which sets the air-relative turn rate ``chi_a_dot = g tan(mu_turn) / V_a``;
* ``beta``, the sideslip [rad] (cross-controlled, at constant heading);
* ``gamma_a``, the air-mass-relative flight-path angle [rad] (climb positive).

At the start of each segment every channel moves from the previous segment's value to its own
with the quintic smootherstep ``S(x) = 10x^3 - 15x^4 + 6x^5`` over :data:`TRANSITION_S`, so bank,
sideslip and flight path are twice continuously differentiable (no step in attitude or body
rates). Because ``integral_0^1 S = 1/2``, a turn flanked by non-turning segments turns by exactly
``g tan(mu) D / V_a`` for a duration ``D``: :func:`turn` uses that to turn by a given angle.

The plan repeats: after its last segment it starts over (the first segment's transition comes
from the last segment's values), so every plan starts and ends straight and level.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from mavframes.frames.atmosphere import G0

#: Duration [s] of the smooth transition at the start of each segment.
TRANSITION_S = 3.0


@dataclass(frozen=True)
class Segment:
    """A piece of steady flight: straight, turning, climbing, descending or sideslipping.

    ``bank_deg`` is the coordinated-turn bank about the air velocity (positive right wing down,
    turning right); ``beta_deg`` the steady sideslip; ``gamma_a_deg`` the air-relative flight
    path. ``duration_s`` must be at least :data:`TRANSITION_S`.
    """

    name: str
    duration_s: float
    bank_deg: float = 0.0
    beta_deg: float = 0.0
    gamma_a_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.duration_s < TRANSITION_S:
            raise ValueError(
                f"segment {self.name!r} lasts {self.duration_s} s, less than the "
                f"{TRANSITION_S} s transition"
            )
        if not abs(self.bank_deg) < 80.0:
            raise ValueError(f"segment {self.name!r}: |bank_deg| must be below 80")


def straight(duration_s: float, name: str = "straight") -> Segment:
    """Straight and level flight for ``duration_s``."""
    return Segment(name, duration_s)


def turn(heading_change_deg: float, bank_deg: float, airspeed_mps: float) -> Segment:
    """A coordinated turn of ``heading_change_deg`` (positive right) at ``|bank_deg|``.

    Its duration ``D = |dchi| V_a / (g tan|mu|)`` gives exactly that change of air course when
    the neighbouring segments do not turn.
    """
    mu = math.radians(abs(bank_deg))
    dchi = math.radians(heading_change_deg)
    duration = abs(dchi) * airspeed_mps / (G0 * math.tan(mu))
    side = "right" if heading_change_deg > 0 else "left"
    return Segment(
        f"turn_{side}_{abs(heading_change_deg):g}",
        duration,
        bank_deg=math.copysign(abs(bank_deg), heading_change_deg),
    )


def tour(airspeed_mps: float) -> tuple[Segment, ...]:
    """The default ~5-minute tour: every manoeuvre the frames monitor should show.

    Straight and level, a full 360 deg left turn at 30 deg bank, right turns, a 5 deg climb and
    descent (net height change zero), and steady-heading sideslips of +6 and -6 deg.
    """
    return (
        straight(30.0),
        turn(-360.0, 30.0, airspeed_mps),
        straight(20.0),
        turn(180.0, 25.0, airspeed_mps),
        straight(15.0),
        Segment("climb", 30.0, gamma_a_deg=5.0),
        straight(15.0),
        Segment("sideslip_right", 20.0, beta_deg=6.0),
        straight(15.0),
        turn(90.0, 20.0, airspeed_mps),
        Segment("descent", 30.0, gamma_a_deg=-5.0),
        straight(15.0),
        turn(-270.0, 35.0, airspeed_mps),
        Segment("sideslip_left", 20.0, beta_deg=-6.0),
        straight(20.0),
    )


def skid_turn(
    heading_change_deg: float, bank_deg: float, beta_deg: float, airspeed_mps: float
) -> Segment:
    """An uncoordinated turn: :func:`turn` flown with a steady sideslip ``beta_deg`` (skidding
    when the sideslip is toward the outside of the turn, slipping when inside)."""
    base = turn(heading_change_deg, bank_deg, airspeed_mps)
    return Segment(
        base.name.replace("turn", "skid_turn"), base.duration_s, base.bank_deg, beta_deg=beta_deg
    )


def box(airspeed_mps: float) -> tuple[Segment, ...]:
    """A survey box: four straight legs of 60-90 s joined by 90 deg right turns at 25 deg bank."""
    return (
        straight(75.0, "leg_1"),
        turn(90.0, 25.0, airspeed_mps),
        straight(60.0, "leg_2"),
        turn(90.0, 25.0, airspeed_mps),
        straight(90.0, "leg_3"),
        turn(90.0, 25.0, airspeed_mps),
        straight(70.0, "leg_4"),
        turn(90.0, 25.0, airspeed_mps),
    )


def box_slips(airspeed_mps: float) -> tuple[Segment, ...]:
    """The survey box with the model's failure cases flown into it.

    Steady-heading sideslips of +6, -8 and +5 deg (20 s each, in the middle of legs 1-3) and
    an uncoordinated 90 deg turn (a skid with 5 deg of sideslip) in place of the third turn.
    """
    return (
        straight(30.0, "leg_1a"),
        Segment("sideslip_right_6", 20.0, beta_deg=6.0),
        straight(30.0, "leg_1b"),
        turn(90.0, 25.0, airspeed_mps),
        straight(25.0, "leg_2a"),
        Segment("sideslip_left_8", 20.0, beta_deg=-8.0),
        straight(25.0, "leg_2b"),
        turn(90.0, 25.0, airspeed_mps),
        straight(35.0, "leg_3a"),
        Segment("sideslip_right_5", 20.0, beta_deg=5.0),
        straight(35.0, "leg_3b"),
        skid_turn(90.0, 25.0, -5.0, airspeed_mps),
        straight(70.0, "leg_4"),
        turn(90.0, 25.0, airspeed_mps),
    )


def straight_plan(airspeed_mps: float) -> tuple[Segment, ...]:
    """Straight and level only (for crosswind logs: the crab angle is steady)."""
    return (straight(60.0),)


def orbits(airspeed_mps: float) -> tuple[Segment, ...]:
    """Full circles both ways (a left and a right 360 deg at 30 deg bank) with straight legs."""
    return (
        straight(15.0),
        turn(-360.0, 30.0, airspeed_mps),
        straight(15.0),
        turn(360.0, 30.0, airspeed_mps),
    )


#: Plan name -> function of the true airspeed [m/s] giving its segments.
PLANS: dict[str, Callable[[float], tuple[Segment, ...]]] = {
    "tour": tour,
    "straight": straight_plan,
    "orbits": orbits,
    "box": box,
    "box_slips": box_slips,
}

#: Fraction of the sideslip angle by which the wings bank into it, so the side force of the
#: sideslip balances the sideways tilt of the lift (steady heading): mu_slip = k * beta.
SLIP_BANK_PER_BETA = 1.2


def _smootherstep(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x * x * x * (10.0 + x * (-15.0 + 6.0 * x))


def _smootherstep_dot(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return 30.0 * x * x * (1.0 - x) ** 2


def _smootherstep_int(x: NDArray[np.float64]) -> NDArray[np.float64]:
    x2 = x * x
    return x2 * x2 * (2.5 + x * (-3.0 + x))


@dataclass(frozen=True)
class Channels:
    """Plan channels at N times: values, time derivatives and (for the turn) the integral.

    ``value``, ``rate``: ``(N, 3)`` for (tan(mu_turn), beta [rad], gamma_a [rad]) and their
    derivatives per second; ``tan_mu_integral``: ``(N,)`` integral of tan(mu_turn) dt from t = 0
    [s]; ``segment``: ``(N,)`` index into the plan's segments; ``lap``: ``(N,)`` repetition.
    """

    value: NDArray[np.float64]
    rate: NDArray[np.float64]
    tan_mu_integral: NDArray[np.float64]
    segment: NDArray[np.int64]
    lap: NDArray[np.int64]


class Profile:
    """Vectorised evaluation of a (repeating) plan at any flight times."""

    def __init__(self, segments: tuple[Segment, ...], transition_s: float = TRANSITION_S):
        if not segments:
            raise ValueError("a flight plan needs at least one segment")
        self.segments = segments
        self.transition_s = float(transition_s)
        dur = np.array([s.duration_s for s in segments], dtype=np.float64)
        self.starts = np.concatenate([[0.0], np.cumsum(dur)[:-1]])
        self.durations = dur
        self.period_s = float(dur.sum())
        cur = np.array(
            [
                [
                    math.tan(math.radians(s.bank_deg)),
                    math.radians(s.beta_deg),
                    math.radians(s.gamma_a_deg),
                ]
                for s in segments
            ]
        )
        self.cur = cur
        self.prev = np.roll(cur, 1, axis=0)
        # integral of tan(mu_turn) over each whole segment, then cumulative at segment starts
        tm_cur, tm_prev = cur[:, 0], self.prev[:, 0]
        seg_int = tm_cur * dur + (tm_prev - tm_cur) * self.transition_s / 2.0
        self._cum_int = np.concatenate([[0.0], np.cumsum(seg_int)])
        self.tan_mu_integral_per_lap = float(self._cum_int[-1])

    def __call__(self, t_s: ArrayLike) -> Channels:
        """Channels at flight times ``t_s`` [s] (any shape is flattened to ``(N,)``; t >= 0)."""
        t = np.atleast_1d(np.asarray(t_s, dtype=np.float64)).ravel()
        lap = np.floor(t / self.period_s)
        tm = t - lap * self.period_s
        i = np.clip(np.searchsorted(self.starts, tm, side="right") - 1, 0, len(self.segments) - 1)
        tau = tm - self.starts[i]
        tr = self.transition_s
        x = np.clip(tau / tr, 0.0, 1.0)
        delta = self.cur[i] - self.prev[i]
        value = self.prev[i] + delta * _smootherstep(x)[:, None]
        rate = delta * (_smootherstep_dot(x) / tr)[:, None]
        ramp_int = tr * _smootherstep_int(x) + np.maximum(tau - tr, 0.0)
        integral = (
            lap * self.tan_mu_integral_per_lap
            + self._cum_int[i]
            + self.prev[i, 0] * tau
            + delta[:, 0] * ramp_int
        )
        return Channels(value, rate, integral, i.astype(np.int64), lap.astype(np.int64))
