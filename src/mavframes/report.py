"""The ``info`` report: what a log holds and what can be derived from it, from which sources.

Its numbers come from :mod:`mavframes.flight_stats`, which ``batch`` tabulates as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from rich.console import Console
from rich.table import Table

from mavframes.calibration import airspeed_calibration, params_of
from mavframes.flight_stats import Residual, vehicle_stats
from mavframes.flight_story import FlightStory, flight_story
from mavframes.ingest.dialect import DEFAULT_DIALECT
from mavframes.ingest.logs.sources import DAMAGE_LABELS
from mavframes.ingest.vehicles import is_ground_station, vehicle_of
from mavframes.pipeline import Flight, enum_names
from mavframes.tables import WIND_SOURCES, Derived, Flag, Undefined
from mavframes.text import for_markup, printable


def _sender_rows(flight: Flight) -> list[dict]:
    """Every HEARTBEAT sender: sysid, compid, type, autopilot and its role in the report."""
    hb = flight.messages.get("HEARTBEAT")
    names = enum_names(DEFAULT_DIALECT)
    vehicles = {(d.vehicle.sysid, d.vehicle.compid) for d in flight.vehicles}
    rows = []
    if hb is not None:
        keys = np.unique(np.stack([hb["sysid"], hb["compid"]], axis=-1), axis=0)
        for sysid, compid in keys.tolist():
            sel = (hb["sysid"] == sysid) & (hb["compid"] == compid)
            v = vehicle_of(sysid, compid, {k: c[sel] for k, c in hb.items()}, names)
            role = (
                "vehicle" if (sysid, compid) in vehicles
                else "ground station (ignored)" if is_ground_station(v)
                else "no attitude (ignored)"
            )  # fmt: skip
            rows.append({"sysid": sysid, "compid": compid, "type": v.type_name,
                         "autopilot": v.autopilot_name, "role": role})  # fmt: skip
    return rows


def _senders(flight: Flight) -> Table:
    table = Table("sysid", "compid", "type", "autopilot", "role", title="Senders (HEARTBEAT)")
    for r in _sender_rows(flight):
        table.add_row(str(r["sysid"]), str(r["compid"]), r["type"], r["autopilot"], r["role"])
    return table


def _rate_rows(flight: Flight) -> list[tuple[str, int, float]]:
    """Good frames and their rate [Hz] over the log's duration, per message, most first."""
    s = flight.source
    span = s.duration_s if np.isfinite(s.duration_s) and s.duration_s > 0 else 1e-9
    return [
        (name, count, count / span)
        for name, count in sorted(s.records.items(), key=lambda kv: -kv[1])
    ]


def _rates(flight: Flight) -> Table:
    table = Table("message", "frames", "rate [Hz]", title="Messages (good frames, all senders)")
    for name, count, rate in _rate_rows(flight):
        table.add_row(for_markup(name), str(count), f"{rate:.2f}")
    return table


def _fraction(mask: np.ndarray) -> float | None:
    return float(np.mean(mask)) if mask.size else None


def _pct(fraction: float | None) -> str:
    return f"{100.0 * fraction:.0f}%" if fraction is not None else "-"


def _source_rows(d: Derived) -> list[tuple[str, str, float | None]]:
    """What each quantity is derived from and on which fraction of the rows it is defined
    (None: no rows)."""
    a = d.aligned
    v, src = d.vehicle, a.sources
    rows = [(
        "attitude R_body_from_ned",
        "ATTITUDE_QUATERNION" if src.attitude == "ATTITUDE_QUATERNION" else "ATTITUDE (Euler)",
        _fraction(np.isfinite(d.R_body_from_ned).all(axis=(1, 2))),
    )]  # fmt: skip
    stale_v = (d.undefined & (Undefined.NO_VELOCITY | Undefined.STALE_VELOCITY)) != 0
    rows.append(
        ("ground velocity V_g", ", else ".join(src.velocity) or "none", _fraction(~stale_v))
    )
    pos = {
        "LOCAL_POSITION_NED": "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT": "GLOBAL_POSITION_INT from the first fix",
    }.get(src.position, "none")
    rows.append(("position (trail)", pos, _fraction(np.isfinite(a.position_ned).all(axis=1))))
    rows.append(("course chi, crab chi_c", "V_g (and heading)", _fraction(np.isfinite(d.course))))
    rows.append(("flight path gamma", "V_g", _fraction(np.isfinite(d.flight_path))))
    counts = np.bincount(d.wind_source, minlength=len(WIND_SOURCES))
    used = ", ".join(
        f"{n} {100 * c / len(d):.0f}%" for n, c in zip(WIND_SOURCES, counts, strict=True) if c
    )
    rows.append(("wind V_w", used, _fraction(d.wind_source != 0)))
    if not v.flies:
        rows.append((
            "air data", f"{v.type_name} does not fly: V_a, alpha, beta, gamma_a not derived", 0.0
        ))  # fmt: skip
        return rows
    density = "SCALED_PRESSURE density" if src.density == "SCALED_PRESSURE" else "ISA density"
    rows.append((
        "reported airspeed",
        f"{src.airspeed} ({src.airspeed_kind}) -> TAS with {density}"
        + (" at altitude" if src.density == "ISA" else ""),
        _fraction(np.isfinite(a.airspeed_reported)),
    ))  # fmt: skip
    rows.append((
        "airspeed V_a = |V_g - V_w|", "wind triangle", _fraction(np.isfinite(d.airspeed_tas))
    ))  # fmt: skip
    rows.append((
        "alpha, beta, gamma_a", "V_a in body (V_a >= threshold)", _fraction(np.isfinite(d.alpha))
    ))  # fmt: skip
    rows.append(("autopilot's alpha, beta", src.aoa_ssa, _fraction(np.isfinite(a.aoa_autopilot))))
    return rows


