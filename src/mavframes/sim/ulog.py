"""Simulated flights written as PX4 ULog (``.ulg``) onboard logs, and a small ULog writer.

The writer follows the ULog file format (PX4 ``docs/en/dev_log/ulog_file_format.md``): a 16-byte
header (the magic ``ULog`` 0x01 0x12 0x35, file version 1, the start time [us]); then messages of
a 3-byte header (``uint16`` payload size, ``uint8`` type) and a payload, little-endian:

* definitions: the flag bits ``B`` (first, all zero: no appended data), the formats ``F``
  (``"name:type field;type field;..."``, packed, no implicit padding), info ``I``
  (``uint8`` key length, ``"type key"``, value) and initial parameters ``P`` (the same layout);
* data: subscriptions ``A`` (``uint8`` multi_id, ``uint16`` msg_id, topic name), data ``D``
  (``uint16`` msg_id, then the packed struct: the first field is ``uint64 timestamp`` [us since
  boot]), logged strings ``L`` (``uint8`` level as an ASCII syslog digit, ``uint64`` timestamp,
  text) and a sync ``S`` (the 8 sync bytes) at the start of the data section.

Data messages of all topics are interleaved in timestamp order (topics in :data:`TOPICS` order
at equal times), assembled with NumPy one topic at a time, never message by message.

:func:`write_ulog` writes the simulator's flight as PX4 logs it, at the **same times** as the
``.tlog`` of the same configuration sends the MAVLink message PX4 would stream from each topic
(vehicle_attitude and vehicle_angular_velocity at ATTITUDE's times, vehicle_local_position at
LOCAL_POSITION_NED's, vehicle_global_position at GLOBAL_POSITION_INT's, airspeed_validated at
VFR_HUD's, wind at WIND's, vehicle_air_data at SCALED_PRESSURE's, vehicle_gps_position at
GPS_RAW_INT's, vehicle_status at HEARTBEAT's), so both files align to the same rows. Values as
PX4 logs them: q (w, x, y, z) body -> NED; NED position and velocity [m, m/s]; airspeed as
**CAS** (``calibrated_airspeed_m_s``, from the true airspeed and the ISA static pressure and
temperature) besides the true airspeed; the wind NED toward (horizontal only: PX4 estimates no
vertical wind); baro pressure [Pa] and temperature [degC, at 0.01 degC resolution like the
tlog's SCALED_PRESSURE]; GPS UTC time. The simulator's truth is
logged too, as PX4's SITL does, in ``vehicle_attitude_groundtruth`` /
``vehicle_local_position_groundtruth`` / ``vehicle_global_position_groundtruth`` (at the
attitude times).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from mavframes import frames
from mavframes.sim.autopilot import Autopilot, due_times_ms
from mavframes.sim.config import SimConfig
from mavframes.sim.flight import Flight, Truth
from mavframes.sim.tlog import SimResult, _configs

#: The file header as PX4's logger writes it (the ULog file format, "Definition: header"): the
#: magic, the version byte, then the start time [us]. Written here from the format's definition,
#: not taken from the reader, so that reading the simulator's log back tests the reader.
ULOG_MAGIC = b"ULog\x01\x12\x35"
ULOG_VERSION = 1
#: vehicle_status.arming_state of an armed vehicle (PX4's ``ARMING_STATE_ARMED``).
ARMING_STATE_ARMED = 2
SYNC_BYTES = b"\x2f\x73\x13\x20\x25\x0c\xbb\x12"
#: Logged-string levels: syslog numbers as ASCII digits (MAV_SEVERITY uses the same numbers).
LEVEL_INFO, LEVEL_NOTICE = ord("6"), ord("5")

#: ULog field type -> NumPy dtype (little-endian).
_DTYPES = {
    "int8_t": "i1",
    "uint8_t": "u1",
    "bool": "u1",
    "char": "S1",
    "int16_t": "<i2",
    "uint16_t": "<u2",
    "int32_t": "<i4",
    "uint32_t": "<u4",
    "int64_t": "<i8",
    "uint64_t": "<u8",
    "float": "<f4",
    "double": "<f8",
}


@dataclass(frozen=True)
class Topic:
    """One ULog message format: its name and ``(type, field)`` pairs, e.g. ``("float[4]", "q")``.

    The first field must be ``uint64_t timestamp``. Fields named ``_padding*`` are written as
    zero bytes within a record and left out at its end (as PX4 pads its structs and logs them).
    """

    name: str
    fields: tuple[tuple[str, str], ...]

    def __post_init__(self) -> None:
        if self.fields[0] != ("uint64_t", "timestamp"):
            raise ValueError(f"{self.name}: the first field must be 'uint64_t timestamp'")

    @property
    def format_text(self) -> str:
        """The ``F`` message: ``"name:type field;type field;"``."""
        return self.name + ":" + "".join(f"{t} {n};" for t, n in self.fields)

    @property
    def dtype(self) -> np.dtype:
        """Packed structured dtype of one logged record (arrays as sub-arrays).

        Trailing ``_padding*`` fields are in the format but not in the data: PX4's logger leaves
        them out, and readers expect records without them.
        """
        fields = list(self.fields)
        while fields[-1][1].startswith("_padding"):
            fields.pop()
        parts = []
        for type_str, name in fields:
            base, _, rest = type_str.partition("[")
            shape = (int(rest.rstrip("]")),) if rest else ()
            parts.append((name, _DTYPES[base], shape))
        return np.dtype(parts)  # packed: no alignment, as ULog's formats are


def _msg(kind: str, payload: bytes) -> bytes:
    if len(payload) > 0xFFFF:
        raise ValueError(f"ULog message {kind!r} too long ({len(payload)} bytes)")
    return struct.pack("<HB", len(payload), ord(kind)) + payload


def _key_value(type_str: str, key: str, value: object) -> bytes:
    """Payload of an ``I`` or ``P`` message: key length, ``"type key"``, value bytes."""
    if type_str == "char":
        raw = str(value).encode()
        type_str = f"char[{len(raw)}]"
    else:
        raw = np.array([value], dtype=_DTYPES[type_str]).tobytes()
    text = f"{type_str} {key}".encode()
    return struct.pack("<B", len(text)) + text + raw


class UlogWriter:
    """Writes one ULog file: definitions first, then the data section (vectorised per topic).

    Usage: ``w = UlogWriter(f, start_us)``, ``w.info(...)`` / ``w.parameter(...)``, then
    :meth:`write_data` once with every topic's records and the logged strings.
    """

    def __init__(self, out: BinaryIO, start_us: int) -> None:
        self.out = out
        out.write(ULOG_MAGIC + bytes([ULOG_VERSION]) + struct.pack("<Q", int(start_us)))
        # Flag bits: 8 compat flags, 8 incompat flags, 3 appended-data offsets; all zero.
        out.write(_msg("B", bytes(16) + struct.pack("<3Q", 0, 0, 0)))
        self.bytes_data = 0

    def info(self, key: str, type_str: str, value: object) -> None:
        """An info message (``type_str`` ``"char"`` for a string, else a ULog scalar type)."""
        self.out.write(_msg("I", _key_value(type_str, key, value)))

    def parameter(self, name: str, value: float | int) -> None:
        """An initial parameter: ``int32_t`` for an int, ``float`` otherwise (as PX4 has them)."""
        type_str = "int32_t" if isinstance(value, int) else "float"
        self.out.write(_msg("P", _key_value(type_str, name, value)))

    def write_data(
        self,
        records: Sequence[tuple[Topic, np.ndarray]],
        strings: Sequence[tuple[int, int, str]] = (),
    ) -> dict[str, int]:
        """Formats, subscriptions and the data section of ``records`` and ``strings``.

        ``records``: per topic, a structured array of ``topic.dtype`` (instance 0, one topic
        name once); ``strings``: ``(level, timestamp_us, text)``. Every message is placed in
        timestamp order. Returns topic name -> records written.
        """
        for topic, _ in records:
            self.out.write(_msg("F", topic.format_text.encode()))
        for msg_id, (topic, _) in enumerate(records):
            self.out.write(_msg("A", struct.pack("<BH", 0, msg_id) + topic.name.encode()))
        self.out.write(_msg("S", SYNC_BYTES))
        blobs, starts, lengths, times = [], [], [], []
        offset = 0
        for msg_id, (topic, arr) in enumerate(records):
            arr = np.asarray(arr, dtype=topic.dtype)
            n, size = len(arr), topic.dtype.itemsize
            head = np.dtype([("size", "<u2"), ("kind", "u1"), ("msg_id", "<u2")])
            whole = np.zeros(n, dtype=np.dtype([("h", head), ("d", topic.dtype)]))
            whole["h"]["size"] = size + 2
            whole["h"]["kind"] = ord("D")
            whole["h"]["msg_id"] = msg_id
            whole["d"] = arr
            rec_len = whole.dtype.itemsize
            blobs.append(whole.view(np.uint8).reshape(-1))
            starts.append(offset + rec_len * np.arange(n, dtype=np.int64))
            lengths.append(np.full(n, rec_len, dtype=np.int64))
            times.append(arr["timestamp"].astype(np.int64))
            offset += rec_len * n
        for level, t_us, text in strings:
            raw = _msg("L", struct.pack("<BQ", level, t_us) + text.encode())
            blobs.append(np.frombuffer(raw, dtype=np.uint8))
            starts.append(np.array([offset]))
            lengths.append(np.array([len(raw)]))
            times.append(np.array([t_us], dtype=np.int64))
            offset += len(raw)
        if blobs:
            data = np.concatenate(blobs)
            start, length, t = (np.concatenate(a) for a in (starts, lengths, times))
            order = np.argsort(t, kind="stable")
            start, length = start[order], length[order]
            # Gather the records' bytes in time order: one index per output byte.
            first_out = np.concatenate([[0], np.cumsum(length)[:-1]])
            idx = np.repeat(start - first_out, length) + np.arange(int(length.sum()))
            buf = data[idx].tobytes()
            self.out.write(buf)
            self.bytes_data = len(buf)
        return {topic.name: len(arr) for topic, arr in records}


def _t(n: str) -> tuple[str, str]:
    return ("uint64_t", n)


def _fl(*names: str) -> tuple[tuple[str, str], ...]:
    return tuple(("float", n) for n in names)


def _b(*names: str) -> tuple[tuple[str, str], ...]:
    return tuple(("bool", n) for n in names)


#: The topics written, with the fields of PX4's messages that a frame monitor reads (PX4
#: v1.14 names; ULog is self-describing, so a subset of a message's fields is a valid log).
TOPICS: dict[str, Topic] = {
    t.name: t
    for t in (
        Topic(
            "vehicle_status",
            (_t("timestamp"),)
            + tuple(
                ("uint8_t", n)
                for n in (
                    "nav_state",
                    "arming_state",
                    "vehicle_type",
                    "system_type",
                    "system_id",
                    "component_id",
                )
            )
            + _b("is_vtol", "failsafe"),
        ),  # fmt: skip
        Topic(
            "vehicle_attitude",
            (_t("timestamp"), _t("timestamp_sample"), ("float[4]", "q"))
            + (("float[4]", "delta_q_reset"), ("uint8_t", "quat_reset_counter"))
            + (("uint8_t[7]", "_padding0"),),
        ),
        Topic(
            "vehicle_angular_velocity",
            (_t("timestamp"), _t("timestamp_sample"), ("float[3]", "xyz")),
        ),
        Topic(
            "vehicle_local_position",
            (_t("timestamp"), _t("timestamp_sample"), _t("ref_timestamp"))
            + (("double", "ref_lat"), ("double", "ref_lon"))
            + _fl("x", "y", "z", "vx", "vy", "vz", "heading", "ref_alt", "eph", "epv")
            + _b("xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "xy_global", "z_global"),
        ),
        Topic(
            "vehicle_global_position",
            (_t("timestamp"), _t("timestamp_sample"), ("double", "lat"), ("double", "lon"))
            + _fl("alt", "eph", "epv"),
        ),
        Topic(
            "airspeed_validated",
            (_t("timestamp"),)
            + _fl("indicated_airspeed_m_s", "calibrated_airspeed_m_s", "true_airspeed_m_s")
            + _fl("calibrated_ground_minus_wind_m_s", "true_ground_minus_wind_m_s")
            + _b("airspeed_sensor_measurement_valid")
            + (("int8_t", "selected_airspeed_index"),),
        ),
        Topic(
            "wind",
            (_t("timestamp"), _t("timestamp_sample"))
            + _fl("windspeed_north", "windspeed_east", "variance_north", "variance_east"),
        ),
        Topic(
            "vehicle_air_data",
            (_t("timestamp"), _t("timestamp_sample"), ("uint32_t", "baro_device_id"))
            + _fl("baro_alt_meter", "baro_temp_celcius", "baro_pressure_pa", "rho"),
        ),
        Topic(
            "vehicle_gps_position",
            (_t("timestamp"), _t("time_utc_usec"))
            + (("int32_t", "lat"), ("int32_t", "lon"), ("int32_t", "alt"))
            + _fl("eph", "epv", "vel_m_s", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s", "cog_rad")
            + (("uint8_t", "fix_type"), ("uint8_t", "satellites_used"))
            + _b("vel_ned_valid"),
        ),
        Topic(
            "vehicle_attitude_groundtruth",
            (_t("timestamp"), _t("timestamp_sample"), ("float[4]", "q")),
        ),
        Topic(
            "vehicle_local_position_groundtruth",
            (_t("timestamp"), _t("timestamp_sample"))
            + _fl("x", "y", "z", "vx", "vy", "vz", "heading"),
        ),
        Topic(
            "vehicle_global_position_groundtruth",
            (_t("timestamp"), _t("timestamp_sample"), ("double", "lat"), ("double", "lon"))
            + _fl("alt"),
        ),
    )
}

#: Topic -> the MAVLink message whose send times (in the simulator's ``.tlog``) it is logged at.
TOPIC_TIMES: dict[str, str] = {
    "vehicle_status": "HEARTBEAT",
    "vehicle_attitude": "ATTITUDE",
    "vehicle_angular_velocity": "ATTITUDE",
    "vehicle_local_position": "LOCAL_POSITION_NED",
    "vehicle_global_position": "GLOBAL_POSITION_INT",
    "airspeed_validated": "VFR_HUD",
    "wind": "WIND",
    "vehicle_air_data": "SCALED_PRESSURE",
    "vehicle_gps_position": "GPS_RAW_INT",
    "vehicle_attitude_groundtruth": "ATTITUDE",
    "vehicle_local_position_groundtruth": "ATTITUDE",
    "vehicle_global_position_groundtruth": "ATTITUDE",
}

#: vehicle_status.nav_state and .vehicle_type values (PX4's VehicleStatus.msg).
NAV_STATE_AUTO_MISSION = 3
VEHICLE_TYPE_FIXED_WING = 2
MAV_TYPE_FIXED_WING = mavlink.MAV_TYPE_FIXED_WING
GPS_FIX_3D = mavlink.GPS_FIX_TYPE_3D_FIX


def _fill(topic: Topic, n: int, values: dict[str, object]) -> np.ndarray:
    arr = np.zeros(n, dtype=topic.dtype)
    for k, v in values.items():
        arr[k] = v
    return arr


def _cdegc(temperature_k: np.ndarray) -> np.ndarray:
    """Temperature in whole centidegrees Celsius, rounded as the simulator's SCALED_PRESSURE."""
    return np.clip(np.rint((np.asarray(temperature_k) - 273.15) * 100.0), -32768, 32767)


