"""What ArduPlane logs in a DataFlash ``.bin``, as SI columns in MAVLink's vocabulary.

:func:`messages_from_dataflash` turns a :class:`~mavframes.ingest.logs.dataflash.DataFlashLog` into
the same ``dict[str, Columns]`` a telemetry log gives (each value has exactly the keys
:func:`mavframes.ingest.inputs.to_si` produces for that message), so alignment and everything
downstream run unchanged. Every record type has a ``TimeUS`` boot clock, so every message has
``t_boot_s``; ``t_unix_s`` is ``t_boot_s`` plus the GPS clock offset
(:meth:`~mavframes.ingest.logs.dataflash.DataFlashLog.unix_offset_s`), NaN in a log without a GPS
time (then alignment runs on the boot clock, which it prefers anyway). ``file_order`` is the
record's byte offset. ``sysid`` is ``MAV_SYSID`` (``SYSID_THISMAV`` before 4.7; default 1),
``compid`` 1.

Units come from the log's own FMTU/UNIT/MULT records and are checked against what is expected
(:func:`_si`), never assumed. The sources, ArduPilot ``libraries/AP_Logger/LogStructure.h``,
``libraries/AP_NavEKF3/LogStructure.h`` and ArduPlane's ``Log.cpp``:

======================= ============================================================================
message                 made from
======================= ============================================================================
ATTITUDE                ATT Roll/Pitch/Yaw [deg] (the AHRS: the active EKF's primary core); body
                        rates from IMU GyrX/Y/Z [rad/s] of the primary core's IMU, at ATT times
ATTITUDE_QUATERNION     XKQ (EKF3) or NKQ (EKF2) Q1..Q4 of the primary core: w, x, y, z, body to NED
LOCAL_POSITION_NED      XKF1/NKF1 PN/PE/PD [m] (from the EKF origin), VN/VE/VD [m/s], primary core
GLOBAL_POSITION_INT     POS Lat/Lng [deg], Alt (AMSL) and RelHomeAlt [m]; velocity: the EKF's at
                        POS times, else GPS Spd/GCrs/VZ
GPS_RAW_INT             GPS (instance 0) Spd [m/s], GCrs [deg], Status (the fix type)
VFR_HUD                 ARSP Airspeed (the ARSPD_PRIMARY sensor), else CTUN As: ArduPilot's
                        airspeed is **EAS**; groundspeed and climb from the EKF (else GPS),
                        heading from ATT
WIND_COV                XKF2/NKF2 VWN/VWE of the primary core: NED, toward which the air moves
                        (the EKF has no vertical wind: 0); variances unknown (NaN)
AOA_SSA                 AOA AOA/SSA [deg]
SCALED_PRESSURE         BARO (instance 0) Press [Pa], Temp [degC]; ARSP DiffPress [Pa] at BARO times
SIMSTATE                SIM Roll/Pitch/Yaw [deg], Lat/Lng (SITL only)
HEARTBEAT               one row a second (at ATT records) and one per MODE and ARM record:
                        ``custom_mode`` the mode number, the armed flag in ``base_mode``; the
                        type from the firmware name in MSG
STATUSTEXT              MSG Message as ``text``; DataFlash logs no severity, so ``severity`` is
                        INFO (6), the level of most of ArduPilot's messages: a stated default
======================= ============================================================================

Extra entries (not MAVLink messages):

* ``PARAM_VALUE``: PARM ``param_id`` / ``param_value`` (every logged value, in time order);
* ``SIM_TRUTH`` (SITL only): SIM2 ``position_ned`` [m] and ``v_ground_ned`` [m/s] from home,
  ``airspeed_pitot_mps`` (SIM2 As: SITL's pitot airspeed, the air velocity along the body x
  axis as its pitot model sees it; not ``|V_a|``), and the simulator's wind ``wind_ned``
  (toward, NED) from the SIM_WIND_* parameters (:func:`sitl_wind_ned`) at SIM2 times;
* ``AIRSPEED_SENSOR``: ARSP of the primary sensor: ``airspeed_mps`` (EAS), ``press_diff_pa``,
  ``temperature_k`` (NaN where the sensor logs exactly 0 degC, which it does when it has none).

The primary EKF core is honoured: the EKF is the one ``AHRS_EKF_TYPE`` selects (3: EKF3, XK*
records; 2: EKF2, NK*; otherwise whichever is logged, EKF3 first), and at every time the core is
the one the latest XKF4/NKF4 ``PI`` (primary core index) names, before the first of those
``EK3_PRIMARY`` / ``EK2_PRIMARY`` (default 0).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from mavframes import frames
from mavframes.ingest.columns import Columns
from mavframes.ingest.logs.dataflash import DataFlashLog
from mavframes.ingest.resample import sample_interp

#: Every record type the mapping reads (the reader decodes only these).
TYPES: tuple[str, ...] = (
    "ATT", "IMU", "XKQ", "NKQ", "XKF1", "NKF1", "XKF2", "NKF2", "XKF4", "NKF4", "POS", "GPS",
    "ARSP", "ASP2", "CTUN", "AOA", "BARO", "SIM", "SIM2", "MODE", "ARM", "MSG", "PARM",
)  # fmt: skip

#: Holding limit [s] when one record is resampled at another's times (e.g. the EKF velocity at
#: POS times); both are logged at 10-50 Hz, so a gap of a second means the source stopped.
RESAMPLE_STALE_S = 1.0
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_ACTIVE, MAV_STATE_STANDBY = 4, 3
MAV_SEVERITY_INFO = 6
COMPID_AUTOPILOT = 1
#: MAV_TYPE by the firmware name ArduPilot writes in its first MSG ("ArduPlane V4.7.0 ...").
MAV_TYPE_BY_FIRMWARE = {"ArduPlane": 1, "ArduCopter": 2, "Rover": 10, "ArduRover": 10,
                        "ArduSub": 12, "Blimp": 7, "AntennaTracker": 5}  # fmt: skip
ZERO_CELSIUS_K = 273.15


class _Units(ValueError):
    pass


def _si(log: DataFlashLog, name: str, fld: str, expected: str) -> NDArray[np.float64]:
    """``name.fld`` in SI, checked against the unit the log states for it.

    ``expected`` is the UNIT label ArduPilot uses (``deg``, ``degheading``, ``m``, ``m/s``,
    ``Pa``, ``degC``, ``rad/s``, ``deglatitude`` ...). Angles become radians (latitude and
    longitude stay degrees, as ``lat_deg``), ``degC`` kelvin. A log that states another unit
    raises; one that states none (no FMTU) is taken at its word.
    """
    values, unit = log.physical(name, fld)
    if unit not in ("", "UNKNOWN", expected):
        raise _Units(f"{name}.{fld} is in {unit!r}, expected {expected!r}")
    if expected in ("deg", "degheading", "deg/s"):
        return np.deg2rad(values)
    if expected == "degC":
        return values + ZERO_CELSIUS_K
    return values


class _Mapper:
    """The mapping of one log (see the module docstring); :meth:`messages` runs it."""

    def __init__(self, log: DataFlashLog) -> None:
        self.log = log
        self.params = log.params()
        self.offset_s = log.unix_offset_s()
        # ArduPilot 4.7 renamed SYSID_THISMAV to MAV_SYSID.
        self.sysid = int(self.params.get("MAV_SYSID", self.params.get("SYSID_THISMAV", 1))) or 1
        self.ekf = self._ekf_prefix()
        self.airspeed_record = ""

    # -- helpers ----------------------------------------------------------------------------
    def has(self, name: str) -> bool:
        return name in self.log

    def base(self, name: str, mask: NDArray[np.bool_] | None = None) -> Columns:
        """The identity columns of the records of ``name`` (optionally a subset)."""
        t = self.log.t_boot_s(name)
        order = self.log.file_order[name]
        if mask is not None:
            t, order = t[mask], order[mask]
        n = len(t)
        return {
            "t_unix_s": t + self.offset_s,
            "sysid": np.full(n, self.sysid, np.uint8),
            "compid": np.full(n, COMPID_AUTOPILOT, np.uint8),
            "file_order": order.astype(np.int64),
            "t_boot_s": t,
        }

    def _ekf_prefix(self) -> str | None:
        kind = self.params.get("AHRS_EKF_TYPE")
        order = {3: ("X", "N"), 2: ("N", "X")}.get(int(kind) if kind is not None else -1)
        for prefix in order or ("X", "N"):
            if self.has(f"{prefix}KF1"):
                return prefix
        return None

    def primary_mask(self, name: str) -> NDArray[np.bool_]:
        """Rows of an EKF record type (instance field ``C``) that belong to the primary core."""
        core = self.log.instance(name)
        if core is None:
            return np.ones(self.log.count(name), bool)
        return core == self.primary_core_at(self.log.t_boot_s(name))

    def primary_core_at(self, t_boot_s: NDArray[np.float64]) -> NDArray[np.int64]:
        """The primary core index at each time: the latest XKF4/NKF4 ``PI`` at or before it."""
        which = "EK3_PRIMARY" if self.ekf == "X" else "EK2_PRIMARY"
        first = int(self.params.get(which, 0))
        status = f"{self.ekf}KF4"
        if self.ekf is None or not self.has(status) or "PI" not in self.log.formats[status].columns:
            return np.full(len(t_boot_s), first, np.int64)
        t4 = self.log.t_boot_s(status)
        pi = np.asarray(self.log.records[status]["PI"], dtype=np.int64)
        k = np.searchsorted(t4, t_boot_s, side="right") - 1
        return np.where(k >= 0, pi[np.maximum(k, 0)], first)

    def at(self, name: str, mask, values: NDArray, t_dst: NDArray) -> NDArray[np.float64]:
        """``values`` of the records ``name[mask]`` resampled at boot times ``t_dst``."""
        t = self.log.t_boot_s(name)[mask]
        o = np.argsort(t, kind="stable")
        return sample_interp(t[o], np.asarray(values)[o], t_dst, RESAMPLE_STALE_S)

    def instance0(self, name: str) -> NDArray[np.bool_]:
        inst = self.log.instance(name)
        return np.ones(self.log.count(name), bool) if inst is None else inst == 0

    # -- messages ---------------------------------------------------------------------------
    def attitude(self) -> Columns | None:
        if not self.has("ATT"):
            return None
        out = self.base("ATT")
        out["roll"] = _si(self.log, "ATT", "Roll", "deg")
        out["pitch"] = _si(self.log, "ATT", "Pitch", "deg")
        out["yaw"] = frames.wrap_pi(_si(self.log, "ATT", "Yaw", "degheading"))
        out["omega_body"] = self.body_rates(out["t_boot_s"])
        return out

    def body_rates(self, t_boot_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """IMU gyro [rad/s] of the primary core's IMU at ``t_boot_s`` (NaN without IMU)."""
        if not self.has("IMU"):  # no gyro logged: the rates are unknown
            return np.full((len(t_boot_s), 3), np.nan)
        core = int(self.primary_core_at(t_boot_s[:1])[0]) if len(t_boot_s) else 0
        mask_bits = int(self.params.get("EK3_IMU_MASK" if self.ekf == "X" else "EK2_IMU_MASK", 1))
        imus = [b for b in range(8) if mask_bits >> b & 1] or [0]
        imu = imus[min(core, len(imus) - 1)]
        inst = self.log.instance("IMU")
        sel = np.ones(self.log.count("IMU"), bool) if inst is None else inst == imu
        axes = ("GyrX", "GyrY", "GyrZ")
        gyro = np.stack([_si(self.log, "IMU", f, "rad/s")[sel] for f in axes], -1)
        return self.at("IMU", sel, gyro, t_boot_s)

    def attitude_quaternion(self) -> Columns | None:
        """The primary core's quaternion; None where it is not the attitude ATT reports.

        XKQ/NKQ is the EKF core's own attitude, before the AHRS applies its level trim
        (``AHRS_TRIM_X/Y/Z``); with a trim set, ATT (the AHRS's, as the tlog's ATTITUDE) is
        the attitude the autopilot flies, so the quaternion is left out and ATT is used.
        """
        name = f"{self.ekf}KQ" if self.ekf else None
        if name is None or not self.has(name):
            return None
        if any(self.params.get(f"AHRS_TRIM_{ax}", 0.0) != 0.0 for ax in "XYZ"):
            return None
        sel = self.primary_mask(name)
        out = self.base(name, sel)
        q = np.stack([self.log.physical(name, f)[0][sel] for f in ("Q1", "Q2", "Q3", "Q4")], -1)
        out["q_wxyz"] = q
        out["omega_body"] = self.body_rates(out["t_boot_s"])
        return out

    def ekf_velocity(self) -> tuple[NDArray[np.bool_], NDArray[np.float64]] | None:
        name = f"{self.ekf}KF1" if self.ekf else None
        if name is None:
            return None
        sel = self.primary_mask(name)
        v = np.stack([_si(self.log, name, f, "m/s")[sel] for f in ("VN", "VE", "VD")], -1)
        return sel, v

    def local_position(self) -> Columns | None:
        ekf = self.ekf_velocity()
        if ekf is None:
            return None
        name = f"{self.ekf}KF1"
        sel, v = ekf
        out = self.base(name, sel)
        pos = [_si(self.log, name, f, "m")[sel] for f in ("PN", "PE", "PD")]
        out["position_ned"] = np.stack(pos, -1)
        out["v_ground_ned"] = v
        return out

    def gps_velocity(self) -> tuple[NDArray[np.bool_], NDArray[np.float64]] | None:
        if not self.has("GPS"):
            return None
        sel = self.instance0("GPS")
        spd = _si(self.log, "GPS", "Spd", "m/s")[sel]
        crs = _si(self.log, "GPS", "GCrs", "degheading")[sel]
        vz = _si(self.log, "GPS", "VZ", "m/s")[sel]  # NED down, as ArduPilot logs velocity.z
        return sel, np.stack([spd * np.cos(crs), spd * np.sin(crs), vz], -1)

    def velocity_at(self, t_boot_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """Ground velocity NED [m/s] at ``t_boot_s``: the EKF's, else the GPS's, else NaN."""
        for name, got in ((f"{self.ekf}KF1", self.ekf_velocity()), ("GPS", self.gps_velocity())):
            if got is not None:
                return self.at(name, got[0], got[1], t_boot_s)
        return np.full((len(t_boot_s), 3), np.nan)

    def global_position(self) -> Columns | None:
        if not self.has("POS"):
            return None
        out = self.base("POS")
        out["lat_deg"] = _si(self.log, "POS", "Lat", "deglatitude")
        out["lon_deg"] = _si(self.log, "POS", "Lng", "deglongitude")
        out["alt_amsl_m"] = _si(self.log, "POS", "Alt", "m")
        out["alt_rel_m"] = _si(self.log, "POS", "RelHomeAlt", "m")
        out["v_ground_ned"] = self.velocity_at(out["t_boot_s"])
        out["heading"] = self.yaw_at(out["t_boot_s"])
        return out

    def yaw_at(self, t_boot_s: NDArray[np.float64]) -> NDArray[np.float64]:
        """ATT yaw [rad, 0..2pi as a compass heading] at ``t_boot_s``."""
        if not self.has("ATT"):
            return np.full(len(t_boot_s), np.nan)
        yaw = np.unwrap(_si(self.log, "ATT", "Yaw", "degheading"))
        return frames.wrap_2pi(self.at("ATT", slice(None), yaw, t_boot_s))

    def gps_raw(self) -> Columns | None:
        if not self.has("GPS"):
            return None
        sel = self.instance0("GPS")
        out = self.base("GPS", sel)
        out["groundspeed_mps"] = _si(self.log, "GPS", "Spd", "m/s")[sel]
        course = _si(self.log, "GPS", "GCrs", "degheading")[sel]
        slow = out["groundspeed_mps"] < frames.MIN_GROUNDSPEED_MPS  # no course standing still
        out["course"] = np.where(slow, np.nan, course)
        out["fix_type"] = np.asarray(self.log.records["GPS"]["Status"][sel])
        return out

    def airspeed_sensor(self) -> tuple[str, NDArray[np.bool_], Columns] | None:
        """The primary airspeed sensor's records: ARSP of instance ``ARSPD_PRIMARY`` (default 0);
        in logs from before the instance field, ARSP or (``ARSPD_PRIMARY`` 1) ASP2."""
        primary = int(self.params.get("ARSPD_PRIMARY", 0))
        name = "ASP2" if primary == 1 and self.has("ASP2") else "ARSP"
        if not self.has(name):
            return None
        inst = self.log.instance(name)
        sel = np.ones(self.log.count(name), bool)
        if inst is not None:
            sel = inst == primary
            if not sel.any():  # the primary sensor logged nothing: the lowest instance that did
                sel = inst == inst.min()
        self.airspeed_record = name
        out = self.base(name, sel)
        out["airspeed_mps"] = _si(self.log, name, "Airspeed", "m/s")[sel]
        out["press_diff_pa"] = _si(self.log, name, "DiffPress", "Pa")[sel]
        temp = _si(self.log, name, "Temp", "degC")[sel]
        out["temperature_k"] = np.where(temp == ZERO_CELSIUS_K, np.nan, temp)
        return name, sel, out

    def vfr_hud(self, sensor: Columns | None) -> Columns | None:
        if sensor is not None:
            out = {k: sensor[k] for k in ("t_unix_s", "sysid", "compid", "file_order", "t_boot_s")}
            airspeed = sensor["airspeed_mps"]
        elif self.has("CTUN") and "As" in self.log.formats["CTUN"].columns:
            out = self.base("CTUN")
            airspeed = _si(self.log, "CTUN", "As", "m/s")
        else:
            return None
        t = out["t_boot_s"]
        v = self.velocity_at(t)
        out["airspeed_mps"] = airspeed
        out["groundspeed_mps"] = np.hypot(v[:, 0], v[:, 1])
        out["heading"] = self.yaw_at(t)
        if self.has("POS"):
            out["alt_m"] = self.at("POS", slice(None), _si(self.log, "POS", "Alt", "m"), t)
        else:
            out["alt_m"] = np.full(len(t), np.nan)
        out["climb_mps"] = -v[:, 2]
        return out

    def wind(self) -> Columns | None:
        name = f"{self.ekf}KF2" if self.ekf else None
        if name is None or not self.has(name):
            return None
        sel = self.primary_mask(name)
        out = self.base(name, sel)
        wn = _si(self.log, name, "VWN", "m/s")[sel]
        we = _si(self.log, name, "VWE", "m/s")[sel]
        out["wind_ned"] = np.stack([wn, we, np.zeros_like(wn)], -1)  # already NED, toward
        out["var_horiz"] = np.full(len(wn), np.nan)
        out["var_vert"] = np.full(len(wn), np.nan)
        return out

    def aoa_ssa(self) -> Columns | None:
        if not self.has("AOA"):
            return None
        out = self.base("AOA")
        out["aoa"] = _si(self.log, "AOA", "AOA", "deg")
        out["ssa"] = _si(self.log, "AOA", "SSA", "deg")
        return out

    def scaled_pressure(self, sensor: tuple | None) -> Columns | None:
        if not self.has("BARO"):
            return None
        sel = self.instance0("BARO")
        out = self.base("BARO", sel)
        out["press_abs_pa"] = _si(self.log, "BARO", "Press", "Pa")[sel]
        out["temperature_k"] = _si(self.log, "BARO", "Temp", "degC")[sel]
        if sensor is not None:
            name, asel, cols = sensor
            out["press_diff_pa"] = self.at(name, asel, cols["press_diff_pa"], out["t_boot_s"])
        else:
            out["press_diff_pa"] = np.full(int(sel.sum()), np.nan)
        return out

    def simstate(self) -> Columns | None:
        if not self.has("SIM"):
            return None
        out = self.base("SIM")
        out["roll"] = _si(self.log, "SIM", "Roll", "deg")
        out["pitch"] = _si(self.log, "SIM", "Pitch", "deg")
        out["yaw"] = frames.wrap_pi(_si(self.log, "SIM", "Yaw", "degheading"))
        out["lat_deg"] = _si(self.log, "SIM", "Lat", "deglatitude")
        out["lon_deg"] = _si(self.log, "SIM", "Lng", "deglongitude")
        return out

    def sim_truth(self) -> Columns | None:
        if not self.has("SIM2"):
            return None
        out = self.base("SIM2")
        phys = {f: self.log.physical("SIM2", f)[0] for f in ("PN", "PE", "PD", "VN", "VE", "VD")}
        out["position_ned"] = np.stack([phys["PN"], phys["PE"], phys["PD"]], -1)
        out["v_ground_ned"] = np.stack([phys["VN"], phys["VE"], phys["VD"]], -1)
        out["airspeed_pitot_mps"] = self.log.physical("SIM2", "As")[0]
        if self.has("BARO"):
            sel = self.instance0("BARO")
            height = self.at("BARO", sel, _si(self.log, "BARO", "Alt", "m")[sel], out["t_boot_s"])
        else:
            height = -phys["PD"]
        out["wind_ned"] = sitl_wind_ned(self.params, height)
        return out

    def heartbeat(self) -> Columns | None:
        if not self.has("ATT"):
            return None
        t_mode = self.log.t_boot_s("MODE") if self.has("MODE") else np.zeros(0)
        modes = np.asarray(self.log.records["MODE"]["Mode"]) if self.has("MODE") else np.zeros(0)
        t_arm = self.log.t_boot_s("ARM") if self.has("ARM") else np.zeros(0)
        armed = np.asarray(self.log.records["ARM"]["ArmState"]) if self.has("ARM") else np.zeros(0)
        # One row a second (the ATT record that starts each second), as an autopilot sends its
        # heartbeat, so that any time range holds the mode; and one at every MODE and ARM record.
        t_att = self.log.t_boot_s("ATT")
        second = np.floor(t_att)
        beat = np.flatnonzero(np.r_[True, second[1:] != second[:-1]])
        t_parts = [t_att[beat], t_mode, t_arm]
        orders = [self.log.file_order["ATT"][beat]]
        orders += [self.log.file_order[k] for k in ("MODE", "ARM") if self.has(k)]
        t_all, order_all = np.concatenate(t_parts), np.concatenate(orders)
        o = np.argsort(order_all, kind="stable")
        t, file_order = t_all[o], order_all[o].astype(np.int64)
        k_mode = np.searchsorted(t_mode, t, side="right") - 1
        k_arm = np.searchsorted(t_arm, t, side="right") - 1
        custom = np.where(k_mode >= 0, modes[np.maximum(k_mode, 0)] if len(modes) else 0, 0)
        # Before the first ARM record the state is the opposite of what it records: a log that
        # starts at arming (LOG_DISARMED 0, the default) holds only the disarm at its end.
        armed_before = bool(len(armed) and armed[0] == 0)
        is_armed = np.where(
            k_arm >= 0, (armed[np.maximum(k_arm, 0)] != 0) if len(armed) else False, armed_before
        )
        n = len(t)
        base_mode = np.where(
            is_armed,
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | MAV_MODE_FLAG_SAFETY_ARMED,
            MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        )
        return {
            "t_unix_s": t + self.offset_s,
            "sysid": np.full(n, self.sysid, np.uint8),
            "compid": np.full(n, COMPID_AUTOPILOT, np.uint8),
            "file_order": file_order,
            "t_boot_s": t,
            "type": np.full(n, self.mav_type(), np.uint8),
            "autopilot": np.full(n, MAV_AUTOPILOT_ARDUPILOTMEGA, np.uint8),
            "base_mode": base_mode.astype(np.uint8),
            "system_status": np.where(is_armed, MAV_STATE_ACTIVE, MAV_STATE_STANDBY).astype(
                np.uint8
            ),
            "custom_mode": np.asarray(custom, dtype=np.uint32),
        }

    def mav_type(self) -> int:
        if self.has("MSG"):
            for text in self.log.column("MSG", "Message")[:20].tolist():
                word = text.split(" ", 1)[0]
                if word in MAV_TYPE_BY_FIRMWARE:
                    return MAV_TYPE_BY_FIRMWARE[word]
        return 0  # MAV_TYPE_GENERIC

    def statustext(self) -> Columns | None:
        if not self.has("MSG"):
            return None
        out = self.base("MSG")
        n = self.log.count("MSG")
        out["text"] = self.log.column("MSG", "Message").astype(str)
        out["severity"] = np.full(n, MAV_SEVERITY_INFO, np.uint8)
        out["id"] = np.zeros(n, np.uint16)  # DataFlash writes whole messages: no chunks
        out["chunk_seq"] = np.zeros(n, np.uint8)
        return out

    def param_value(self) -> Columns | None:
        if not self.has("PARM"):
            return None
        out = self.base("PARM")
        out["param_id"] = self.log.column("PARM", "Name").astype(str)
        out["param_value"] = np.asarray(self.log.records["PARM"]["Value"], dtype=np.float64)
        return out

    def messages(self) -> dict[str, Columns]:
        sensor = self.airspeed_sensor()
        built = {
            "ATTITUDE": self.attitude(),
            "ATTITUDE_QUATERNION": self.attitude_quaternion(),
            "LOCAL_POSITION_NED": self.local_position(),
            "GLOBAL_POSITION_INT": self.global_position(),
            "GPS_RAW_INT": self.gps_raw(),
            "VFR_HUD": self.vfr_hud(sensor[2] if sensor else None),
            "WIND_COV": self.wind(),
            "AOA_SSA": self.aoa_ssa(),
            "SCALED_PRESSURE": self.scaled_pressure(sensor),
            "SIMSTATE": self.simstate(),
            "HEARTBEAT": self.heartbeat(),
            "STATUSTEXT": self.statustext(),
            "PARAM_VALUE": self.param_value(),
            "SIM_TRUTH": self.sim_truth(),
            "AIRSPEED_SENSOR": sensor[2] if sensor else None,
        }
        return {k: v for k, v in built.items() if v is not None and len(v["t_boot_s"])}


def sitl_wind_ned(params: dict[str, float], height_m: NDArray[np.float64]) -> NDArray[np.float64]:
    """The wind ArduPilot SITL blows (NED, toward) [m/s] at ``height_m`` above the ground.

    From SIM_WIND_SPD, SIM_WIND_DIR (from, degrees), SIM_WIND_DIR_Z, SIM_WIND_T (profile: 0
    square root below SIM_WIND_T_ALT, 1 none, 2 linear with SIM_WIND_T_COEF), as ArduPilot's
    ``SITL_State::_update_wind`` applies them to the barometric altitude (never negative); the
    vertical angle SIM_WIND_DIR_Z tilts the vector up. Turbulence (SIM_WIND_TURB) is random and
    not reproduced: NaN when it is set. NaN everywhere without SIM_WIND_SPD (not a SITL log).
    """
    h = np.asarray(height_m, dtype=np.float64)
    speed = params.get("SIM_WIND_SPD")
    if speed is None or params.get("SIM_WIND_TURB", 0.0) != 0.0:
        return np.full(h.shape + (3,), np.nan)
    s = np.full(h.shape, float(speed))
    kind = int(params.get("SIM_WIND_T", 0))
    alt_full = float(params.get("SIM_WIND_T_ALT", 60.0))
    if kind == 0:
        below = h < alt_full
        s = np.where(below, s * np.sqrt(np.maximum(h / alt_full, 0.0)), s)
    elif kind == 2:
        s = s + (h - alt_full) * float(params.get("SIM_WIND_T_COEF", 0.01))
    s = np.maximum(s, 0.0)
    tilt = math.radians(float(params.get("SIM_WIND_DIR_Z", 0.0)))
    # up is negative down: a positive SIM_WIND_DIR_Z is an updraft
    return frames.wind_ned_from_meteo(
        s * math.cos(tilt), float(params.get("SIM_WIND_DIR", 180.0)), -s * math.sin(tilt)
    )


def messages_from_dataflash(log: DataFlashLog) -> tuple[dict[str, Columns], dict[str, str]]:
    """SI columns per message name (see the module docstring) and where each came from."""
    m = _Mapper(log)
    messages = m.messages()
    ekf = {"X": "EKF3", "N": "EKF2"}.get(m.ekf or "", "")
    src = {
        "ATTITUDE": "DataFlash ATT (+ IMU gyro)",
        "ATTITUDE_QUATERNION": f"DataFlash {m.ekf}KQ ({ekf} primary core)",
        "LOCAL_POSITION_NED": f"DataFlash {m.ekf}KF1 ({ekf} primary core)",
        "GLOBAL_POSITION_INT": "DataFlash POS (+ EKF or GPS velocity)",
        "GPS_RAW_INT": "DataFlash GPS",
        "VFR_HUD": f"DataFlash {m.airspeed_record or 'CTUN'}",
        "WIND_COV": f"DataFlash {m.ekf}KF2 ({ekf} primary core)",
        "AOA_SSA": "DataFlash AOA",
        "SCALED_PRESSURE": "DataFlash BARO (+ ARSP)",
        "SIMSTATE": "DataFlash SIM",
        "HEARTBEAT": "DataFlash MODE, ARM",
        "STATUSTEXT": "DataFlash MSG",
        "PARAM_VALUE": "DataFlash PARM",
        "SIM_TRUTH": "DataFlash SIM2, BARO, SIM_WIND_* parameters",
        "AIRSPEED_SENSOR": f"DataFlash {m.airspeed_record}",
    }
    return messages, {k: src[k] for k in messages}
