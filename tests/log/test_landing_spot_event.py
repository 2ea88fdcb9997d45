"""The landing_spot_moved event: into the flight log and back, and onto the operator's log."""

from gcs.events import LandingSpotMoved
from gcs.log.event_records import event_from_record
from gcs.safety.landing_spots import SpotReason
from gcs.tui.view import Level, OperatorView

EVENT = LandingSpotMoved(
    12.5, "cf2", "landing spot not clear (grounded_vehicle): flying 0.45 m to (1.45, 1.00) m first", (1.0, 1.05), (1.45, 1.0),
    SpotReason.GROUNDED_VEHICLE,
)  # fmt: skip


def test_a_logged_landing_spot_move_reads_back_as_the_typed_event():
    record = EVENT.to_record()
    assert record["kind"] == "landing_spot_moved" and record["cause"] == "grounded_vehicle" and record["to_m"] == [1.45, 1.0]
    assert event_from_record(record) == EVENT


def test_the_operator_log_shows_every_move_as_its_own_warning_line():
    view = OperatorView(["cf1", "cf2"])
    view.on_event(EVENT)
    (line,) = view.lines
    assert (line.level, line.vehicle_id, line.text) == (Level.WARNING, "cf2", EVENT.reason)
