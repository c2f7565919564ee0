"""The tables that flow through mavframes: ingest -> align -> derive -> sinks.

One :class:`Aligned` and one :class:`Derived` per vehicle (system id, component id), one row per
attitude sample. Columns are NumPy arrays with N rows; vectors are ``(N, 3)`` in the frame their
name gives; everything is SI (m, m/s, rad, s) unless the name carries a unit. NaN marks a value
that is undefined, and :class:`Undefined` flags in ``undefined`` say why.

This module holds data definitions only; it imports neither pymavlink nor rerun.
"""

from __future__ import annotations

import dataclasses
import enum
import typing
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import TypeVar

import numpy as np
from numpy.typing import NDArray

from mavframes.frames.wind_filter import WindFilterEstimate

F64 = NDArray[np.float64]
T = TypeVar("T")


class Undefined(enum.IntFlag):
    """Why a derived value of a row is NaN. Several may hold at once."""

    GIMBAL_LOCK = 1 << 0  # |pitch| = 90 deg: roll and yaw Euler angles undefined
    NO_VELOCITY = 1 << 1  # no ground velocity message at all
    STALE_VELOCITY = 1 << 2  # ground velocity older than the staleness limit
    LOW_GROUNDSPEED = 1 << 3  # course and crab (horizontal), gamma (3D) undefined
    NO_WIND = 1 << 4  # no wind source: wind, air velocity, V_a, alpha, beta undefined
    STALE_WIND = 1 << 5  # wind older than the staleness limit
    LOW_AIRSPEED = 1 << 6  # V_a below the threshold: alpha, beta, gamma_a undefined
    NO_AIRSPEED_REPORT = 1 << 7  # the autopilot reported no airspeed (or it is stale)
    NOT_AIRCRAFT = 1 << 8  # the vehicle does not fly (rover, boat, submarine): no air data
    NO_POSITION = 1 << 9  # no position message (or stale)
    NO_AOA_SSA = 1 << 10  # the autopilot sent no AOA_SSA (or it is stale)
    # 1 << 11 is not used (it was the heading approximation of a retired wind estimator)
    WIND_COASTING = 1 << 12  # wind estimate coasting: a measurement not fused (not NaN: a caveat)

    @classmethod
    def describe(cls, mask: int) -> str:
        """``"LOW_AIRSPEED|NO_WIND"`` for a mask; ``""`` for 0."""
        return "|".join(f.name for f in cls if f.value & int(mask) and f.name)


RGB = tuple[int, int, int]


@dataclass(frozen=True)
class WindSource:
    """Where a row's wind came from.

    ``code``: what a ``wind_source`` column (int8) stores for it, its index in
    :data:`WIND_SOURCE_ENTRIES`; ``name``: what the export writes (and ``[align] wind_source``
    names); ``rgb``: the colour of its lines in the by-source plots (None: it has none).
    """

    code: int
    name: str
    rgb: RGB | None
    doc: str


#: Every wind source, by code.
WIND_SOURCE_ENTRIES: tuple[WindSource, ...] = (
    WindSource(0, "none", None, "no wind (wind, air velocity, V_a, alpha, beta undefined)"),
    WindSource(1, "WIND", (80, 170, 255), "the autopilot's WIND message (ArduPilot)"),
    WindSource(2, "WIND_COV", (170, 120, 255), "the autopilot's WIND_COV message (PX4, ...)"),
    WindSource(3, "estimate", (90, 220, 200), "the independent wind estimate"),
)
#: The names of the codes of ``wind_source`` columns (a code indexes it).
WIND_SOURCES: tuple[str, ...] = tuple(s.name for s in WIND_SOURCE_ENTRIES)
#: The code of each wind source.
WIND_SOURCE_CODE: dict[str, int] = {s.name: s.code for s in WIND_SOURCE_ENTRIES}
if [s.code for s in WIND_SOURCE_ENTRIES] != list(range(len(WIND_SOURCE_ENTRIES))):
    raise ValueError("a wind source's code must be its index in WIND_SOURCE_ENTRIES")


