"""Per-vehicle time alignment: SI message columns -> one :class:`~mavframes.tables.Aligned` table.

Rows are the vehicle's ATTITUDE samples. Every other quantity is resampled at those rows:

* on the autopilot's **boot clock** when both the attitude and the source message carry it
  (GLOBAL_POSITION_INT, LOCAL_POSITION_NED, SCALED_PRESSURE, AOA_SSA, ...), else on the tlog /
  receive **wall clock** (VFR_HUD, WIND, SIMSTATE have no timestamp of their own);
* values are interpolated linearly between the two neighbours when both lie within the
  staleness limit, else the one neighbour that does is held (replay: non-causal; the live path
  runs the same function on what has arrived so far, see :mod:`mavframes.live.monitor`, so there it
  holds the latest value);
* beyond the staleness limit (default :data:`STALE_S`) the aligned value is NaN;
* a reboot (the attitude's boot clock jumps back) or a wall clock that runs backwards starts a new
  **segment**; messages are assigned to segments in file order and never aligned across one.

Vehicles are split by (system id, component id); a sender whose HEARTBEAT says it is a ground
station is ignored, and so is any sender without attitude messages.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from mavframes import frames
from mavframes.ingest.columns import Columns
from mavframes.ingest.input_formulas import NULL_ISLAND_DEG as NULL_ISLAND_DEG  # re-exported
from mavframes.ingest.input_formulas import FeedContext
from mavframes.ingest.input_formulas import has_fix as has_fix  # re-exported
from mavframes.ingest.input_formulas import local_origin as local_origin  # re-exported (live)
from mavframes.ingest.inputs import INPUTS, Input, input_of
from mavframes.ingest.resample import InterpPlan
from mavframes.ingest.vehicles import MAV_TYPE_GCS, vehicle_of
from mavframes.settings import setting, validate
from mavframes.tables import WIND_SOURCE_CODE, Aligned, Sources, Undefined, Vehicle, read_only

#: Default staleness limit [s]: an input older than this at an attitude sample is NaN there.
STALE_S = 1.0
#: A wall clock running backwards by more than this [s] starts a new segment.
WALL_CLOCK_JUMP_S = 1.0
#: The autopilot's wind messages in the order ``auto`` prefers them (the input registry's).
AUTOPILOT_WIND_MESSAGES = tuple(c.message for c in input_of("wind_autopilot_ned").candidates)
#: What ``[align] wind_source`` / ``--wind-source`` may be.
WIND_SOURCE_CHOICES = ("auto", *AUTOPILOT_WIND_MESSAGES, "estimate", "none")


@dataclass(frozen=True)
class AlignConfig:
    """``[align]``: resampling the inputs onto the attitude samples."""

    stale_s: float = setting(
        STALE_S, gt=0, doc="An input older than this at a sample is undefined (NaN) there [s]."
    )
    wind_source: str = setting(
        "auto",
        choices=WIND_SOURCE_CHOICES,
        doc="The wind used: auto (the autopilot's WIND, else WIND_COV, else the estimate), WIND,"
        " WIND_COV, estimate (the wind filter's, on every row) or none.",
    )
    live_batch_s: float = setting(
        0.2,
        ge=0,
        le=5,
        doc="Live: attitude samples ready within this long [s] are aligned and derived together"
        " (each is still logged on its own); 0 handles every sample alone, at more CPU. Capped at"
        " [view] live_delay_s less 0.05 s, the longest a sample waits for its velocity.",
    )

    def __post_init__(self) -> None:
        validate(self)


#: Airspeed kinds an autopilot may report in VFR_HUD.airspeed, by MAV_AUTOPILOT value.
#: ArduPilot reports EAS (its airspeed library works in EAS and scales by EAS2TAS); PX4 reports
#: calibrated / indicated airspeed. Others: CAS, as the MAVLink definition suggests.
AIRSPEED_KIND_BY_AUTOPILOT = {3: "EAS", 12: "CAS"}  # 3 ARDUPILOTMEGA, 12 PX4
DEFAULT_AIRSPEED_KIND = "CAS"


def _order(cols: Columns) -> np.ndarray:
    """File / receive order of rows: the decoder's file order, a receive counter, else the clock."""
    for k in ("file_order", "seq"):
        if k in cols:
            return np.asarray(cols[k], dtype=np.float64)
    return np.asarray(cols["t_unix_s"], dtype=np.float64)