def _availability(d: Derived) -> Table:
    v = d.vehicle
    t = Table("quantity", "source", "defined", title=f"{v.key}: {v.type_name} / {v.autopilot_name}")
    for quantity, source, fraction in _source_rows(d):
        t.add_row(quantity, source, _pct(fraction))
    return t


def _undefined(d: Derived) -> str:
    parts = []
    for f in Undefined:
        n = int(np.count_nonzero(d.undefined & f))
        if n:
            parts.append(f"{f.name} {100 * n / len(d):.0f}%")
    return ", ".join(parts) or "none"


def _cross_checks(d: Derived) -> list[str]:
    st = vehicle_stats(d, [])
    lines = []
    for name, r in (("alpha - AOA", st.alpha_minus_aoa_deg), ("beta - SSA", st.beta_minus_ssa_deg)):
        if r.samples:
            lines.append(f"{name}: median {r.median_abs:.2f} deg, 95% {r.p95_abs:.2f} deg")
    r = st.airspeed_residual_mps
    if r.samples:
        lines.append(
            f"|V_g - V_w| - TAS: median {r.median:+.2f} m/s, 95% of |.| {r.p95_abs:.2f} m/s"
        )
    r = st.wind_estimate_minus_autopilot_mps
    if r.samples:
        lines.append(
            f"estimated wind vs the autopilot's: median difference {r.median:.2f} m/s"
            f" over {r.samples} samples"
        )
    return lines


def _sender(sysid: int | None, compid: int | None) -> tuple[str, str]:
    return ("-" if sysid is None else str(sysid)), ("-" if compid is None else str(compid))


def _damage(flight: Flight) -> Table | None:
    """Damaged records per sender (as their headers claim), kind and record type."""
    d = flight.source.damage
    if not d.counts:
        return None
    table = Table("sysid", "compid", "damage", "record", "count", title="Damaged records")
    for c in d.counts:
        table.add_row(*_sender(c.sysid, c.compid), DAMAGE_LABELS.get(c.kind, c.kind),
                      for_markup(c.record), str(c.count))  # fmt: skip
    return table


def _sequence(flight: Flight) -> Table | None:
    """Sequence-number loss per sender (as pymavlink's mavloss counts it)."""
    seq = flight.source.damage.sequence
    if not seq:
        return None
    table = Table("sysid", "compid", "received", "lost", "loss", title="Sequence loss per sender")
    for x in seq:
        table.add_row(str(x.sysid), str(x.compid), str(x.received), str(x.lost),
                      f"{100 * x.lost_fraction:.1f}%")  # fmt: skip
    return table


def story(flight: Flight) -> FlightStory:
    """The flight's story (:func:`mavframes.flight_story.flight_story`) for its vehicles."""
    return flight_story(
        flight.source, [(d.vehicle.sysid, d.vehicle.compid) for d in flight.vehicles]
    )


#: Messages listed in the text report (the JSON has them all).
MAX_MESSAGES_SHOWN = 20


@dataclass(frozen=True)
class ReportClock:
    """The one clock every time of a report is on, in seconds from the log's start.

    ``name`` is ``"log"`` (the log's wall clock) or ``"boot"`` (the autopilot's boot clock, in a
    log without a wall clock; ``note`` says why), ``column`` the time column it is read from
    (:attr:`~mavframes.ingest.logs.sources.SourceLog.clock`), ``t0_s`` the log's start on it.
    """

    name: str
    column: str
    t0_s: float
    note: str = ""

    @property
    def text(self) -> str:
        """How the report names it: ``on the log clock``, ``on the boot clock (why)``."""
        return f"on the {self.name} clock" + (f" ({self.note})" if self.note else "")

    def of(self, d: Derived, row: int) -> float:
        """A row of a vehicle's table on this clock [s from the log's start]."""
        return float(getattr(d.aligned, self.column)[row] - self.t0_s)


