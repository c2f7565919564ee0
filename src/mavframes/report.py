"""The ``info`` report: what a log holds and what can be derived from it, from which sources.

Its numbers come from :mod:`mavframes.flight_stats`, which ``batch`` tabulates as well.
"""

from __future__ import annotations

import numpy as np
from rich.console import Console
from rich.table import Table

from mavframes.calibration import airspeed_calibration, params_of
from mavframes.flight_stats import vehicle_stats
from mavframes.flight_story import FlightStory, flight_story
from mavframes.ingest.dialect import DEFAULT_DIALECT
from mavframes.ingest.logs.sources import DAMAGE_LABELS
from mavframes.ingest.vehicles import is_ground_station, vehicle_of
from mavframes.pipeline import Flight, enum_names
from mavframes.tables import WIND_SOURCES, Derived, Flag, Undefined


def _pct(mask: np.ndarray) -> str:
    return f"{100.0 * float(np.mean(mask)):.0f}%" if mask.size else "-"


def _senders(flight: Flight) -> Table:
    table = Table("sysid", "compid", "type", "autopilot", "role", title="Senders (HEARTBEAT)")
    hb = flight.messages.get("HEARTBEAT")
    names = enum_names(DEFAULT_DIALECT)
    vehicles = {(d.vehicle.sysid, d.vehicle.compid) for d in flight.vehicles}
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
            table.add_row(str(sysid), str(compid), v.type_name, v.autopilot_name, role)
    return table


def _rates(flight: Flight) -> Table:
    s = flight.source
    span = s.duration_s if np.isfinite(s.duration_s) and s.duration_s > 0 else 1e-9
    table = Table("message", "frames", "rate [Hz]", title="Messages (good frames, all senders)")
    for name, count in sorted(s.records.items(), key=lambda kv: -kv[1]):
        table.add_row(name, str(count), f"{count / span:.2f}")
    return table


def _availability(d: Derived) -> Table:
    a = d.aligned
    v, src = d.vehicle, a.sources
    t = Table("quantity", "source", "defined", title=f"{v.key}: {v.type_name} / {v.autopilot_name}")
    t.add_row(
        "attitude R_body_from_ned",
        "ATTITUDE_QUATERNION" if src.attitude == "ATTITUDE_QUATERNION" else "ATTITUDE (Euler)",
        _pct(np.isfinite(d.R_body_from_ned).all(axis=(1, 2))),
    )
    stale_v = (d.undefined & (Undefined.NO_VELOCITY | Undefined.STALE_VELOCITY)) != 0
    t.add_row("ground velocity V_g", ", else ".join(src.velocity) or "none", _pct(~stale_v))
    pos = {
        "LOCAL_POSITION_NED": "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT": "GLOBAL_POSITION_INT from the first fix",
    }.get(src.position, "none")
    t.add_row("position (trail)", pos, _pct(np.isfinite(a.position_ned).all(axis=1)))
    t.add_row("course chi, crab chi_c", "V_g (and heading)", _pct(np.isfinite(d.course)))
    t.add_row("flight path gamma", "V_g", _pct(np.isfinite(d.flight_path)))
    counts = np.bincount(d.wind_source, minlength=len(WIND_SOURCES))
    used = ", ".join(
        f"{n} {100 * c / len(d):.0f}%" for n, c in zip(WIND_SOURCES, counts, strict=True) if c
    )
    t.add_row("wind V_w", used, _pct(d.wind_source != 0))
    if not v.flies:
        t.add_row(
            "air data", f"{v.type_name} does not fly: V_a, alpha, beta, gamma_a not derived", "0%"
        )
        return t
    density = "SCALED_PRESSURE density" if src.density == "SCALED_PRESSURE" else "ISA density"
    t.add_row(
        "reported airspeed",
        f"{src.airspeed} ({src.airspeed_kind}) -> TAS with {density}"
        + (" at altitude" if src.density == "ISA" else ""),
        _pct(np.isfinite(a.airspeed_reported)),
    )
    t.add_row("airspeed V_a = |V_g - V_w|", "wind triangle", _pct(np.isfinite(d.airspeed_tas)))
    t.add_row("alpha, beta, gamma_a", "V_a in body (V_a >= threshold)", _pct(np.isfinite(d.alpha)))
    t.add_row(
        "autopilot's alpha, beta", src.aoa_ssa, _pct(np.isfinite(a.aoa_autopilot)),
    )  # fmt: skip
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
        table.add_row(*_sender(c.sysid, c.compid), DAMAGE_LABELS.get(c.kind, c.kind), c.record,
                      str(c.count))  # fmt: skip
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


