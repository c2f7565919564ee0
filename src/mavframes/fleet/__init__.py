"""Many logs into one dataset: ``mavframes batch``.

:func:`run_batch` finds the logs among files, folders and glob patterns
(:mod:`~mavframes.fleet.discover`), reads each one in a worker process, on a local pool or a Dask
cluster (:mod:`~mavframes.fleet.run`, :mod:`~mavframes.fleet.work`), and commits its outputs
atomically into a dataset folder (:mod:`~mavframes.fleet.store`):

* ``rows/``: every vehicle's ``mavframes export`` table with ``log_id`` and ``log_path``, a Hive
  partitioned Parquet dataset (``sysid=S/date=YYYY-MM-DD``);
* ``flights.parquet``: one row per (log, vehicle), statistics from :mod:`mavframes.flight_stats`;
* ``errors.parquet``: one row per log that could not be read, with a one-line reason.

A log is known by the SHA-256 of its bytes: a log already in the dataset is not read again, a
run that was interrupted goes on where it stopped, and the same bytes under two names are read
once. Importing this package does not import Dask.
"""

from mavframes.fleet.run import BatchResult, SchedulerError, run_batch
from mavframes.fleet.store import DatasetError
from mavframes.fleet.work import ERROR_COLUMNS, FLIGHT_COLUMNS, Outcome

__all__ = [
    "ERROR_COLUMNS",
    "FLIGHT_COLUMNS",
    "BatchResult",
    "DatasetError",
    "Outcome",
    "SchedulerError",
    "run_batch",
]