def report_clock(flight: Flight) -> ReportClock:
    """The clock of a log's report: its wall clock where it has one, else its boot clock."""
    s = flight.source
    boot = not s.wall_clock
    return ReportClock(
        "boot" if boot else "log", s.clock, s.t_first_s, s.clock_note if boot else ""
    )


@dataclass(frozen=True)
class FlagSpan:
    """A flag's span on the report's clock [s from the log's start]."""

    flag: Flag
    start_s: float
    stop_s: float

    @property
    def duration_s(self) -> float:
        return self.stop_s - self.start_s


def flag_spans(d: Derived, flags: list[Flag], clock: ReportClock) -> list[FlagSpan]:
    """Each flag of a vehicle with its span on the report's clock, in the order they began on
    it (the order of the boot clock's flags differs across a reboot)."""
    spans = [_flag_span(d, f, clock) for f in flags]
    return sorted(spans, key=lambda f: f.start_s if np.isfinite(f.start_s) else math.inf)


def _flag_span(d: Derived, f: Flag, clock: ReportClock) -> FlagSpan:
    return FlagSpan(f, clock.of(d, f.start_row), clock.of(d, f.stop_row - 1))


def _span(a: float, b: float) -> str:
    return f"{_s(a)}-{_s(b)} s"


def _s(x: float, fmt: str = ".1f") -> str:
    return format(x, fmt) if np.isfinite(x) else "?"


def _flag_line(f: FlagSpan) -> str:
    return (
        f"[yellow]{f.flag.kind}[/] {_span(f.start_s, f.stop_s)} ({_s(f.duration_s)} s):"
        f" {f.flag.detail}"
    )


def _flag_groups(spans: list[FlagSpan]) -> dict[str, list[FlagSpan]]:
    """The spans by kind, kinds in the order they were first raised."""
    groups: dict[str, list[FlagSpan]] = {}
    for f in spans:
        groups.setdefault(f.flag.kind, []).append(f)
    return groups


def _flag_summary_line(kind: str, group: list[FlagSpan]) -> str:
    """One line for the spans of one kind (the line of its span when there is one)."""
    if len(group) == 1:
        return _flag_line(group[0])
    first, last = group[0], group[-1]
    details = {f.flag.detail for f in group}
    detail = f": {details.pop()}" if len(details) == 1 else ""
    total = sum(f.duration_s for f in group)
    return (
        f"[yellow]{kind}[/] {len(group)} times, {_s(total)} s in all, first"
        f" {_span(first.start_s, first.stop_s)}, last {_span(last.start_s, last.stop_s)}{detail}"
    )


def _print_story(console: Console, st: FlightStory) -> None:
    read = f", read from {st.firmware_source}" if st.firmware_source else ""
    console.print(
        f"start {st.start_utc or 'unknown (no wall clock)'},"
        f" firmware {printable(st.firmware or 'unknown')}{printable(read)}",
        markup=False,
    )
    for v in st.vehicles:
        high = (
            f"highest {v.max_height_m:.0f} m above home"
            if np.isfinite(v.max_height_m)
            else f"height unknown ({NO_FIX})"
        )
        console.print(
            f"  {v.sysid}:{v.compid}: airborne {v.airborne_s:.0f} s, distance flown"
            f" {v.distance_m / 1000:.2f} km, {high}"
        )
    if st.modes:
        changes = ", ".join(f"{for_markup(m.text)} at {_s(m.t_s, '.0f')} s" for m in st.modes)
        console.print(f"  modes: {changes}")
    if st.arming:
        console.print(
            "  arming: " + ", ".join(f"{a.text} at {_s(a.t_s, '.0f')} s" for a in st.arming)
        )
    if st.messages:
        console.print(f"  messages: {len(st.messages)}")
        for m in st.messages[:MAX_MESSAGES_SHOWN]:
            console.print(
                f"    {_s(m.t_s):>7} s  {m.severity:<9} {printable(m.text)}", markup=False
            )
        if len(st.messages) > MAX_MESSAGES_SHOWN:
            console.print(f"    ... {len(st.messages) - MAX_MESSAGES_SHOWN} more (--json has all)")


#: Why a vehicle's height above home is unknown.
NO_FIX = "no position fix"


