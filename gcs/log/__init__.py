"""The flight log: one MCAP file per mission, JSON messages, readable by any MCAP tool.

Beside them, Foxglove's scene and poses (protobuf), for its 3D panel (``docs/foxglove.md``).

See ``docs/flight-log.md`` for the topics and message schemas.
"""

from gcs.log.errors import FlightLogError
from gcs.log.path import expand_log_path
from gcs.log.reader import FlightLog, read_flight_log
from gcs.log.records import TickRecord, TickRecordFormatError
from gcs.log.writer import FlightLogWriter

__all__ = [
    "FlightLog",
    "FlightLogError",
    "FlightLogWriter",
    "TickRecord",
    "TickRecordFormatError",
    "expand_log_path",
    "read_flight_log",
]
