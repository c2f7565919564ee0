"""Simulated flights written as ArduPilot DataFlash onboard logs (``.bin``).

The same flight as :func:`mavframes.sim.write_tlog` writes (same :class:`SimConfig`, same truth),
logged the way ArduPlane logs it: the FMT / UNIT / MULT / FMTU records first, then PARM, MSG,
MODE and ARM, then the records of the flight, in time order. Every record's ``TimeUS`` is the
boot clock, ``1000 (boot_offset_ms + t_ms)``; GPS carries the GPS week and time of week of the
sim's wall clock (``start_unix_s`` + boot time, GPS = UTC + 18 s).

Record layouts (format characters, field names, FMTU units and multipliers) are ArduPlane 4.7's
(``libraries/AP_Logger/LogStructure.h``, ``libraries/AP_NavEKF3/LogStructure.h``), with one
deviation: XKF2's wind VWN/VWE are written as float32 (``f``) rather than int16 centimetres per
second (``c``), so that the wind reaches a reader at float32 precision, as it does in a tlog's
WIND. The reader follows the FMT records, so either layout reads the same.

What each record holds (SI from :class:`~mavframes.sim.flight.Truth`):

* ATT Roll/Pitch/Yaw [deg, yaw 0..360]; IMU GyrX/Y/Z the body rates [rad/s], AccX/Y/Z the
  specific force [m/s^2] (instance 0 exact, instance 1 with small seeded noise);
* XKF1 (two EKF cores, ``C`` = 0, 1) VN/VE/VD [m/s] and PN/PE/PD [m] from home; XKF2 VWN/VWE the
  wind (NED, toward); XKQ the quaternion (w, x, y, z, body to NED); XKF4 ``PI`` the primary core.
  The primary core holds the truth, the other one an offset (:data:`SECONDARY_CORE_ERROR`), so a
  reader that takes the wrong core is seen to;
* POS Lat/Lng [1e-7 deg], Alt AMSL, RelHomeAlt [m]; GPS Status 3 (3D fix), Spd, GCrs, VZ (down);
* ARSP Airspeed (EAS, as ArduPilot's), DiffPress ``0.5 rho0 EAS^2`` [Pa], Temp 0 (no sensor);
  CTUN As the same EAS; AOA AOA/SSA [deg]; BARO Press (ISA) [Pa], Temp [cdegC];
* SIM (the true attitude, position) and SIM2 (position and velocity from home, As the body-x air
  velocity), and the SIM_WIND_SPD / SIM_WIND_DIR parameters of the wind (with SIM_WIND_T = 1, no
  altitude profile) when the flight's wind is steady and horizontal.

Rates: :data:`ARDUPLANE_RATES_HZ` (ArduPlane's defaults at a 50 Hz loop); each record type is
due at the times its MAVLink twin (:data:`TWIN`) would be at that rate, so with
:func:`tlog_rates` the records fall at exactly the times of the tlog's messages.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mavframes import frames
from mavframes.frames.atmosphere import G0, RHO0_KGPM3
from mavframes.sim.autopilot import _ORDER, due_times_ms
from mavframes.sim.config import SimConfig
from mavframes.sim.flight import Flight, Truth
from mavframes.sim.messages import effective_rates

HEADER = b"\xa3\x95"
FMT_TYPE, FMT_LENGTH = 128, 89
GPS_EPOCH_UNIX_S = 315_964_800
GPS_LEAP_S = 18
PLANE_MODE_AUTO = 10
#: The secondary EKF core's error: ground velocity and wind [m/s] offsets, north component.
SECONDARY_CORE_ERROR = {"velocity_n_mps": 0.7, "wind_n_mps": 1.5}

#: name -> (type id, format, columns, FMTU unit ids, FMTU multiplier ids): ArduPlane 4.7's.
LAYOUTS: dict[str, tuple[int, str, str, str, str]] = {
    "FMTU": (116, "QBNN", "TimeUS,FmtType,UnitIds,MultIds", "s---", "F---"),
    "UNIT": (117, "QbZ", "TimeUS,Id,Label", "s--", "F--"),
    "MULT": (118, "Qbd", "TimeUS,Id,Mult", "s--", "F--"),
    "PARM": (32, "QNff", "TimeUS,Name,Value,Default", "s---", "F---"),
    "MSG": (59, "QZ", "TimeUS,Message", "s-", "F-"),
    "MODE": (120, "QMBB", "TimeUS,Mode,ModeNum,Rsn", "s---", "F---"),
    "ARM": (186, "QBIBB", "TimeUS,ArmState,ArmChecks,Forced,Method", "s----", "F----"),
    "ATT": (72, "QffffffB", "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,AEKF", "sddddhh-",
            "F000000-"),
    "XKQ": (52, "QBffff", "TimeUS,C,Q1,Q2,Q3,Q4", "s#????", "F-????"),
    "XKF1": (44, "QBccCfffffffccce", "TimeUS,C,Roll,Pitch,Yaw,VN,VE,VD,dPD,PN,PE,PD,GX,GY,GZ,OH",
             "s#ddhnnnnmmmkkkm", "F-BBB0000000BBBB"),
    "XKF2": (45, "QBcccffhhhhhhfff", "TimeUS,C,AX,AY,AZ,VWN,VWE,MN,ME,MD,MX,MY,MZ,IDX,IDY,IS",
             "s#---nnGGGGGGoor", "F---B00CCCCCC000"),
    "XKF4": (47, "QBcccccfffHBIHb", "TimeUS,C,SV,SP,SH,SM,SVT,errRP,OFN,OFE,FS,TS,SS,GPS,PI",
             "s#------mm-----", "F-------??-----"),
    "POS": (74, "QLLfff", "TimeUS,Lat,Lng,Alt,RelHomeAlt,RelOriginAlt", "sDUmmm", "FGG000"),
    "GPS": (94, "QBBIHBcLLeffffB",
            "TimeUS,I,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,Yaw,U",
            "s#-s-S-DUmnhnh-", "F--C-0BGGB000--"),
    "ARSP": (112, "QBffcffBBffB", "TimeUS,I,Airspeed,DiffPress,Temp,RawPress,Offset,U,H,Hp,TR,Pri",
             "s#nPOPP-----", "F-00B00-----"),
    "AOA": (71, "Qff", "TimeUS,AOA,SSA", "sdd", "F00"),
    "BARO": (64, "QBfffcfIffBf", "TimeUS,I,Alt,AltAMSL,Press,Temp,CRt,SMS,Offset,GndTemp,H,CPress",
             "s#mmPOnsmO-P", "F-000B0C?0-0"),
    "CTUN": (1, "QccccffffBffi", "TimeUS,NavRoll,Roll,NavPitch,Pitch,ThO,RdO,ThD,As,AsT,SAs,E2T,GU",
             "sdddd---n-n-n", "FBBBB---000-B"),
    "IMU": (163, "QBffffffIIfBBHH", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz",
            "s#EEEooo--O--zz", "F-000000-----00"),
    "SIM": (77, "QccCfLLffff", "TimeUS,Roll,Pitch,Yaw,Alt,Lat,Lng,Q1,Q2,Q3,Q4", "sddhmDU----",
            "FBBB0GG0000"),
    "SIM2": (252, "QdddfffffI", "TimeUS,PN,PE,PD,VN,VE,VD,As,ASpdU,UFC", "s?????????",
             "F?????????"),
}  # fmt: skip

#: UNIT and MULT tables as ArduPilot writes them (the ids the layouts use).
UNITS = {"-": "", "?": "UNKNOWN", "#": "instance", "d": "deg", "h": "degheading",
         "D": "deglatitude", "U": "deglongitude", "m": "m", "n": "m/s", "o": "m/s/s",
         "E": "rad/s", "k": "deg/s", "r": "rad", "P": "Pa", "O": "degC", "s": "s",
         "S": "satellites", "G": "Gauss", "z": "Hz"}  # fmt: skip
MULTS = {"-": 0.0, "?": 1.0, "0": 1.0, "B": 0.01, "C": 0.001, "F": 1e-6, "G": 1e-7}

#: Records per second at ArduPlane's defaults (a 50 Hz loop; two EKF cores, two IMUs and
#: barometers: the per-instance rate is given, instances multiply it).
ARDUPLANE_RATES_HZ: dict[str, float] = {
    "ATT": 25.0, "XKQ": 25.0, "XKF1": 25.0, "XKF2": 25.0, "XKF4": 25.0, "POS": 25.0,
    "CTUN": 25.0, "SIM": 25.0, "SIM2": 50.0, "IMU": 50.0, "BARO": 10.0, "ARSP": 10.0,
    "AOA": 10.0, "GPS": 5.0,
}  # fmt: skip
#: The MAVLink message each record type is scheduled like (its anchor and, in
#: :func:`tlog_rates`, its rate).
TWIN: dict[str, str] = {
    "ATT": "ATTITUDE", "XKQ": "ATTITUDE_QUATERNION", "XKF1": "LOCAL_POSITION_NED",
    "XKF2": "WIND", "XKF4": "LOCAL_POSITION_NED", "POS": "GLOBAL_POSITION_INT",
    "CTUN": "VFR_HUD", "SIM": "ATTITUDE", "SIM2": "LOCAL_POSITION_NED", "IMU": "ATTITUDE",
    "BARO": "SCALED_PRESSURE", "ARSP": "VFR_HUD", "AOA": "AOA_SSA", "GPS": "GPS_RAW_INT",
}  # fmt: skip
_INSTANCES = {"XKQ": 2, "XKF1": 2, "XKF2": 2, "XKF4": 2, "IMU": 2, "BARO": 2}
_CHUNK_MS = 60_000
#: ArduPilot's char format codes -> NumPy dtypes (as in the reader).
_DTYPES = {"b": "i1", "B": "u1", "M": "u1", "h": "<i2", "H": "<u2", "i": "<i4", "I": "<u4",
           "f": "<f4", "d": "<f8", "n": "S4", "N": "S16", "Z": "S64", "c": "<i2", "C": "<u2",
           "e": "<i4", "E": "<u4", "L": "<i4", "q": "<i8", "Q": "<u8"}  # fmt: skip
_SCALE = {"c": 100.0, "C": 100.0, "e": 100.0, "E": 100.0, "L": 1e7}


def tlog_rates(config: SimConfig | None = None, extra_streams: bool = False) -> dict[str, float]:
    """Rates [Hz] that put every record at the times :func:`~mavframes.sim.write_tlog` sends
    its twin message (IMU, SIM and SIM2 follow ATTITUDE and LOCAL_POSITION_NED)."""
    rates = effective_rates(config.rates_hz if config else None, extra_streams)
    return {name: rates.get(twin, 0.0) for name, twin in TWIN.items()}


def _dtype(name: str) -> np.dtype:
    _, fmt, cols, _, _ = LAYOUTS[name]
    fields = [("h1", "u1"), ("h2", "u1"), ("type", "u1")]
    fields += [(c, _DTYPES[f]) for c, f in zip(cols.split(","), fmt, strict=True)]
    return np.dtype(fields)


def _records(name: str, n: int) -> np.ndarray:
    rec = np.zeros(n, _dtype(name))
    rec["h1"], rec["h2"], rec["type"] = HEADER[0], HEADER[1], LAYOUTS[name][0]
    return rec


def _put(rec: np.ndarray, name: str, field: str, values) -> None:
    """Store physical ``values`` in a field, scaled and rounded as its format character says."""
    _, fmt, cols, _, _ = LAYOUTS[name]
    ch = fmt[cols.split(",").index(field)]
    v = np.asarray(values)
    if ch in _SCALE:
        v = np.rint(np.asarray(v, dtype=np.float64) * _SCALE[ch])
        info = np.iinfo(np.dtype(_DTYPES[ch]))
        v = np.clip(v, info.min, info.max)
    rec[field] = v


def _meta_records(t_us: int, params: Mapping[str, float], message: str) -> list[bytes]:
    """FMT, UNIT, MULT, FMTU, PARM, MSG records (in this order), all at ``t_us``."""
    out = []
    fmt = _records_fmt()
    out.append(fmt(FMT_TYPE, FMT_LENGTH, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns"))
    for name, (tid, f, cols, _, _) in LAYOUTS.items():
        out.append(fmt(tid, _dtype(name).itemsize, name, f, cols))
    for k, (table, field) in enumerate(((UNITS, "Label"), (MULTS, "Mult"))):
        name = ("UNIT", "MULT")[k]
        rec = _records(name, len(table))
        rec["TimeUS"] = t_us
        rec["Id"] = [ord(c) for c in table]
        rec[field] = list(table.values())
        out.append(rec.tobytes())
    rec = _records("FMTU", len(LAYOUTS))
    rec["TimeUS"] = t_us
    rec["FmtType"] = [v[0] for v in LAYOUTS.values()]
    rec["UnitIds"] = [v[3].encode() for v in LAYOUTS.values()]
    rec["MultIds"] = [v[4].encode() for v in LAYOUTS.values()]
    out.append(rec.tobytes())
    rec = _records("PARM", len(params))
    rec["TimeUS"] = t_us
    rec["Name"] = [k.encode() for k in params]
    rec["Value"] = list(params.values())
    rec["Default"] = list(params.values())
    out.append(rec.tobytes())
    rec = _records("MSG", 1)
    rec["TimeUS"], rec["Message"] = t_us, message.encode()
    out.append(rec.tobytes())
    return out


def _records_fmt() -> Callable[..., bytes]:
    dt = np.dtype([("h1", "u1"), ("h2", "u1"), ("type", "u1"), ("Type", "u1"), ("Length", "u1"),
                   ("Name", "S4"), ("Format", "S16"), ("Columns", "S64")])  # fmt: skip

    def one(tid: int, length: int, name: str, fmt: str, cols: str) -> bytes:
        """One FMT record; ``length`` is the whole record's, header included."""
        rec = np.zeros(1, dt)
        rec["h1"], rec["h2"], rec["type"] = HEADER[0], HEADER[1], FMT_TYPE
        rec["Type"], rec["Length"] = tid, length
        rec["Name"], rec["Format"], rec["Columns"] = name.encode(), fmt.encode(), cols.encode()
        return rec.tobytes()

    return one