def report(
    console: Console, flight: Flight, flags: dict[str, list[Flag]], all_flags: bool = False
) -> None:
    """Print the report of one log: every time on one clock (:func:`report_clock`); flags raised
    more than once are one line per kind (count, total time, first and last span) unless
    ``all_flags``."""
    s = flight.source
    clock = report_clock(flight)
    span = s.duration_s if np.isfinite(s.duration_s) else 0.0
    console.print(f"[bold]{for_markup(flight.path.name)}[/]: {for_markup(s.summary())}")
    console.print(f"duration {span:.1f} s {clock.text}", markup=False)
    if clock.name == "boot" and np.isfinite(clock.t0_s):
        console.print(f"times in s from the log's start, {clock.t0_s:.1f} s after boot")
    _print_story(console, story(flight))
    console.print(_senders(flight))
    console.print(_rates(flight))
    for table in (_damage(flight), _sequence(flight)):
        if table is not None:
            console.print(table)
    if not flight.vehicles:
        console.print("no vehicle sent attitude messages: nothing can be derived")
    for d in flight.vehicles:
        console.print(_availability(d))
        console.print(f"  undefined rows, by reason: {_undefined(d)}")
        for line in _cross_checks(d):
            console.print(f"  {line}")
        cal = airspeed_calibration(d, params_of(flight.messages, d.vehicle.sysid, d.vehicle.compid))
        if cal is not None:
            console.print(f"  {cal.text}")
        spans = flag_spans(d, flags.get(d.vehicle.key, []), clock)
        if all_flags:
            lines = [_flag_line(f) for f in spans]
        else:
            lines = [_flag_summary_line(k, g) for k, g in _flag_groups(spans).items()]
        for line in lines:
            console.print(f"  {line}")
        if not all_flags and len(lines) < len(spans):
            console.print("  (--all-flags lists every span)")


def summary(
    console: Console,
    vehicles: list[Derived],
    flags: dict[str, list[Flag]] | None = None,
    title: str | None = None,
    params: dict[tuple[int, int], dict[str, float]] | None = None,
    why_no_rows: str = "no vehicle sent attitude messages: nothing to derive",
) -> None:
    """A short table per vehicle: rows, time span, what could be derived, the airspeed
    calibration, the flags. ``params``: each vehicle's parameters (PARAM_VALUE), if known;
    ``why_no_rows``: the line said when there are no vehicles. ``title``: one line, shown as it
    is (it names files and links: :mod:`mavframes.text`)."""
    if title:
        console.print(for_markup(title))
    if not vehicles:
        console.print(f"  {why_no_rows}")
    for d in vehicles:
        v, a = d.vehicle, d.aligned
        t = a.t_boot_s if np.isfinite(a.t_boot_s).all() else a.t_unix_s
        span = float(t[-1] - t[0]) if len(d) else 0.0
        console.print(
            f"  {v.key}: {v.type_name} / {v.autopilot_name}, {len(d)} attitude samples over"
            f" {span:.1f} s"
        )
        if not v.flies:
            console.print(
                f"    {v.type_name} does not fly: no air data (V_a, alpha, beta, gamma_a)"
            )
        else:
            ok = np.isfinite(d.alpha)
            median = f" (median V_a {np.nanmedian(d.airspeed_tas[ok]):.1f} m/s)" if ok.any() else ""
            console.print(f"    alpha/beta defined on {100 * ok.mean():.0f}% of samples{median}")
        counts = np.bincount(d.wind_source, minlength=len(WIND_SOURCES))
        used = ", ".join(
            f"{name} {100 * c / max(len(d), 1):.0f}%"
            for name, c in zip(WIND_SOURCES, counts, strict=True)
            if c
        )
        console.print(f"    wind source: {used}")
        cal = airspeed_calibration(d, (params or {}).get((v.sysid, v.compid)))
        if cal is not None:
            console.print(f"    {cal.text}")
        for f in (flags or {}).get(v.key, []):
            console.print(
                f"    [yellow]{f.kind}[/] {f.t_start_s:.1f}-{f.t_stop_s:.1f} s: {f.detail}"
            )