@dataclass(frozen=True)
class Vehicle:
    """Who a table belongs to, from the HEARTBEAT (type and autopilot as MAVLink enum values)."""

    sysid: int
    compid: int
    mav_type: int | None = None  # MAV_TYPE, None until a HEARTBEAT is seen
    autopilot: int | None = None  # MAV_AUTOPILOT
    type_name: str = "UNKNOWN"  # e.g. "FIXED_WING"
    autopilot_name: str = "UNKNOWN"  # e.g. "ARDUPILOTMEGA"
    flies: bool = True  # False for rovers, boats, submarines (air data is not derived)

    @property
    def key(self) -> str:
        """Entity-path-safe name: ``"sys1_comp1"``."""
        return f"sys{self.sysid}_comp{self.compid}"


@dataclass(frozen=True)
class Sources:
    """Where one vehicle's aligned inputs came from, decided once by ``align``.

    ``derive``, ``checks``, the report and the sinks read this instead of deciding again.
    """

    attitude: str = "ATTITUDE"  # "ATTITUDE_QUATERNION" where it was sent, else "ATTITUDE"
    velocity: tuple[str, ...] = ()  # ground-velocity messages, in order of preference
    position: str = "none"  # LOCAL_POSITION_NED | GLOBAL_POSITION_INT (from origin) | none
    #: (lat [deg], lon [deg], alt [m AMSL]) of the local NED frame when the position comes from
    #: GLOBAL_POSITION_INT (the first fix, or the one given live); None otherwise.
    origin: tuple[float, float, float] | None = None
    airspeed: str = "none"  # the reported airspeed's message (VFR_HUD) or none
    airspeed_kind: str = "CAS"  # what the reported airspeed is: EAS | CAS | TAS
    density: str = "ISA"  # the air density for TAS: SCALED_PRESSURE or ISA (at the altitude)
    wind_choice: str = "auto"  # the configured wind source (auto | WIND | WIND_COV | ...)
    wind: tuple[str, ...] = ()  # the autopilot's wind messages that fed wind_autopilot_ned
    aoa_ssa: str = "none"  # AOA_SSA or none
    gps: str = "none"  # GPS_RAW_INT or none (its own course and speed, for the cross-check)
    truth: str = "none"  # SIMSTATE (a simulator's true attitude) or none
    imu: str = "none"  # SCALED_IMU or RAW_IMU (the lateral specific force), or none


@dataclass(frozen=True)
class Aligned:
    """Inputs resampled at the attitude samples of one vehicle (one row per ATTITUDE).

    Made once by :func:`mavframes.ingest.align.align_vehicle` and never changed afterwards
    (its arrays are read-only); :attr:`sources` records where each input came from.
    """

    vehicle: Vehicle
    sources: Sources
    t_unix_s: F64  # (N,) tlog / receive wall clock [s since 1970]
    t_boot_s: F64  # (N,) autopilot boot clock [s]; NaN where unknown
    segment: NDArray[np.int32]  # (N,) increments at a reboot or a wall-clock jump back
    roll: F64  # (N,) phi [rad]
    pitch: F64  # (N,) theta [rad]
    yaw: F64  # (N,) psi [rad], (-pi, pi]
    omega_body: F64  # (N, 3) body rates p, q, r [rad/s]
    q_wxyz: F64  # (N, 4) ATTITUDE_QUATERNION (body -> NED) aligned; NaN where absent
    position_ned: F64  # (N, 3) [m] relative to the local origin (or the first fix)
    v_ground_ned: F64  # (N, 3) [m/s]
    #: (N, 3) [m/s] toward: the autopilot's own wind (from the messages in sources.wind, row by
    #: row the first that is fresh); NaN where none. Whether it is used is derive's choice.
    wind_autopilot_ned: F64
    wind_autopilot_source: NDArray[np.int8]  # (N,) index into WIND_SOURCES (0: none)
    airspeed_reported: F64  # (N,) VFR_HUD.airspeed [m/s], of kind sources.airspeed_kind
    groundspeed_reported: F64  # (N,) VFR_HUD.groundspeed [m/s] (horizontal)
    aoa_autopilot: F64  # (N,) AOA_SSA.AOA [rad]
    ssa_autopilot: F64  # (N,) AOA_SSA.SSA [rad]
    press_abs_pa: F64  # (N,) SCALED_PRESSURE.press_abs [Pa]
    temperature_k: F64  # (N,) SCALED_PRESSURE.temperature [K]
    alt_amsl_m: F64  # (N,) GLOBAL_POSITION_INT.alt [m above mean sea level]
    lat_deg: F64  # (N,) GLOBAL_POSITION_INT.lat [deg]; NaN without a fix
    lon_deg: F64  # (N,) GLOBAL_POSITION_INT.lon [deg]; NaN without a fix
    gps_groundspeed_mps: F64  # (N,) GPS_RAW_INT.vel [m/s] (horizontal); NaN where absent
    gps_course_rad: F64  # (N,) GPS_RAW_INT.cog [rad], (-pi, pi]; NaN where absent
    #: (N,) the simulator's true attitude (SIMSTATE) [rad]; NaN where absent (real flights)
    sim_roll: F64
    sim_pitch: F64
    sim_yaw: F64
    #: (N,) body-y specific force from the IMU (SCALED_IMU, else RAW_IMU) [m/s^2]: what a
    #: slip or skid shows; NaN where absent
    lateral_accel_mps2: F64
    undefined: NDArray[np.uint32]  # (N,) Undefined flags known at alignment time

    def __len__(self) -> int:
        return int(self.t_unix_s.shape[0])


