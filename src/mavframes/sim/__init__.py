"""The built-in simulated autopilot: a kinematic fixed-wing flight with known truth, sent as
ArduPlane sends it.

* :class:`SimConfig` describes one vehicle and its flight; :class:`Flight` computes its exact
  state (:class:`Truth`) at any time, vectorised.
* :func:`write_tlog` writes one or several vehicles into a ``.tlog`` (fast, for benchmarks and
  end-to-end tests) and returns the truth; :func:`write_replay_logs` writes the small demo logs.
* :func:`serve` is a live autopilot on any pymavlink connection, paced in real time, answering
  stream-rate requests like ArduPilot.
"""

from mavframes.sim.autopilot import Autopilot
from mavframes.sim.config import DEFAULT_START_UNIX_S, SimConfig
from mavframes.sim.flight import Flight, Truth
from mavframes.sim.live import DEFAULT_CONNECTION, ServeResult, serve
from mavframes.sim.messages import DEFAULT_RATES_HZ, PRIMARY_MESSAGES, STREAM_GROUPS
from mavframes.sim.plan import PLANS, Segment
from mavframes.sim.tlog import REPLAY_LOGS, SimResult, write_replay_logs, write_tlog

__all__ = [
    "DEFAULT_CONNECTION",
    "DEFAULT_RATES_HZ",
    "DEFAULT_START_UNIX_S",
    "PLANS",
    "PRIMARY_MESSAGES",
    "REPLAY_LOGS",
    "STREAM_GROUPS",
    "Autopilot",
    "Flight",
    "SimConfig",
    "SimResult",
    "Segment",
    "ServeResult",
    "Truth",
    "serve",
    "write_replay_logs",
    "write_tlog",
]
