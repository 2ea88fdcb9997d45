"""The in-process link over a real fast mission: streams, commands, the end, closing."""

import asyncio
from pathlib import Path

from gcs.config.loader import load_mission
from gcs.console.commands import OperatorCommand
from gcs.console.link import ConsoleLink, MissionEnd
from gcs.console.local import MissionLink
from gcs.mission import Mission
from gcs.outcome import Outcome

SMALL_MISSION = Path(__file__).resolve().parents[1] / "tui" / "small-search.yaml"


async def test_the_link_streams_the_mission_takes_commands_lands_it_when_closed_mid_flight_and_refuses_after_the_end() -> None:
    mission = Mission(load_mission(SMALL_MISSION), fast=True, log_path=False)
    link = MissionLink.start(mission)
    assert isinstance(link, ConsoleLink)
    assert link.commands_allowed and link.owns_mission and not link.ended
    assert link.description.vehicle_ids == ("sim1", "sim2", "sim3")
    states, events, progress, ends = [], [], [], []
    unsubscribe = link.subscribe(states.append, events.append, progress.append)
    link.on_end(ends.append)
    while not progress:
        await asyncio.sleep(0)
    result = await link.submit(OperatorCommand.hold("nobody"))
    assert not result.accepted and "no vehicle 'nobody'" in result.reason
    summary = await link.close()  # mid-flight: the mission lands first
    assert summary is not None and summary.outcome is Outcome.ABORTED and "operator UI closed" in " ".join(summary.notes)
    await asyncio.sleep(0)  # the done callbacks run
    assert ends == [MissionEnd(summary)]
    assert {state.vehicle_id for state in states} == {"sim1", "sim2", "sim3"}
    assert any(event.kind == "operator" and not event.accepted for event in events)
    late = await link.submit(OperatorCommand.land_all())
    assert not late.accepted and late.reason == "the mission is over"
    unsubscribe()
    count = len(states)
    mission.bus.publish_state(states[-1])
    assert len(states) == count, "unsubscribed"