def attitude_segments(t_boot_s: np.ndarray, t_unix_s: np.ndarray) -> np.ndarray:
    """Segment number per attitude row: +1 at a reboot or a wall clock running backwards."""
    with np.errstate(invalid="ignore"):
        reboot = np.diff(t_boot_s) < 0
        wall_back = np.diff(t_unix_s) < -WALL_CLOCK_JUMP_S
    return np.concatenate([[0], np.cumsum(reboot | wall_back)]).astype(np.int32)


def _take(cols: Columns, mask: np.ndarray) -> Columns:
    return {k: v[mask] for k, v in cols.items()}


def airspeed_kind_of(vehicle: Vehicle) -> str:
    """EAS, CAS or TAS: what this vehicle's reported airspeed (VFR_HUD.airspeed) is by its
    autopilot type (:data:`AIRSPEED_KIND_BY_AUTOPILOT`); ``[derive] airspeed_kind`` may say
    otherwise (:func:`mavframes.derive.airspeed_kind`)."""
    return AIRSPEED_KIND_BY_AUTOPILOT.get(vehicle.autopilot, DEFAULT_AIRSPEED_KIND)


class _Resampler:
    """Resamples one vehicle's source columns at its attitude rows, segment by segment.

    The plan of each source and staleness limit (clock, sort order, neighbours, weights) is made
    once and reused for all of its columns.
    """

    def __init__(self, att: Columns, segment: np.ndarray, stale_s: float):
        self.att, self.segment, self.stale_s = att, segment, stale_s
        self.order = _order(att)
        self.n = len(segment)
        self.segments = [slice(None)] if self.n == 0 or segment[0] == segment[-1] else [
            segment == seg for seg in np.unique(segment)
        ]  # fmt: skip
        self._plans: dict[tuple[int, float], tuple[Columns, list]] = {}

    def _plans_of(self, src: Columns, stale_s: float) -> list:
        """Per segment: (attitude rows, source rows in time order, plan)."""
        key = (id(src), stale_s)
        if key not in self._plans:
            plans = []
            if len(self.segments) > 1:
                # Segment of each source row: that of the last attitude row before it (file order).
                idx = np.searchsorted(self.order, _order(src), side="right") - 1
                src_seg = self.segment[np.clip(idx, 0, self.n - 1)]
            for rows in self.segments:
                sel = slice(None) if len(self.segments) == 1 else src_seg == self.segment[rows][0]
                t_boot_src = np.asarray(src["t_boot_s"])[sel]
                t_boot_dst = self.att["t_boot_s"][rows]
                if np.isfinite(t_boot_src.sum() + t_boot_dst.sum()):  # both carry the boot clock
                    t_src, t_dst = t_boot_src, t_boot_dst
                else:
                    t_src, t_dst = np.asarray(src["t_unix_s"])[sel], self.att["t_unix_s"][rows]
                src_rows = np.arange(len(src["t_unix_s"]))[sel]
                if np.any(np.diff(t_src) < 0):
                    o = np.argsort(t_src, kind="stable")
                    t_src, src_rows = t_src[o], src_rows[o]
                plans.append((rows, src_rows, InterpPlan.make(t_src, t_dst, stale_s)))
            self._plans[key] = (src, plans)  # keep src alive: its id stays unique
        return self._plans[key][1]

    def __call__(
        self, src: Columns, values: np.ndarray, angle: bool = False, stale_s: float | None = None
    ) -> np.ndarray:
        """``values`` (one per row of ``src``, which has rows) at every attitude row.

        ``angle``: the values are angles [rad], resampled continuously across +-pi.
        ``stale_s``: the staleness limit [s], by default the vehicle's.
        """
        values = np.asarray(values, dtype=np.float64)
        out = np.full((self.n,) + values.shape[1:], np.nan)
        for rows, src_rows, plan in self._plans_of(
            src, self.stale_s if stale_s is None else stale_s
        ):
            v = values[src_rows]
            if angle:
                out[rows] = frames.wrap_pi(plan.apply(np.unwrap(v)))
            else:
                out[rows] = plan.apply(v)
        return out