@dataclass
class BinResult:
    """What :func:`write_bin` wrote: path, records per type, bytes, the flight and its truth at
    the ATT times, and the primary EKF core schedule used."""

    path: Path
    counts: dict[str, int]
    bytes: int
    flight: Flight
    truth: Truth
    elapsed_s: float


class _Writer:
    def __init__(self, config: SimConfig, rates: Mapping[str, float], primary_switch_s, seed):
        self.c = config
        self.flight = Flight(config)
        self.rates = dict(rates)
        self.rng = np.random.default_rng(seed)
        self.primary_switch_ms = None if primary_switch_s is None else round(primary_switch_s * 1e3)
        self.counts: dict[str, int] = {}

    def boot_us(self, t_ms: NDArray[np.int64]) -> NDArray[np.int64]:
        return (self.c.boot_offset_ms + t_ms) * 1000

    def primary(self, t_ms: NDArray[np.int64]) -> NDArray[np.int64]:
        if self.primary_switch_ms is None:
            return np.zeros(len(t_ms), np.int64)
        return (t_ms >= self.primary_switch_ms).astype(np.int64)

    def chunk(self, t0: int, t1: int) -> tuple[NDArray[np.int64], NDArray[np.int64], list]:
        """Records due in flight time [t0, t1): times [us], send order keys, record arrays."""
        times, keys, recs = [], [], []
        for k, (name, hz) in enumerate(self.rates.items()):
            t_ms = due_times_ms(hz, _ORDER[TWIN[name]], t0, t1)
            if not t_ms.size:
                continue
            tr = self.flight.truth(t_ms / 1000.0)
            for rec in getattr(self, f"_{name.lower()}")(tr, t_ms):
                times.append(rec["TimeUS"].astype(np.int64))
                keys.append(np.full(len(rec), k))
                recs.append(rec)
                self.counts[name] = self.counts.get(name, 0) + len(rec)
        return times, keys, recs

    # -- one method per record type: returns one record array per instance -----------------
    def _att(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("ATT", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        for f, v in (("Roll", tr.roll), ("Pitch", tr.pitch)):
            _put(r, "ATT", f, np.rad2deg(v))
            _put(r, "ATT", "Des" + f, np.rad2deg(v))
        yaw = np.mod(np.rad2deg(tr.yaw), 360.0)
        _put(r, "ATT", "Yaw", yaw)
        _put(r, "ATT", "DesYaw", yaw)
        r["AEKF"] = 3
        return [r]

    def _cores(self, name: str, tr: Truth, t_ms) -> list[tuple[int, np.ndarray, NDArray]]:
        """Per EKF core: index, records with TimeUS and C set, and whether it is primary."""
        primary = self.primary(t_ms)
        out = []
        for core in range(_INSTANCES[name]):
            r = _records(name, len(tr))
            r["TimeUS"] = self.boot_us(t_ms)
            r["C"] = core
            out.append((core, r, primary == core))
        return out

    def _xkq(self, tr: Truth, t_ms) -> list[np.ndarray]:
        out = []
        for _core, r, _ in self._cores("XKQ", tr, t_ms):
            for k, f in enumerate(("Q1", "Q2", "Q3", "Q4")):
                _put(r, "XKQ", f, tr.q_wxyz[:, k])
            out.append(r)
        return out

    def _xkf1(self, tr: Truth, t_ms) -> list[np.ndarray]:
        out = []
        for _core, r, is_primary in self._cores("XKF1", tr, t_ms):
            err = np.where(is_primary, 0.0, SECONDARY_CORE_ERROR["velocity_n_mps"])
            v = tr.v_ground_ned
            for f, val in (("VN", v[:, 0] + err), ("VE", v[:, 1]), ("VD", v[:, 2]),
                           ("dPD", v[:, 2])):  # fmt: skip
                _put(r, "XKF1", f, val)
            for k, f in enumerate(("PN", "PE", "PD")):
                _put(r, "XKF1", f, tr.position_ned[:, k])
            _put(r, "XKF1", "Roll", np.rad2deg(tr.roll))
            _put(r, "XKF1", "Pitch", np.rad2deg(tr.pitch))
            _put(r, "XKF1", "Yaw", np.mod(np.rad2deg(tr.yaw), 360.0))
            out.append(r)
        return out

    def _xkf2(self, tr: Truth, t_ms) -> list[np.ndarray]:
        out = []
        for _core, r, is_primary in self._cores("XKF2", tr, t_ms):
            err = np.where(is_primary, 0.0, SECONDARY_CORE_ERROR["wind_n_mps"])
            _put(r, "XKF2", "VWN", tr.wind_ned[:, 0] + err)
            _put(r, "XKF2", "VWE", tr.wind_ned[:, 1])
            out.append(r)
        return out

    def _xkf4(self, tr: Truth, t_ms) -> list[np.ndarray]:
        out = []
        for _core, r, _ in self._cores("XKF4", tr, t_ms):
            r["PI"] = self.primary(t_ms)
            r["SS"] = 0x3FF  # attitude, velocities and positions all good
            out.append(r)
        return out

    def _pos(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("POS", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        _put(r, "POS", "Lat", tr.lat_deg)
        _put(r, "POS", "Lng", tr.lon_deg)
        _put(r, "POS", "Alt", tr.alt_amsl_m)
        _put(r, "POS", "RelHomeAlt", tr.alt_amsl_m - self.c.home_alt_amsl_m)
        _put(r, "POS", "RelOriginAlt", tr.alt_amsl_m - self.c.home_alt_amsl_m)
        return [r]

    def _gps(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("GPS", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        gps_ms = (self.c.start_unix_us + self.boot_us(t_ms)) // 1000 + (
            GPS_LEAP_S - GPS_EPOCH_UNIX_S
        ) * 1000
        week_ms = 7 * 86_400_000
        r["GWk"], r["GMS"] = gps_ms // week_ms, gps_ms % week_ms
        r["Status"], r["NSats"] = 3, 12
        _put(r, "GPS", "HDop", 1.21)
        _put(r, "GPS", "Lat", tr.lat_deg)
        _put(r, "GPS", "Lng", tr.lon_deg)
        _put(r, "GPS", "Alt", tr.alt_amsl_m)
        v = tr.v_ground_ned
        _put(r, "GPS", "Spd", np.hypot(v[:, 0], v[:, 1]))
        _put(r, "GPS", "GCrs", np.mod(np.rad2deg(np.arctan2(v[:, 1], v[:, 0])), 360.0))
        _put(r, "GPS", "VZ", v[:, 2])
        return [r]

    def _arsp(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("ARSP", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        q_pa = 0.5 * RHO0_KGPM3 * tr.eas**2
        _put(r, "ARSP", "Airspeed", tr.eas)
        _put(r, "ARSP", "DiffPress", q_pa)
        _put(r, "ARSP", "RawPress", q_pa)
        r["U"], r["H"], r["Pri"] = 1, 1, 1
        return [r]

    def _ctun(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("CTUN", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        for f, v in (("Roll", tr.roll), ("Pitch", tr.pitch)):
            _put(r, "CTUN", f, np.rad2deg(v))
            _put(r, "CTUN", "Nav" + f, np.rad2deg(v))
        _put(r, "CTUN", "As", tr.eas)
        _put(r, "CTUN", "SAs", tr.eas)
        return [r]

    def _aoa(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("AOA", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        _put(r, "AOA", "AOA", np.rad2deg(tr.alpha))
        _put(r, "AOA", "SSA", np.rad2deg(tr.beta))
        return [r]

    def _baro(self, tr: Truth, t_ms) -> list[np.ndarray]:
        out = []
        for inst, offset_pa in ((0, 0.0), (1, 1.2)):
            r = _records("BARO", len(tr))
            r["TimeUS"] = self.boot_us(t_ms)
            r["I"], r["H"] = inst, 1
            _put(r, "BARO", "Alt", tr.alt_amsl_m - self.c.home_alt_amsl_m)
            _put(r, "BARO", "AltAMSL", tr.alt_amsl_m)
            _put(r, "BARO", "Press", tr.pressure_pa + offset_pa)
            _put(r, "BARO", "CPress", tr.pressure_pa + offset_pa)
            # cdegC rounded as the tlog's SCALED_PRESSURE.temperature is
            _put(r, "BARO", "Temp", np.rint((tr.temperature_k - 273.15) * 100.0) / 100.0)
            _put(r, "BARO", "CRt", -tr.v_ground_ned[:, 2])
            out.append(r)
        return out

    def _imu(self, tr: Truth, t_ms) -> list[np.ndarray]:
        g_ned = np.array([0.0, 0.0, G0])
        f_body = frames.ned_to_body(tr.R_body_from_ned, tr.accel_ned - g_ned)
        out = []
        for inst, noise in ((0, 0.0), (1, 1.0)):
            r = _records("IMU", len(tr))
            r["TimeUS"] = self.boot_us(t_ms)
            r["I"], r["EG"], r["EA"], r["GH"], r["AH"] = inst, 0, 0, 1, 1
            gyro = tr.omega_body + self.rng.normal(0.0, 2e-3 * noise, (len(tr), 3))
            acc = f_body + self.rng.normal(0.0, 0.05 * noise, (len(tr), 3))
            for k, ax in enumerate("XYZ"):
                _put(r, "IMU", f"Gyr{ax}", gyro[:, k])
                _put(r, "IMU", f"Acc{ax}", acc[:, k])
            _put(r, "IMU", "T", 35.0)
            r["GHz"], r["AHz"] = 400, 400
            out.append(r)
        return out

    def _sim(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("SIM", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        _put(r, "SIM", "Roll", np.rad2deg(tr.roll))
        _put(r, "SIM", "Pitch", np.rad2deg(tr.pitch))
        _put(r, "SIM", "Yaw", np.mod(np.rad2deg(tr.yaw), 360.0))
        _put(r, "SIM", "Alt", tr.alt_amsl_m)
        _put(r, "SIM", "Lat", tr.lat_deg)
        _put(r, "SIM", "Lng", tr.lon_deg)
        for k, f in enumerate(("Q1", "Q2", "Q3", "Q4")):
            _put(r, "SIM", f, tr.q_wxyz[:, k])
        return [r]

    def _sim2(self, tr: Truth, t_ms) -> list[np.ndarray]:
        r = _records("SIM2", len(tr))
        r["TimeUS"] = self.boot_us(t_ms)
        for k, ax in enumerate("NED"):
            _put(r, "SIM2", f"P{ax}", tr.position_ned[:, k])
            _put(r, "SIM2", f"V{ax}", tr.v_ground_ned[:, k])
        _put(r, "SIM2", "As", tr.v_air_body[:, 0])
        _put(r, "SIM2", "ASpdU", 1.0)
        return [r]


def sim_params(config: SimConfig) -> dict[str, float]:
    """The parameters a written log carries (those a reader honours, and the sim's wind)."""
    params = {
        "SYSID_THISMAV": float(config.sysid),
        "AHRS_EKF_TYPE": 3.0,
        "EK3_ENABLE": 1.0,
        "EK3_PRIMARY": 0.0,
        "EK3_IMU_MASK": 3.0,
        "ARSPD_TYPE": 100.0,  # SITL
        "ARSPD_USE": 1.0,
    }
    steady = (
        config.wind_veer_deg_per_min == 0.0
        and config.wind_down_mps == 0.0
        and config.wind_swing_mps == 0.0
        and config.turbulence_mps == 0.0
    )
    if steady:  # SITL's SIM_WIND_* can state only a steady wind
        params.update(
            SIM_WIND_SPD=config.wind_speed_mps,
            SIM_WIND_DIR=config.wind_from_deg,
            SIM_WIND_T=1.0,  # no altitude profile
            SIM_WIND_TURB=0.0,
        )
    return params


def write_bin(
    path: str | Path,
    config: SimConfig | None = None,
    duration_s: float | None = None,
    rates_hz: Mapping[str, float] | None = None,
    primary_switch_s: float | None = None,
    progress: Callable[[float, float], None] | None = None,
) -> BinResult:
    """Simulate one vehicle and write its onboard log as a DataFlash ``.bin``.

    Parameters
    ----------
    path
        File to (over)write.
    config
        The flight (default :class:`SimConfig`); ``duration_s`` overrides its length [s].
    rates_hz
        Record name -> rate [Hz] replacing :data:`ARDUPLANE_RATES_HZ` entries (0 switches a
        record off); :func:`tlog_rates` gives the rates of the tlog's messages.
    primary_switch_s
        Flight time [s] at which the primary EKF core changes from 0 to 1 (XKF4 ``PI``); by
        default core 0 stays primary.
    progress
        Called as ``progress(done_s, total_s)`` after each minute of flight is written.
    """
    started = time.perf_counter()
    config = config or SimConfig()
    if duration_s is not None:
        from dataclasses import replace

        config = replace(config, duration_s=float(duration_s))
    rates = dict(ARDUPLANE_RATES_HZ)
    for name, hz in (rates_hz or {}).items():
        if name not in rates:
            raise ValueError(f"unknown record {name!r} in rates_hz; known: {sorted(rates)}")
        if not (math.isfinite(hz) and hz >= 0):
            raise ValueError(f"rate of {name} must be a finite number >= 0 Hz, got {hz}")
        rates[name] = float(hz)
    w = _Writer(config, rates, primary_switch_s, config.seed)
    path = Path(path)
    t_start_us = config.boot_offset_ms * 1000
    end_ms = int(round(config.duration_s * 1000.0))
    n_bytes = 0
    with open(path, "wb") as out:
        head = _meta_records(t_start_us, sim_params(config), "ArduPlane V4.7.0 (mavframes sim)")
        for name, value in (("MODE", PLANE_MODE_AUTO), ("ARM", 1)):
            r = _records(name, 1)
            r["TimeUS"] = t_start_us
            if name == "MODE":
                r["Mode"], r["ModeNum"], r["Rsn"] = value, value, 1
            else:
                r["ArmState"], r["ArmChecks"], r["Method"] = value, 1, 1
            head.append(r.tobytes())
        blob = b"".join(head)
        out.write(blob)
        n_bytes += len(blob)
        for g0 in range(0, end_ms, _CHUNK_MS):
            g1 = min(g0 + _CHUNK_MS, end_ms)
            times, keys, recs = w.chunk(g0, g1)
            if not recs:
                continue
            blob = _interleave(times, keys, recs)
            out.write(blob)
            n_bytes += len(blob)
            if progress is not None:
                progress(g1 / 1000.0, end_ms / 1000.0)
    att_hz = rates.get("ATT", 0.0)
    t_att = due_times_ms(att_hz, _ORDER["ATTITUDE"], 0, end_ms) if att_hz else np.zeros(0)
    return BinResult(
        path=path,
        counts={"FMT": len(LAYOUTS) + 1, **w.counts},
        bytes=n_bytes,
        flight=w.flight,
        truth=w.flight.truth(np.asarray(t_att) / 1000.0),
        elapsed_s=time.perf_counter() - started,
    )


def _interleave(times: list, keys: list, recs: list[np.ndarray]) -> bytes:
    """All records of one chunk as bytes, in time order (then in the rates' order), vectorised."""
    lengths = np.concatenate([np.full(len(r), r.dtype.itemsize) for r in recs])
    t = np.concatenate(times)
    k = np.concatenate(keys)
    order = np.lexsort((k, t))
    start = np.zeros(len(t), np.int64)
    start[order] = np.concatenate([[0], np.cumsum(lengths[order])[:-1]])
    out = np.zeros(int(lengths.sum()), np.uint8)
    first = 0
    for r in recs:
        n, size = len(r), r.dtype.itemsize
        s = start[first : first + n]
        out[s[:, None] + np.arange(size)] = r.view(np.uint8).reshape(n, size)
        first += n
    return out.tobytes()
