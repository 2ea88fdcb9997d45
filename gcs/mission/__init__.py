"""The mission: phases, the centralised server loop, preflight and the run summary."""

from gcs.mission.outcome import Outcome, Phase
from gcs.mission.runner import CheckAborted, Mission, MissionSetupError
from gcs.mission.summary import RunSummary

__all__ = ["CheckAborted", "Mission", "MissionSetupError", "Outcome", "Phase", "RunSummary"]