def _finite_rows(a: np.ndarray) -> np.ndarray:
    return np.isfinite(a).all(axis=-1) if a.ndim > 1 else np.isfinite(a)


@dataclass
class _Fed:
    """What one input entry gave: the column (None: no candidate sent), where it came from."""

    value: np.ndarray | None
    used: tuple[str, ...]  # the candidates' messages that fed it
    code: np.ndarray | None = None  # (N,) int8, row by row the feeding message (WIND_SOURCE_CODE)


def _feed(
    entry: Input,
    msgs: Mapping[str, Columns],
    rs: _Resampler,
    ctx: FeedContext,
    undefined: np.ndarray,
    choices: Mapping[str, str],
) -> _Fed:
    """Fill one :class:`~mavframes.ingest.inputs.Input` of one vehicle, flagging ``undefined``."""
    candidates, in_use = entry.candidates, True
    chosen = choices.get(entry.choice, "auto") if entry.choice is not None else "auto"
    if chosen != "auto":
        named = tuple(c for c in candidates if c.message == chosen)
        candidates, in_use = (named, True) if named else (candidates, False)

    def resampled(c) -> np.ndarray | None:
        cols = msgs.get(c.message)
        if cols is None or len(cols["t_unix_s"]) == 0:
            return None
        values = c.formula(cols, ctx) if c.formula is not None else cols.get(c.field)
        if values is None:
            return None
        return rs(cols, values, angle=entry.kind == "angle", stale_s=entry.max_gap_s)

    fed = _Fed(None, ())
    if entry.pick == "message":
        for c in candidates:
            value = resampled(c)
            if value is not None:
                fed = _Fed(value, (c.message,))
                break
    else:
        code = np.zeros(rs.n, dtype=np.int8) if entry.code is not None else None
        taken = np.zeros(rs.n, bool)
        for c in candidates:
            value = resampled(c)
            if value is None:
                continue
            if fed.value is None:
                fed = _Fed(np.full_like(value, np.nan), (), code)
            take = ~taken & _finite_rows(value)
            fed.value[take] = value[take]
            taken |= take
            fed.used += (c.message,)
            if code is not None:
                code[take] = WIND_SOURCE_CODE[c.message]
    if fed.value is None or not in_use:
        if entry.absent is not None:
            undefined[:] |= np.uint32(entry.absent)
    elif entry.stale is not None:
        undefined[~_finite_rows(fed.value)] |= np.uint32(entry.stale)
    return fed