def json_ready(x: Any) -> Any:
    """``x`` as plain JSON data: NumPy scalars and arrays as numbers and lists, NaN and
    infinities as None (null), tuples as lists."""
    if isinstance(x, dict):
        return {k: json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _residual(r: Residual, unit: str) -> dict[str, Any]:
    return {
        f"median_{unit}": r.median, f"median_abs_{unit}": r.median_abs,
        f"p95_abs_{unit}": r.p95_abs, "samples": r.samples,
    }  # fmt: skip


def _vehicle_dict(flight: Flight, d: Derived, flags: list[Flag], clock: ReportClock) -> dict:
    v = d.vehicle
    in_order = [_flag_span(d, f, clock) for f in flags]
    spans = flag_spans(d, flags, clock)
    st = vehicle_stats(d, [])
    cal = airspeed_calibration(d, params_of(flight.messages, v.sysid, v.compid))
    return {
        "sysid": v.sysid, "compid": v.compid, "type": v.type_name,
        "autopilot": v.autopilot_name, "samples": len(d),
        "alpha_defined_fraction": float(np.isfinite(d.alpha).mean()) if len(d) else 0.0,
        "undefined": {f.name: int(np.count_nonzero(d.undefined & f)) for f in Undefined
                      if np.count_nonzero(d.undefined & f)},
        "flags": [
            {"kind": f.flag.kind, "t_start_s": f.flag.t_start_s, "t_stop_s": f.flag.t_stop_s,
             "detail": f.flag.detail, "start_s": f.start_s, "stop_s": f.stop_s,
             "duration_s": f.duration_s}
            for f in in_order
        ],
        "flag_kinds": {
            kind: {"count": len(g), "total_s": sum(f.duration_s for f in g),
                   "first_start_s": g[0].start_s, "first_stop_s": g[0].stop_s,
                   "last_start_s": g[-1].start_s, "last_stop_s": g[-1].stop_s}
            for kind, g in _flag_groups(spans).items()
        },
        "sources": [
            {"quantity": q, "source": src, "defined_fraction": frac}
            for q, src, frac in _source_rows(d)
        ],
        "residuals": {
            "alpha_minus_aoa_deg": _residual(st.alpha_minus_aoa_deg, "deg"),
            "beta_minus_ssa_deg": _residual(st.beta_minus_ssa_deg, "deg"),
            "airspeed_minus_tas_mps": _residual(st.airspeed_residual_mps, "mps"),
            "wind_estimate_minus_autopilot_mps": _residual(
                st.wind_estimate_minus_autopilot_mps, "mps"),
        },
        "airspeed_calibration": None if cal is None else {
            "scale_k": cal.scale, "scale_k_sigma": cal.scale_sigma,
            "well_determined": cal.well_determined, "change": cal.change, "param": cal.param,
            "param_old": cal.old_value, "param_new": cal.new_value, "text": cal.text,
        },
    }  # fmt: skip


def report_dict(flight: Flight, flags: dict[str, list[Flag]]) -> dict:
    """What :func:`report` prints, as plain data: pass it through :func:`json_ready` (NaN, an
    undefined number, becomes null; ``why_null`` gives the reason where the text states one).

    Times are seconds from the log's start on ``clock`` (the story's, the flags' ``start_s``
    and ``stop_s``, ``flag_kinds``); a flag's ``t_start_s`` / ``t_stop_s`` are on its vehicle's
    timeline (the boot clock where every row has it), and ``flags`` are in that order."""
    s = flight.source
    clock = report_clock(flight)
    wall = s.wall_clock
    st = story(flight).as_dict()
    if st["start_utc"] is None:
        st["why_null"] = {"start_utc": "no wall clock"}
    for v in st["vehicles"]:
        if not np.isfinite(v["max_height_m"]):
            v["why_null"] = {"max_height_m": NO_FIX}
    rates_known = np.isfinite(s.duration_s) and s.duration_s > 0
    doc = {
        "path": str(flight.path),
        "format": s.format,
        "t_first_unix_s": float(s.t_first_s) if wall else None,
        "t_last_unix_s": float(s.t_last_s) if wall else None,
        "duration_s": float(s.duration_s),
        "clock_note": s.clock_note,
        "clock": {
            "name": clock.name,
            "column": clock.column,
            "t_first_s": clock.t0_s,
            "note": clock.note,
        },  # fmt: skip
        "range_s": list(s.range_s),
        "records": dict(sorted(s.records.items(), key=lambda kv: -kv[1])),
        "rates_hz": {name: rate if rates_known else None for name, _, rate in _rate_rows(flight)},
        "provenance": dict(s.provenance),
        "damage": s.damage.as_dict(),
        "senders": _sender_rows(flight),
        "story": st,
        "vehicles": [
            _vehicle_dict(flight, d, flags.get(d.vehicle.key, []), clock) for d in flight.vehicles
        ],  # fmt: skip
    }
    if not wall:
        doc["why_null"] = {"t_first_unix_s": s.clock_note, "t_last_unix_s": s.clock_note}
    if not rates_known:
        doc.setdefault("why_null", {})["rates_hz"] = "the log has no duration"
    return doc