def _topic_values(name: str, tr: Truth, boot_us: np.ndarray, c: SimConfig) -> dict[str, object]:
    """Field values of one topic at the truth's samples (PX4's units and senses)."""
    both = {"timestamp": boot_us, "timestamp_sample": boot_us}
    v = tr.v_ground_ned
    if name == "vehicle_status":
        return {
            "timestamp": boot_us,
            "nav_state": NAV_STATE_AUTO_MISSION,
            "arming_state": ARMING_STATE_ARMED,
            "vehicle_type": VEHICLE_TYPE_FIXED_WING,
            "system_type": MAV_TYPE_FIXED_WING,
            "system_id": c.sysid,
            "component_id": c.compid,
        }
    if name in ("vehicle_attitude", "vehicle_attitude_groundtruth"):
        return {**both, "q": tr.q_wxyz}
    if name == "vehicle_angular_velocity":
        return {**both, "xyz": tr.omega_body}
    if name in ("vehicle_local_position", "vehicle_local_position_groundtruth"):
        p = tr.position_ned
        out = {**both, "x": p[:, 0], "y": p[:, 1], "z": p[:, 2]}
        out.update({"vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2], "heading": tr.yaw})
        if name == "vehicle_local_position":
            out.update(
                ref_timestamp=boot_us[0] if len(boot_us) else 0,
                ref_lat=c.home_lat_deg,
                ref_lon=c.home_lon_deg,
                ref_alt=c.home_alt_amsl_m,
                eph=0.5,
                epv=0.8,
                **dict.fromkeys(
                    ("xy_valid", "z_valid", "v_xy_valid", "v_z_valid", "xy_global", "z_global"),
                    1,
                ),
            )
        return out
    if name in ("vehicle_global_position", "vehicle_global_position_groundtruth"):
        out = {**both, "lat": tr.lat_deg, "lon": tr.lon_deg, "alt": tr.alt_amsl_m}
        if name == "vehicle_global_position":
            out.update(eph=0.5, epv=0.8)
        return out
    if name == "airspeed_validated":
        cas = frames.cas_from_tas(tr.airspeed, tr.pressure_pa, tr.temperature_k)
        return {
            "timestamp": boot_us,
            "indicated_airspeed_m_s": cas,
            "calibrated_airspeed_m_s": cas,
            "true_airspeed_m_s": tr.airspeed,
            "calibrated_ground_minus_wind_m_s": cas,
            "true_ground_minus_wind_m_s": tr.airspeed,
            "airspeed_sensor_measurement_valid": 1,
            "selected_airspeed_index": 1,
        }
    if name == "wind":
        w = tr.wind_ned
        return {
            **both,
            "windspeed_north": w[:, 0],
            "windspeed_east": w[:, 1],
            "variance_north": 0.01,
            "variance_east": 0.01,
        }
    if name == "vehicle_air_data":
        return {
            **both,
            "baro_device_id": 1,
            "baro_alt_meter": tr.alt_amsl_m,
            # 0.01 degC resolution, as the usual baros (MS5611, DPS310) measure it and as the
            # simulator's SCALED_PRESSURE sends it (the same int16 cdegC value).
            "baro_temp_celcius": _cdegc(tr.temperature_k) / 100.0,
            "baro_pressure_pa": tr.pressure_pa,
            "rho": frames.density(tr.pressure_pa, tr.temperature_k),
        }
    if name == "vehicle_gps_position":
        return {
            "timestamp": boot_us,
            "time_utc_usec": c.start_unix_us + boot_us,
            "lat": np.rint(tr.lat_deg * 1e7),
            "lon": np.rint(tr.lon_deg * 1e7),
            "alt": np.rint(tr.alt_amsl_m * 1e3),
            "eph": 1.21,
            "epv": 2.0,
            "vel_m_s": np.hypot(v[:, 0], v[:, 1]),
            "vel_n_m_s": v[:, 0],
            "vel_e_m_s": v[:, 1],
            "vel_d_m_s": v[:, 2],
            "cog_rad": tr.course,
            "fix_type": GPS_FIX_3D,
            "satellites_used": 12,
            "vel_ned_valid": 1,
        }
    raise KeyError(name)


def write_ulog(
    path: str | Path,
    duration_s: float | None = None,
    config: SimConfig | Sequence[SimConfig] | None = None,
    seed: int | None = None,
    without: Collection[str] = (),
) -> SimResult:
    """Simulate one vehicle and write its flight as a PX4 ``.ulg`` (see the module docstring).

    Parameters as :func:`mavframes.sim.write_tlog` (``extra_streams`` has no meaning here: PX4
    logs its topics, not MAVLink streams). ``without`` names topics of :data:`TOPICS` to leave
    out (as a log without GPS or global position has them). A ULog holds one vehicle: several
    configs raise ``ValueError``. ``SimResult.counts[sysid]`` counts the records per topic and
    ``SimResult.truth[sysid]`` is the truth at the vehicle_attitude times.
    """
    started = time.perf_counter()
    configs = _configs(config, duration_s, seed)
    if len(configs) != 1:
        raise ValueError(f"a ULog holds one vehicle, got {len(configs)} configs")
    c = configs[0]
    pilot = Autopilot(c, extra_streams=False)  # its rates and send schedule, nothing sent
    flight: Flight = pilot.flight
    dur_ms = int(round(c.duration_s * 1000.0))
    unknown = set(without) - set(TOPICS)
    if unknown:
        raise ValueError(f"unknown topics {sorted(unknown)}; the topics are {list(TOPICS)}")

    def times_ms(msg: str) -> np.ndarray:
        return due_times_ms(pilot.rates.get(msg, 0.0), pilot.anchors[msg], 0, dur_ms)

    records = []
    for name, topic in TOPICS.items():
        if name in without:
            continue
        t_ms = times_ms(TOPIC_TIMES[name])
        tr = flight.truth(t_ms / 1000.0)
        boot_us = (c.boot_offset_ms + t_ms) * 1000
        records.append((topic, _fill(topic, len(t_ms), _topic_values(name, tr, boot_us, c))))
    truth_att = flight.truth(times_ms("ATTITUDE") / 1000.0)
    first_us = c.boot_offset_ms * 1000
    strings = [
        (LEVEL_INFO, first_us, "[commander] Armed by external command"),
        (LEVEL_NOTICE, first_us, "[navigator] Executing mission"),
        (
            LEVEL_INFO,
            first_us + 1,
            f"[simulator] wind {c.wind_speed_mps:g} m/s from {c.wind_from_deg:g} deg",
        ),
    ]
    path = Path(path)
    with open(path, "wb") as out:
        w = UlogWriter(out, first_us)
        w.info("sys_name", "char", "mavframes simulator")
        w.info("ver_hw", "char", "SITL")
        w.info("ver_sw", "char", "mavframes")
        w.info("time_ref_utc", "int32_t", 0)
        w.parameter("MAV_SYS_ID", int(c.sysid))
        w.parameter("MAV_COMP_ID", int(c.compid))
        w.parameter("MAV_TYPE", MAV_TYPE_FIXED_WING)
        w.parameter("FW_AIRSPD_TRIM", float(c.airspeed_mps))
        counts = w.write_data(records, strings)
    return SimResult(
        path=path,
        frames=sum(counts.values()) + len(strings),
        bytes=path.stat().st_size,
        counts={c.sysid: counts},
        flights={c.sysid: flight},
        truth={c.sysid: truth_att},
        elapsed_s=time.perf_counter() - started,
    )
