"""``python -m gcs.agent --config MISSION.json --vehicle ID ...``: one agent process (started by the mission)."""

import sys

from gcs.agent.process import main

sys.exit(main())
