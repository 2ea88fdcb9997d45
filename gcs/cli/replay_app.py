"""The operator UI over a :class:`~gcs.log.replay.ReplayLink`: the same screen, with keys to pause, seek and change speed.

Loaded only by ``flysafe replay`` (it imports Textual).
"""

from __future__ import annotations

from typing import ClassVar

from textual.binding import Binding, BindingType

from gcs.log.replay import MAX_SPEED, MIN_SPEED, ReplayLink
from gcs.tui.app import OperatorApp
from gcs.tui.logging_capture import capture_logging
from gcs.tui.view import OperatorView

ADVANCE_HZ = 20.0
SEEK_STEP_S = 5.0
SEEK_JUMP_S = 30.0


class ReplayApp(OperatorApp):
    """A flight log played in the operator UI; read-only (the flying keys are refused with a reason)."""

    TITLE = "FlySafe GCS replay"
    BINDINGS: ClassVar[list[BindingType]] = [
        *OperatorApp.BINDINGS,
        Binding("space", "toggle_pause", "pause/play"),  # p (the console's pause key) pauses the replay too
        Binding("right", "seek(5)", f"+{SEEK_STEP_S:g} s"),
        Binding("left", "seek(-5)", f"-{SEEK_STEP_S:g} s"),
        Binding("shift+right,pagedown", "seek(30)", f"+{SEEK_JUMP_S:g} s", show=False),
        Binding("shift+left,pageup", "seek(-30)", f"-{SEEK_JUMP_S:g} s", show=False),
        Binding("home", "seek_start", "start", show=False),
        Binding("end", "seek_end", "end", show=False),
        Binding("plus,equals_sign,f", "faster", "faster"),
        Binding("minus,s", "slower", "slower"),
    ]

    def __init__(self, link: ReplayLink) -> None:
        super().__init__(link)
        self.replay = link
        self._stop_reset = link.on_reset(self._restart_view)

    def on_mount(self) -> None:
        super().on_mount()
        self.set_interval(1.0 / ADVANCE_HZ, self.advance_replay)
        self._show_playback()

    def on_unmount(self) -> None:
        self._stop_reset()
        super().on_unmount()

    def advance_replay(self) -> None:
        self.replay.advance()
        self._show_playback()

    def _show_playback(self) -> None:
        replay = self.replay
        state = "PAUSED" if replay.paused else ("at the end" if replay.at_end else f"{replay.speed:g}x")
        if not self._notice.startswith("refused"):
            self._notice = f"replay {state}, t={replay.position_s:.1f} of {replay.end_s:.1f} s"

    def _restart_view(self) -> None:
        """A seek back: the log is pushed again from its start, into a fresh view (log lines included)."""
        self.view.detach()
        self.view = OperatorView(self.description.vehicle_ids, goals_m=self.description.goals_m)
        self.view.attach(self.replay)
        if self.is_running:
            self._restore_logging()
            self._restore_logging = capture_logging(self.view, self.replay.now_s)
        self._drawn_version = -1
        self._drawn_log = (-1, -1)

    def _after_key(self) -> None:
        self._notice = ""
        self._show_playback()
        self.refresh_view(everything=True)

    async def action_toggle_pause(self) -> None:
        """Pause or play the replay (in a live console this key pauses the search)."""
        self.replay.toggle_pause()
        self._after_key()

    def action_seek(self, offset_s: float) -> None:
        self.replay.seek_by(float(offset_s))
        self._after_key()

    def action_seek_start(self) -> None:
        self.replay.seek(self.replay.start_s)
        self._after_key()

    def action_seek_end(self) -> None:
        self.replay.seek(self.replay.end_s)
        self._after_key()

    def action_faster(self) -> None:
        self.replay.set_speed(min(MAX_SPEED, self.replay.speed * 2))
        self._after_key()

    def action_slower(self) -> None:
        self.replay.set_speed(max(MIN_SPEED, self.replay.speed / 2))
        self._after_key()
