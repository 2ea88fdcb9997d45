"""The in-process :class:`~gcs.console.link.ConsoleLink`: a console beside a mission flying in this process."""

from __future__ import annotations

import asyncio
import logging

from gcs.bus import EventListener, StateListener, Unsubscribe
from gcs.console.commands import CommandResult, OperatorCommand
from gcs.console.link import EndListener, MissionDescription, MissionEnd
from gcs.mission import Mission, RunSummary
from gcs.mission.progress import ProgressListener

log = logging.getLogger(__name__)


class MissionLink:
    """A :class:`~gcs.console.link.ConsoleLink` over a :class:`Mission` and the task flying it.

    Commands go to :meth:`Mission.operator`, which hands them to the
    supervisor; the mission publishes each one's ``operator`` event.
    """

    def __init__(self, mission: Mission, task: asyncio.Task[RunSummary]) -> None:
        self.mission = mission
        self.task = task
        self._description = MissionDescription.of_config(mission.config)

    @classmethod
    def start(cls, mission: Mission) -> MissionLink:
        """Start flying ``mission`` as its own task on the running loop."""
        return cls(mission, asyncio.get_running_loop().create_task(mission.run(), name="mission"))

    @property
    def description(self) -> MissionDescription:
        return self._description

    @property
    def commands_allowed(self) -> bool:
        return True

    @property
    def owns_mission(self) -> bool:
        return True

    @property
    def ended(self) -> bool:
        return self.task.done()

    def now_s(self) -> float:
        return self.mission.clock.now_s()

    def subscribe(self, on_state: StateListener, on_event: EventListener, on_progress: ProgressListener) -> Unsubscribe:
        unsubscribes = [
            self.mission.bus.subscribe_states(on_state),
            self.mission.bus.subscribe_events(on_event),
            self.mission.subscribe_progress(on_progress),
        ]

        def unsubscribe() -> None:
            for each in unsubscribes:
                each()
            unsubscribes.clear()

        return unsubscribe

    def on_end(self, listener: EndListener) -> Unsubscribe:
        def done(task: asyncio.Task[RunSummary]) -> None:
            listener(self.end_of(task))

        self.task.add_done_callback(done)

        def unsubscribe() -> None:
            self.task.remove_done_callback(done)

        return unsubscribe

    @staticmethod
    def end_of(task: asyncio.Task[RunSummary]) -> MissionEnd:
        """The :class:`MissionEnd` of a finished task."""
        if task.cancelled():
            return MissionEnd(None, "mission cancelled")
        error = task.exception()
        if error is not None:
            return MissionEnd(None, f"mission stopped: {error!r}")
        return MissionEnd(task.result())

    async def submit(self, command: OperatorCommand) -> CommandResult:
        if self.task.done():
            return CommandResult(command, False, "the mission is over", self.now_s())
        return self.mission.operator(command)

    async def close(self) -> RunSummary | None:
        if not self.task.done():
            log.warning("operator console closed mid-flight: landing everything")
            self.mission.request_abort("operator UI closed")
        try:
            return await self.task
        except asyncio.CancelledError:
            return None
