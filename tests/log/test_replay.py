"""``flysafe replay``: a real flight log played back through the read-only replay link and in the operator UI."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from drivers.events import Event
from drivers.state import FlightState, VehicleState
from gcs.cli import main
from gcs.cli.replay_app import ReplayApp
from gcs.console.commands import OperatorCommand
from gcs.console.link import ConsoleLink
from gcs.events import PhaseChanged
from gcs.log import read_flight_log
from gcs.log.event_records import LoggedEvent, event_from_record
from gcs.log.reader import FlightLog
from gcs.log.replay import READ_ONLY_REASON, ReplayError, ReplayLink
from gcs.mission.progress import MissionProgress
from gcs.outcome import Phase


class FakeWall:
    def __init__(self) -> None:
        self.now_s = 100.0

    def __call__(self) -> float:
        return self.now_s


class Recorder:
    def __init__(self) -> None:
        self.states: list[VehicleState] = []
        self.events: list[Event] = []
        self.progress: list[MissionProgress] = []

    def attach(self, link: ReplayLink) -> None:
        link.subscribe(self.states.append, self.events.append, self.progress.append)


@pytest.fixture(scope="module")
def flight_log(flown_log_path: Path) -> FlightLog:
    return read_flight_log(flown_log_path)


def test_every_logged_event_comes_back_typed(flight_log: FlightLog) -> None:
    events = [event_from_record(record) for record in flight_log.events]
    assert [event.to_record() for event in events] == flight_log.events
    assert not any(isinstance(event, LoggedEvent) for event in events)
    assert isinstance(events[0], PhaseChanged) and events[0].phase is Phase.CONNECT


def test_an_unknown_kind_is_kept_as_a_logged_event() -> None:
    event = event_from_record({"kind": "from_a_newer_version", "time_s": None, "vehicle_id": "a", "reason": "why", "extra": 3})
    assert isinstance(event, LoggedEvent) and event.kind == "from_a_newer_version"
    assert np.isnan(event.time_s) and event.details == {"extra": 3}


def test_the_link_plays_at_its_speed_and_pushes_everything_once(flight_log: FlightLog) -> None:
    wall = FakeWall()
    link = ReplayLink(flight_log, speed=4.0, wall_clock=wall)
    assert isinstance(link, ConsoleLink) and not link.commands_allowed and not link.owns_mission
    recorder = Recorder()
    recorder.attach(link)
    wall.now_s += 1.0
    link.advance()
    assert link.now_s() == pytest.approx(link.start_s + 4.0)
    assert all(progress.time_s <= link.now_s() for progress in recorder.progress)
    while not link.at_end:
        wall.now_s += 0.5
        link.advance()
    assert len(recorder.progress) == len(flight_log.ticks) - sum(tick.time_s <= link.start_s for tick in flight_log.ticks)
    assert [progress.step for progress in recorder.progress] == [tick.step for tick in flight_log.ticks if tick.time_s > link.start_s]
    assert len(recorder.events) == len(flight_log.events) - sum(1 for record in flight_log.events if record["time_s"] <= link.start_s)
    total = Counter(rule for progress in recorder.progress for rule, count in progress.interventions.items() for _ in range(count))
    assert {rule.value: count for rule, count in total.items()} == {
        rule: count for rule, count in flight_log.summary["interventions_by_rule"].items() if count
    }
    last = {state.vehicle_id: state for state in recorder.states}
    np.testing.assert_allclose(
        np.stack([last[vehicle_id].position_m for vehicle_id in flight_log.vehicle_ids]), flight_log.ticks[-1].positions_m
    )
    assert recorder.progress[-1].min_separation_m == pytest.approx(flight_log.summary["min_separation_m"], rel=1e-6)


def test_pause_holds_the_position_and_seek_back_replays_from_the_start(flight_log: FlightLog) -> None:
    wall = FakeWall()
    link = ReplayLink(flight_log, paused=True, wall_clock=wall)
    recorder = Recorder()
    recorder.attach(link)
    resets: list[float] = []
    link.on_reset(lambda: resets.append(link.position_s))
    wall.now_s += 10.0
    link.advance()
    assert link.position_s == link.start_s
    link.seek(5.0)
    pushed = len(recorder.progress)
    assert pushed == sum(link.start_s < tick.time_s <= 5.0 for tick in flight_log.ticks) and resets == []
    last_before = max(tick.time_s for tick in flight_log.ticks if tick.time_s <= 5.0)
    assert [state.time_s for state in recorder.states] == [last_before] * len(flight_log.vehicle_ids)  # a seek sends the latest states only
    link.seek_by(-3.0)
    assert resets == [5.0] and link.position_s == pytest.approx(2.0)
    assert len(recorder.progress) == pushed + sum(tick.time_s <= 2.0 for tick in flight_log.ticks)  # again from the very start
    link.set_paused(False)
    wall.now_s += 1.0
    link.advance()
    assert link.position_s == pytest.approx(3.0)
    link.seek(1e9)
    assert link.at_end and link.position_s == link.end_s
    with pytest.raises(ReplayError, match="speed 0"):
        link.set_speed(0)
    with pytest.raises(ReplayError, match="finite"):
        link.seek(float("nan"))


async def test_commands_are_refused_with_a_reason(flight_log: FlightLog) -> None:
    result = await ReplayLink(flight_log).submit(OperatorCommand.land_all())
    assert not result.accepted and result.reason == READ_ONLY_REASON


async def test_the_ui_shows_the_replay_and_its_keys_pause_seek_and_change_speed(flight_log: FlightLog) -> None:
    wall = FakeWall()
    link = ReplayLink(flight_log, paused=True, wall_clock=wall)
    app = ReplayApp(link)
    async with app.run_test(size=(100, 30)) as pilot:
        await pilot.press("right")
        assert link.position_s == pytest.approx(link.start_s + 5.0)
        assert app.view.progress is not None and app.view.progress.time_s <= link.position_s
        assert all(state.flight_state is not FlightState.UNKNOWN for state in app.view.states.values())
        await pilot.press("plus", "plus")
        assert link.speed == 4.0
        await pilot.press("space")
        assert not link.paused
        wall.now_s += 1.0
        app.advance_replay()
        assert link.position_s == pytest.approx(link.start_s + 9.0)
        await pilot.press("left", "left")
        assert link.position_s == pytest.approx(max(link.start_s, link.start_s + 9.0 - 10.0))
        assert app.view.progress is None or app.view.progress.time_s <= link.position_s
        await pilot.press("p")  # the console's pause key pauses the replay
        assert link.paused
        await pilot.press("l")
        assert app._notice == f"refused: {READ_ONLY_REASON}"
        await pilot.press("q")
    assert app.return_value is None


def test_replay_of_a_missing_log_or_a_bad_speed_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["replay", str(tmp_path / "nope.mcap")]) == 2
    assert "file not found" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stopped:
        main(["replay", str(tmp_path / "nope.mcap"), "--speed", "0"])
    assert stopped.value.code == 2
    assert "speed 0.0: must be a number within" in capsys.readouterr().err