def align_vehicle(
    vehicle: Vehicle,
    msgs: Mapping[str, Columns],
    stale_s: float = STALE_S,
    wind_source: str = "auto",
    origin: tuple[float, float, float] | None = None,
    *,
    segment_offset: int = 0,
    inputs: tuple[Input, ...] = INPUTS,
) -> Aligned:
    """Align one vehicle's SI message columns (already restricted to that vehicle).

    Every column but the attitude's own is filled by its entry of the input registry
    (``inputs``, :data:`mavframes.ingest.inputs.INPUTS`): candidates in order of preference,
    how they are picked, interpolation, staleness and the Undefined flags.
    ``wind_source`` is ``auto`` (WIND, else WIND_COV, row by row), ``WIND``, ``WIND_COV``,
    ``estimate`` or ``none``: the autopilot's wind (``wind_autopilot_ned``) comes from the one
    message named, else from all in ``auto`` order; for ``estimate`` and ``none`` the rows are
    flagged ``NO_WIND`` (derive fills in the estimate). ``origin`` (lat, lon, alt) fixes the
    local frame when LOCAL_POSITION_NED is absent; by default :func:`local_origin`.
    The reported airspeed's kind is the autopilot type's (:func:`airspeed_kind_of`);
    ``segment_offset`` numbers the segments from there (live: the reboots seen before).
    The result records its :class:`~mavframes.tables.Sources` and is read-only.
    """
    att = msgs["ATTITUDE"]
    n = len(att["t_unix_s"])
    segment = attitude_segments(att["t_boot_s"], att["t_unix_s"]) + np.int32(segment_offset)
    rs = _Resampler(att, segment, stale_s)
    undefined = np.zeros(n, dtype=np.uint32)
    ctx = FeedContext(origin=origin)
    columns: dict[str, np.ndarray] = {}
    provenance: dict[str, object] = {}
    for entry in inputs:
        fed = _feed(entry, msgs, rs, ctx, undefined, {"wind_source": wind_source})
        value = fed.value if fed.value is not None else np.full((n, *entry.shape), np.nan)
        columns[entry.column] = entry.finish(value) if entry.finish is not None else value
        if entry.code is not None:
            columns[entry.code] = fed.code if fed.code is not None else np.zeros(n, np.int8)
        if entry.provenance is not None:
            provenance[entry.provenance] = (
                fed.used if entry.pick == "row" else (fed.used or (entry.otherwise,))[0]
            )
    if not vehicle.flies:
        undefined |= np.uint32(Undefined.NOT_AIRCRAFT)

    press, temp = columns["press_abs_pa"], columns["temperature_k"]
    measured = bool((np.isfinite(press) & np.isfinite(temp)).any())
    sources = Sources(
        **provenance,
        origin=ctx.origin_used if provenance.get("position") == "GLOBAL_POSITION_INT" else None,
        airspeed_kind=airspeed_kind_of(vehicle),
        density="SCALED_PRESSURE" if measured else "ISA",
        wind_choice=wind_source,
    )
    return read_only(
        Aligned(
            vehicle=vehicle,
            sources=sources,
            t_unix_s=np.asarray(att["t_unix_s"], dtype=np.float64),
            t_boot_s=np.asarray(att["t_boot_s"], dtype=np.float64),
            segment=segment,
            roll=np.asarray(att["roll"], dtype=np.float64),
            pitch=np.asarray(att["pitch"], dtype=np.float64),
            yaw=np.asarray(att["yaw"], dtype=np.float64),
            omega_body=np.asarray(att["omega_body"], dtype=np.float64),
            **columns,
            undefined=undefined,
        )
    )


def split_vehicles(messages: Mapping[str, Columns]) -> dict[tuple[int, int], dict[str, Columns]]:
    """Group every message type's rows by (sysid, compid) of the senders that send ATTITUDE.

    Senders that declare themselves ground stations in their HEARTBEAT are left out.
    """
    att = messages.get("ATTITUDE")
    if att is None or len(att["t_unix_s"]) == 0:
        return {}
    # One integer per sender (compid < 256): unique on it, not on (N, 2) rows, which is slow.
    senders = np.unique(np.asarray(att["sysid"], np.int64) * 256 + np.asarray(att["compid"]))
    out: dict[tuple[int, int], dict[str, Columns]] = {}
    for sysid, compid in (divmod(k, 256) for k in senders.tolist()):
        per: dict[str, Columns] = {}
        for name, cols in messages.items():
            mask = (cols["sysid"] == sysid) & (cols["compid"] == compid)
            if mask.all():
                per[name] = cols  # every row is this sender's: no copy
            elif mask.any():
                per[name] = _take(cols, mask)
        beat = per.get("HEARTBEAT")
        if beat is not None and np.all(beat["type"] == MAV_TYPE_GCS):
            continue
        out[(sysid, compid)] = per
    return out


def align(
    messages: Mapping[str, Columns],
    names=lambda mav_type, autopilot: ("UNKNOWN", "UNKNOWN"),
    stale_s: float = STALE_S,
    wind_source: str = "auto",
) -> list[Aligned]:
    """Replay alignment of a whole log's SI columns: one :class:`Aligned` per vehicle.

    ``names(mav_type, autopilot)`` gives display names for the HEARTBEAT enums.
    """
    out = []
    for (sysid, compid), per in split_vehicles(messages).items():
        vehicle = vehicle_of(sysid, compid, per.get("HEARTBEAT"), names)
        out.append(align_vehicle(vehicle, per, stale_s=stale_s, wind_source=wind_source))
    return out
