"""The mission loop: the centralised FFPSO server, as a small Python API."""

from gcs.mission.runner import Mission, MissionSetupError, Phase
from gcs.mission.summary import RunSummary

__all__ = ["Mission", "MissionSetupError", "Phase", "RunSummary"]