@dataclass(frozen=True)
class Residuals:
    """Per-row cross-checks, derived minus the autopilot's own (rad, m/s); NaN where undefined."""

    alpha_minus_aoa: F64  # (N,) alpha - AOA_SSA.AOA [rad], wrapped to (-pi, pi]
    beta_minus_ssa: F64  # (N,) beta - AOA_SSA.SSA [rad]
    airspeed_minus_tas_mps: F64  # (N,) |V_g - V_w| - TAS of the reported airspeed [m/s]
    #: (N,) |V_w estimate - V_w autopilot| (horizontal) [m/s]
    wind_estimate_minus_autopilot_mps: F64

    def __len__(self) -> int:
        return int(self.alpha_minus_aoa.shape[0])


@dataclass(frozen=True)
class Derived:
    """Every chapter-2 quantity of one vehicle, one row per attitude sample (SI, radians)."""

    aligned: Aligned
    R_body_from_ned: F64  # (N, 3, 3)
    v_ground_body: F64  # (N, 3) (u, v, w)
    wind_ned: F64  # (N, 3) [m/s] toward: the wind used (autopilot's, estimate, or NaN)
    wind_source: NDArray[np.int8]  # (N,) index into WIND_SOURCES: where wind_ned came from
    wind_body: F64  # (N, 3) (u_w, v_w, w_w)
    v_air_body: F64  # (N, 3) (u_r, v_r, w_r)
    v_air_ned: F64  # (N, 3) V_g - V_w in NED
    groundspeed_3d: F64  # (N,) |V_g|, 3D [m/s]
    airspeed_tas: F64  # (N,) V_a = |V_g - V_w|, a true airspeed [m/s]
    airspeed_reported_tas: F64  # (N,) the reported airspeed converted to TAS [m/s]
    alpha: F64  # (N,)
    beta: F64  # (N,)
    course: F64  # (N,) chi, (-pi, pi]
    crab: F64  # (N,) chi_c = chi - psi, (-pi, pi]
    flight_path: F64  # (N,) gamma
    air_flight_path: F64  # (N,) gamma_a of V_a in NED
    air_flight_path_wings_level: F64  # (N,) theta - alpha
    wind_speed_horizontal: F64  # (N,) [m/s]
    wind_from_deg: F64  # (N,) meteorological, [0, 360)
    #: The independent wind estimate and its quality figures (the estimator's own typed
    #: output, one row per row; all NaN / mode none where it did not run).
    wind_estimate: WindFilterEstimate
    residuals: Residuals
    undefined: NDArray[np.uint32]  # (N,) Undefined flags

    @property
    def vehicle(self) -> Vehicle:
        return self.aligned.vehicle

    def __len__(self) -> int:
        return len(self.aligned)


# --------------------------------------------------------------------------------------------
# The flight's story: events of every vehicle (made by mavframes.ingest.story)

#: What an event row is: a flight-mode change, arming, disarming, or the autopilot's text.
EVENT_KINDS: tuple[str, ...] = ("mode", "arm", "disarm", "text")
#: MAV_SEVERITY names by value, 0..7, as the MAVLink common definition numbers them (a test holds
#: them to pymavlink's enum).
SEVERITY_NAMES: tuple[str, ...] = (
    "EMERGENCY", "ALERT", "CRITICAL", "ERROR", "WARNING", "NOTICE", "INFO", "DEBUG",
)  # fmt: skip
#: MAV_SEVERITY of the mode and arming rows: "normal but significant".
SEVERITY_NOTICE = SEVERITY_NAMES.index("NOTICE")
#: How far [s, wall clock] an event may be from the sender's nearest boot-clock message.
BOOT_CLOCK_REACH_S = 5.0


