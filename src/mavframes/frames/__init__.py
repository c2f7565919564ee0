"""Pure, vectorised chapter-2 mathematics: frames, air data and the wind triangle.

Knows nothing of MAVLink or Rerun. Every function takes plain floats or arrays of N samples
(broadcasting); SI units (m/s, rad) unless a name says otherwise; undefined results are NaN.
"""

from mavframes.frames.aero_frames import (
    rot_body_from_stab,
    rot_body_from_wind,
    rot_wind_from_body,
    rot_wind_from_stab,
)
from mavframes.frames.airdata import (
    MIN_AIRSPEED_MPS,
    MIN_GROUNDSPEED_MPS,
    AirData,
    air_data,
    angle_of_attack,
    body_to_ned,
    course,
    crab_angle,
    flight_path_angle,
    ned_to_body,
    sideslip,
    sideslip_atan2,
    speed,
)
from mavframes.frames.angles import wrap_2pi, wrap_180_deg, wrap_360_deg, wrap_pi
from mavframes.frames.atmosphere import (
    cas_from_tas,
    density,
    eas_from_tas,
    isa,
    tas_from_cas,
    tas_from_eas,
)
from mavframes.frames.kinematics import inertial_derivative
from mavframes.frames.rotations import (
    GIMBAL_LOCK_COS,
    euler_from_quat,
    euler_from_rot_body_from_ned,
    quat_from_euler,
    quat_from_rot_body_from_ned,
    rot_body_from_ned,
    rot_body_from_ned_from_quat,
    rot_body_from_v2,
    rot_v1_from_ned,
    rot_v2_from_v1,
    transpose,
)
from mavframes.frames.wind import (
    CALM_WIND_MPS,
    ground_from_air,
    meteo_from_wind_ned,
    solve_wind_triangle,
    v_air_ned_along_heading,
    wind_ned_from_meteo,
)

__all__ = [
    "CALM_WIND_MPS",
    "GIMBAL_LOCK_COS",
    "MIN_AIRSPEED_MPS",
    "MIN_GROUNDSPEED_MPS",
    "AirData",
    "air_data",
    "angle_of_attack",
    "body_to_ned",
    "cas_from_tas",
    "density",
    "eas_from_tas",
    "isa",
    "tas_from_cas",
    "tas_from_eas",
    "course",
    "crab_angle",
    "euler_from_quat",
    "euler_from_rot_body_from_ned",
    "flight_path_angle",
    "ground_from_air",
    "inertial_derivative",
    "meteo_from_wind_ned",
    "ned_to_body",
    "quat_from_euler",
    "quat_from_rot_body_from_ned",
    "rot_body_from_ned",
    "rot_body_from_ned_from_quat",
    "rot_body_from_stab",
    "rot_body_from_v2",
    "rot_body_from_wind",
    "rot_v1_from_ned",
    "rot_v2_from_v1",
    "rot_wind_from_body",
    "rot_wind_from_stab",
    "sideslip",
    "sideslip_atan2",
    "solve_wind_triangle",
    "speed",
    "transpose",
    "v_air_ned_along_heading",
    "wind_ned_from_meteo",
    "wrap_180_deg",
    "wrap_2pi",
    "wrap_360_deg",
    "wrap_pi",
]
