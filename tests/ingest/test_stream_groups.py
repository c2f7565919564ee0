"""ArduPlane's stream groups are one table: the link's requests and the simulator read it."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as apm

from mavframes.ingest.inputs import MESSAGES
from mavframes.ingest.link.requests import ARDUPILOT_STREAM_GROUP, plan_requests
from mavframes.ingest.stream_groups import ARDUPLANE_STREAM_GROUP_OF, ARDUPLANE_STREAM_GROUPS
from mavframes.sim import STREAM_GROUPS
from mavframes.sim.messages import MESSAGES as SIMULATED

#: The groups as they were written by hand (the input registry's, the link's extra ones and the
#: simulator's), worked out again here.
READ = {
    "ATTITUDE": "EXTRA1", "VFR_HUD": "EXTRA2", "GLOBAL_POSITION_INT": "POSITION",
    "LOCAL_POSITION_NED": "POSITION", "GPS_RAW_INT": "EXTENDED_STATUS", "WIND": "EXTRA3",
    "AOA_SSA": "EXTRA1", "SCALED_PRESSURE": "RAW_SENSORS", "SYSTEM_TIME": "EXTRA3",
    "SIMSTATE": "EXTRA1", "RAW_IMU": "RAW_SENSORS",
}  # fmt: skip
LINK_EXTRA = {
    "AHRS2": "EXTRA1", "AHRS": "EXTRA3", "SYS_STATUS": "EXTENDED_STATUS",
    "SCALED_PRESSURE2": "RAW_SENSORS", "SCALED_PRESSURE3": "RAW_SENSORS",
}  # fmt: skip
SIM = {
    apm.MAV_DATA_STREAM_RAW_SENSORS: (
        "RAW_IMU", "SCALED_IMU2", "SCALED_IMU3", "SCALED_PRESSURE", "SCALED_PRESSURE2",
    ),
    apm.MAV_DATA_STREAM_EXTENDED_STATUS: (
        "SYS_STATUS", "POWER_STATUS", "MEMINFO", "MISSION_CURRENT", "GPS_RAW_INT",
        "NAV_CONTROLLER_OUTPUT", "POSITION_TARGET_GLOBAL_INT",
    ),
    apm.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    apm.MAV_DATA_STREAM_RC_CHANNELS: ("SERVO_OUTPUT_RAW", "RC_CHANNELS"),
    apm.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "AHRS2", "AOA_SSA"),
    apm.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    apm.MAV_DATA_STREAM_EXTRA3: (
        "AHRS", "HWSTATUS", "WIND", "SYSTEM_TIME", "TERRAIN_REPORT", "BATTERY_STATUS",
        "EKF_STATUS_REPORT", "VIBRATION",
    ),
}  # fmt: skip


def test_the_simulator_s_groups_are_the_table_s_messages_it_sends():
    assert STREAM_GROUPS == SIM
    assert list(STREAM_GROUPS) == list(SIM)  # and in the same order (its default rates' order)


def test_the_messages_read_keep_their_groups_and_the_link_knows_every_one():
    read = {m.name: ARDUPLANE_STREAM_GROUP_OF[m.name] for m in MESSAGES if m.name in READ}
    assert read == READ
    assert not {m.name for m in MESSAGES} & (set(ARDUPLANE_STREAM_GROUP_OF) - set(READ))
    assert dict(ARDUPILOT_STREAM_GROUP) == dict(ARDUPLANE_STREAM_GROUP_OF)
    assert {**READ, **LINK_EXTRA}.items() <= ARDUPILOT_STREAM_GROUP.items()
    sent = {n: getattr(apm, f"MAV_DATA_STREAM_{g}") for n, g in ARDUPILOT_STREAM_GROUP.items()}
    assert {n for n, g in sent.items() if n in SIMULATED and n not in SIM[g]} == set()


def test_a_message_of_the_table_has_its_group_requested():
    # every group's message is asked for with its group (and its own interval)
    for group, names in ARDUPLANE_STREAM_GROUPS.items():
        plan = plan_requests({names[-1]: 3.0}, apm)
        assert dict(plan.groups) == {getattr(apm, f"MAV_DATA_STREAM_{group}"): 3}
    assert plan_requests({"WIND_COV": 3.0}, apm).groups == ()  # in no ArduPlane group