def _print_story(console: Console, st: FlightStory) -> None:
    read = f", read from {st.firmware_source}" if st.firmware_source else ""
    console.print(
        f"start {st.start_utc or 'unknown (no wall clock)'},"
        f" firmware {st.firmware or 'unknown'}{read}",
        markup=False,
    )
    for v in st.vehicles:
        console.print(
            f"  {v.sysid}:{v.compid}: airborne {v.airborne_s:.0f} s, distance flown"
            f" {v.distance_m / 1000:.2f} km, highest {v.max_height_m:.0f} m above home"
        )
    if st.modes:
        changes = ", ".join(f"{m.text} at {m.t_s:.0f} s" for m in st.modes)
        console.print(f"  modes: {changes}")
    if st.arming:
        console.print("  arming: " + ", ".join(f"{a.text} at {a.t_s:.0f} s" for a in st.arming))
    if st.messages:
        console.print(f"  messages: {len(st.messages)}")
        for m in st.messages[:MAX_MESSAGES_SHOWN]:
            console.print(f"    {m.t_s:7.1f} s  {m.severity:<9} {m.text}", markup=False)
        if len(st.messages) > MAX_MESSAGES_SHOWN:
            console.print(f"    ... {len(st.messages) - MAX_MESSAGES_SHOWN} more (--json has all)")


def report(console: Console, flight: Flight, flags: dict[str, list[Flag]]) -> None:
    """Print the report of one log."""
    s = flight.source
    span = s.duration_s if np.isfinite(s.duration_s) else 0.0
    console.print(f"[bold]{flight.path.name}[/]: {s.summary()}")
    console.print(f"duration {span:.1f} s on the log clock")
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
        for f in flags.get(d.vehicle.key, []):
            console.print(
                f"  [yellow]{f.kind}[/] {f.t_start_s:.1f}-{f.t_stop_s:.1f} s"
                f" ({f.duration_s:.1f} s): {f.detail}"
            )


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
    ``why_no_rows``: the line said when there are no vehicles."""
    if title:
        console.print(title)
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


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None


def report_dict(flight: Flight, flags: dict[str, list[Flag]]) -> dict:
    """What :func:`report` prints, as plain JSON-ready data."""
    s = flight.source
    vehicles = []
    for d in flight.vehicles:
        v = d.vehicle
        vehicles.append({
            "sysid": v.sysid, "compid": v.compid, "type": v.type_name,
            "autopilot": v.autopilot_name, "samples": len(d),
            "alpha_defined_fraction": float(np.isfinite(d.alpha).mean()) if len(d) else 0.0,
            "undefined": {f.name: int(np.count_nonzero(d.undefined & f)) for f in Undefined
                          if np.count_nonzero(d.undefined & f)},
            "flags": [
                {"kind": f.kind, "t_start_s": f.t_start_s, "t_stop_s": f.t_stop_s,
                 "detail": f.detail}
                for f in flags.get(v.key, [])
            ],
        })  # fmt: skip
    return {
        "path": str(flight.path),
        "format": s.format,
        "t_first_unix_s": _finite(s.t_first_s),
        "t_last_unix_s": _finite(s.t_last_s),
        "duration_s": _finite(s.duration_s),
        "clock_note": s.clock_note,
        "range_s": list(s.range_s),
        "records": dict(sorted(s.records.items(), key=lambda kv: -kv[1])),
        "provenance": dict(s.provenance),
        "damage": s.damage.as_dict(),
        "story": story(flight).as_dict(),
        "vehicles": vehicles,
    }