@dataclass(frozen=True)
class Events:
    """The events of a log, one row each, in log order; all arrays ``(N,)``.

    ``kind`` is one of :data:`EVENT_KINDS`; ``text`` the mode name, ``"ARMED"`` /
    ``"DISARMED"``, or the autopilot's message; ``severity`` its MAV_SEVERITY
    (:data:`SEVERITY_NAMES`). Both clocks: ``t_unix_s`` the log's wall clock, ``t_boot_s`` the
    sender's boot clock (NaN where unknown).
    """

    t_unix_s: F64  # log wall clock [s since 1970]
    t_boot_s: F64  # sender's boot clock [s]; NaN where unknown
    sysid: NDArray[np.uint8]
    compid: NDArray[np.uint8]
    kind: NDArray[np.str_]  # one of EVENT_KINDS
    text: NDArray[np.str_]  # mode name, "ARMED" / "DISARMED", or the STATUSTEXT
    severity: NDArray[np.uint8]  # MAV_SEVERITY

    def __len__(self) -> int:
        return int(self.t_unix_s.shape[0])

    def take(self, index: NDArray[np.intp] | NDArray[np.bool_] | slice) -> Events:
        """The same table restricted to some rows."""
        return Events(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def of(self, sysid: int, compid: int, kinds: tuple[str, ...] = EVENT_KINDS) -> Events:
        """The rows of one sender (and of some kinds)."""
        return self.take(
            (self.sysid == sysid) & (self.compid == compid) & np.isin(self.kind, kinds)
        )

    def level(self) -> list[str]:
        """The severity names of the rows (``"NOTICE"``, ``"WARNING"``, ...)."""
        return [SEVERITY_NAMES[s] if s < len(SEVERITY_NAMES) else "DEBUG" for s in self.severity]


def events_of_rows(
    rows: list[tuple[int, int, float, float, str, str, int]],
) -> Events:
    """An events table from rows ``(sysid, compid, t_unix_s, t_boot_s, kind, text, severity)``."""
    if not rows:
        return empty_events()
    sysid, compid, t_unix, t_boot, kind, text, severity = zip(*rows, strict=True)
    return Events(
        t_unix_s=np.array(t_unix, dtype=np.float64),
        t_boot_s=np.array(t_boot, dtype=np.float64),
        sysid=np.array(sysid, dtype=np.uint8),
        compid=np.array(compid, dtype=np.uint8),
        kind=np.array(kind, dtype="<U6"),
        text=np.array(text, dtype=str),
        severity=np.array(severity, dtype=np.uint8),
    )


def concat_events(tables: list[Events]) -> Events:
    """Several events tables as one, in the order given."""
    if not tables:
        return empty_events()
    if len(tables) == 1:
        return tables[0]
    return Events(
        **{f.name: np.concatenate([getattr(t, f.name) for t in tables]) for f in fields(Events)}
    )


def empty_events() -> Events:
    """An events table without rows."""
    return Events(
        np.empty(0),
        np.empty(0),
        np.empty(0, np.uint8),
        np.empty(0, np.uint8),
        np.empty(0, "<U6"),
        np.empty(0, "<U1"),
        np.empty(0, np.uint8),
    )


# --------------------------------------------------------------------------------------------
# Flags: spans of rows during which a cross-check failed (made by mavframes.checks)


@dataclass(frozen=True)
class Flag:
    """A span of rows during which a check failed."""

    kind: str
    sysid: int
    compid: int
    start_row: int
    stop_row: int  # exclusive
    t_start_s: float  # on the table's timeline (boot clock where known, else wall clock)
    t_stop_s: float
    detail: str

    @property
    def duration_s(self) -> float:
        return self.t_stop_s - self.t_start_s


@dataclass(frozen=True)
class FlagKind:
    """A kind of :class:`Flag` (what :func:`mavframes.checks.check` raises) and where the
    recording marks it: ``plot``, the key of the plot panel its markers are drawn on, and
    ``value``, the per-row value (in that plot's unit) they sit on."""

    name: str
    plot: str
    value: Callable[[Derived], NDArray[np.float64]]


def _sigma_max(d: Derived) -> NDArray[np.float64]:
    sigma = d.wind_estimate.wind_sigma_ned
    return np.fmax(sigma[:, 0], sigma[:, 1])


#: Every kind of flag, in the order the checks run.
FLAG_KIND_ENTRIES: tuple[FlagKind, ...] = (
    FlagKind("DEAD_PITOT", "airspeed", lambda d: d.aligned.airspeed_reported),
    FlagKind("TRIANGLE_OPEN", "airspeed", lambda d: d.airspeed_tas),
    FlagKind("WIND_REVERSED", "wind_from", lambda d: d.wind_from_deg),
    FlagKind("VELOCITY_MISMATCH", "heading", lambda d: np.rad2deg(d.course)),
    FlagKind("STALE", "groundspeed", lambda d: d.groundspeed_3d),
    FlagKind("WIND_COASTING", "estimate", _sigma_max),
)
#: The names of the kinds of flag, in order.
FLAG_KINDS: tuple[str, ...] = tuple(k.name for k in FLAG_KIND_ENTRIES)
#: The entry of each kind of flag.
FLAG_KIND: dict[str, FlagKind] = {k.name: k for k in FLAG_KIND_ENTRIES}


class _Columns:
    """A stand-in for a table that has only its fields: reading one gives its dotted name
    (see :func:`column_paths`)."""

    __slots__ = ("_table", "_path")

    def __init__(self, table: type | None, path: str) -> None:
        self._table, self._path = table, path

    def __getattr__(self, name: str) -> _Columns:
        types = typing.get_type_hints(self._table) if self._table is not None else {}
        if name.startswith("_") or name not in types:
            raise AttributeError(f"{self._path or 'the table'} has no column {name!r}")
        sub = types[name] if dataclasses.is_dataclass(types[name]) else None
        return _Columns(sub, f"{self._path}.{name}" if self._path else name)


def column_paths(read: Callable[[T], tuple[object, ...]], table: type[T]) -> frozenset[str]:
    """The columns ``read(t)`` takes from a table ``t`` of type ``table``, as dotted names
    (``"aligned.t_unix_s"``: a column of a sub-table; a sub-table named whole is all of it).

    ``read`` is run on a stand-in that has only the table's fields, so a name that is not one
    raises AttributeError at once (and a type checker sees ``read``'s attributes).
    """
    return frozenset(c._path for c in read(_Columns(table, "")))  # type: ignore[arg-type]


def _is_table(v: object) -> bool:
    """A dataclass of per-row columns (a table or a typed sub-structure of one)."""
    return dataclasses.is_dataclass(v) and not isinstance(v, type) and hasattr(v, "__len__")


def read_only(table: T) -> T:
    """``table`` with every array column (also of its sub-tables) made read-only, in place."""
    for f in fields(table):
        v = getattr(table, f.name)
        if isinstance(v, np.ndarray):
            v.flags.writeable = False
        elif _is_table(v):
            read_only(v)
    return table


def take_rows(table: T, index: np.ndarray | slice) -> T:
    """The same table restricted to some rows (every array column indexed along axis 0)."""
    kwargs = {}
    for f in fields(table):
        v = getattr(table, f.name)
        if isinstance(v, np.ndarray):
            kwargs[f.name] = v[index]
        elif _is_table(v):
            kwargs[f.name] = take_rows(v, index)
        else:
            kwargs[f.name] = v
    return type(table)(**kwargs)


def concat_rows(tables: list[T]) -> T:
    """Tables of one vehicle stacked row-wise (the inverse of splitting with :func:`take_rows`).

    A column that is a read-only broadcast fill in every part (zero strides, e.g. one dropped
    by :func:`mavframes.live.session.compact`) stays one, of the summed length.
    """
    first = tables[0]
    kwargs = {}
    for f in fields(first):
        v = getattr(first, f.name)
        parts = [getattr(t, f.name) for t in tables]
        if isinstance(v, np.ndarray):
            if all(p.ndim and not any(p.strides) for p in parts):  # broadcast fills stay so
                n = sum(len(p) for p in parts)
                kwargs[f.name] = np.broadcast_to(v[:1], (n, *v.shape[1:]))
            else:
                kwargs[f.name] = np.concatenate(parts, axis=0)
        elif _is_table(v):
            kwargs[f.name] = concat_rows(parts)
        else:
            kwargs[f.name] = getattr(tables[-1], f.name)  # e.g. the vehicle, as last known
    return type(first)(**kwargs)
