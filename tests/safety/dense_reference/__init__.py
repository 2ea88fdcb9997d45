"""The supervisor as it was before pair work moved to candidate pairs: dense ``(N, N)`` arrays.

A frozen copy of ``downdraft.py``, ``separation.py``, ``state.py`` and
``supervisor.py`` (commit 95c885d), kept only as the reference the equality
tests compare the candidate-pair supervisor with. The modules that did not
change (inputs, health, limits, geofence, events) are imported from
:mod:`gcs.safety`. Do not edit: its value is that it stays what it was.
"""

from .state import SupervisorState
from .supervisor import Decision, Supervisor

__all__ = ["Decision", "Supervisor", "SupervisorState"]
