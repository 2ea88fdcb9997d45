"""Link health of one vehicle: packet loss from MAVLink sequence numbers, and RADIO_STATUS.

Every MAVLink frame carries an 8-bit sequence number, counted per sender
(system, component). A forward jump of ``d`` (modulo 256) means ``d - 1``
frames never arrived. The cases a uint8 counter makes ambiguous:

- ``d == 0`` is a duplicate: counted, never a loss, never a new last.
- ``d > MAX_FORWARD_GAP`` (128) is a frame from behind (late, or a
  duplicate of an older frame), not 200-odd losses: it counts as received
  and leaves the last sequence alone. If :data:`RESTART_RUN` such frames
  in a row follow each other in order, the sender has restarted (its
  counter began again) and the count starts afresh from them.
- After :data:`RESYNC_AFTER_S` of silence from a sender the count starts
  afresh: the outage is the heartbeat watchdog's to report (link LOST),
  and how many frames went by meanwhile cannot be told from 8 bits.

Window: the loss fraction is over the last :data:`WINDOW_S` (2 s) of GCS
clock, in arrival time: ``lost / (received + lost)`` of the frames whose
arrival (or whose gap's discovery) falls in the window. At the SITL's
default rates (~50 frames/s from a PX4) that is about 100 frames, so one
lost frame moves the estimate by 1 %. Before the first frame the loss is
unknown (NaN); an empty window after traffic means nothing got through
(loss 1).

Radio: a SiK-style telemetry radio injects RADIO_STATUS (by convention
from system 51, component 68) into the vehicle's stream; it describes the
radio link, so it counts for every vehicle behind that link. Its signal
quality is the fade margin, ``rssi - noise`` at each end (SiK units of about
0.5 dB; the worse end counts; 255 means unknown), over
:data:`GOOD_MARGIN` (38 units, about 20 dB: a margin that rides out fades),
capped at 1; without a noise figure, rssi alone over 254. It is lowered by
the share of radio receive errors among the frames of the window
(``rxerrors`` is a running count). A RADIO_STATUS older than
:data:`RADIO_STALE_S` is ignored. The link quality is
``min(1 - packet_loss, radio quality)``.
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass

WINDOW_S = 2.0
MAX_FORWARD_GAP = 128
RESTART_RUN = 3
RESYNC_AFTER_S = 1.0
RADIO_STALE_S = 5.0
RSSI_UNKNOWN = 255
RSSI_MAX = 254
GOOD_MARGIN = 38


class SeqOutcome(enum.Enum):
    """What one frame's sequence number said."""

    FIRST = "first"  # the first frame of a sender (or after a resync)
    IN_ORDER = "in_order"
    GAP = "gap"  # frames before it were lost
    DUPLICATE = "duplicate"
    LATE = "late"  # from behind the last one
    RESTART = "restart"  # the sender's counter began again


class SequenceCounter:
    """The sequence numbers of one sender: each frame's outcome and how many were lost."""

    def __init__(self) -> None:
        self.last_seq: int | None = None
        self.last_time_s = -math.inf
        self.lost_total = 0
        self.received = 0
        self.duplicates = 0
        self.late = 0
        self.restarts = 0
        self._behind: list[int] = []

    def observe(self, seq: int, time_s: float) -> tuple[SeqOutcome, int]:
        """Record one frame; returns its outcome and the frames it shows lost."""
        seq = int(seq) & 0xFF
        self.received += 1
        last = self.last_seq
        silent_s = time_s - self.last_time_s
        self.last_time_s = time_s
        if last is None or silent_s > RESYNC_AFTER_S:
            self._resync(seq)
            return SeqOutcome.FIRST, 0
        forward = (seq - last) % 256
        if forward == 0:
            self.duplicates += 1
            return SeqOutcome.DUPLICATE, 0
        if forward <= MAX_FORWARD_GAP:
            self._resync(seq)
            if forward == 1:
                return SeqOutcome.IN_ORDER, 0
            self.lost_total += forward - 1
            return SeqOutcome.GAP, forward - 1
        behind = self._behind
        if behind and (seq - behind[-1]) % 256 != 1:
            behind.clear()
        behind.append(seq)
        if len(behind) >= RESTART_RUN:
            self.restarts += 1
            self._resync(seq)
            return SeqOutcome.RESTART, 0
        self.late += 1
        return SeqOutcome.LATE, 0

    def _resync(self, seq: int) -> None:
        self.last_seq = seq
        self._behind = []


@dataclass(frozen=True)
class RadioReading:
    """One RADIO_STATUS, as received."""

    time_s: float
    rssi: int
    remrssi: int
    rxerrors: int
    fixed: int
    noise: int = RSSI_UNKNOWN
    remnoise: int = RSSI_UNKNOWN

    @property
    def signal_quality(self) -> float:
        """The worse end's fade margin over GOOD_MARGIN, capped at 1 (module docstring); NaN if unknown."""
        qualities = []
        for rssi, noise in ((self.rssi, self.noise), (self.remrssi, self.remnoise)):
            if rssi == RSSI_UNKNOWN:
                continue
            if noise == RSSI_UNKNOWN:
                qualities.append(rssi / RSSI_MAX)
            else:
                qualities.append(min(max(rssi - noise, 0) / GOOD_MARGIN, 1.0))
        return min(qualities) if qualities else math.nan


class LinkHealth:
    """Packet loss and link quality of one vehicle (all its components), and of its radio."""

    def __init__(self, window_s: float = WINDOW_S) -> None:
        self.window_s = window_s
        self._counters: dict[int, SequenceCounter] = {}
        self._window: collections.deque[tuple[float, int, int]] = collections.deque()
        self._received = 0
        self._lost = 0
        self._seen = False
        self.lost_total = 0
        self.radio: RadioReading | None = None
        self._radio_errors: collections.deque[tuple[float, int]] = collections.deque()
        self._radio_error_sum = 0

    def observe(self, component_id: int, seq: int, time_s: float) -> SeqOutcome:
        """One frame from the vehicle's ``component_id`` arrived at ``time_s``."""
        counter = self._counters.get(component_id)
        if counter is None:
            counter = self._counters[component_id] = SequenceCounter()
        outcome, lost = counter.observe(seq, time_s)
        self._seen = True
        self.lost_total += lost
        self._window.append((time_s, 1, lost))
        self._received += 1
        self._lost += lost
        self._prune(time_s)
        return outcome

    def observe_radio(self, reading: RadioReading) -> None:
        """A RADIO_STATUS: the new receive errors since the previous one go into the window."""
        previous = self.radio
        if previous is not None:
            new_errors = (reading.rxerrors - previous.rxerrors) % 65536
            if new_errors and new_errors < 32768:
                self._radio_errors.append((reading.time_s, new_errors))
                self._radio_error_sum += new_errors
        self.radio = reading
        self._prune(reading.time_s)

    def _prune(self, now_s: float) -> None:
        start_s = now_s - self.window_s
        window = self._window
        while window and window[0][0] < start_s:
            _, received, lost = window.popleft()
            self._received -= received
            self._lost -= lost
        errors = self._radio_errors
        while errors and errors[0][0] < start_s:
            self._radio_error_sum -= errors.popleft()[1]

    def packet_loss(self, now_s: float) -> float:
        """Fraction of the vehicle's frames lost over the window ending ``now_s`` (NaN: none yet)."""
        if not self._seen:
            return math.nan
        self._prune(now_s)
        total = self._received + self._lost
        return self._lost / total if total else 1.0

    def radio_quality(self, now_s: float) -> float:
        """The radio's quality (NaN: no fresh RADIO_STATUS)."""
        radio = self.radio
        if radio is None or now_s - radio.time_s > RADIO_STALE_S:
            return math.nan
        self._prune(now_s)
        signal = radio.signal_quality
        errors = self._radio_error_sum
        frames = self._received + errors
        error_share = errors / frames if frames else 0.0
        if math.isnan(signal):
            return 1.0 - error_share if errors else math.nan
        return signal * (1.0 - error_share)

    def link_quality(self, now_s: float) -> float:
        """``min(1 - packet_loss, radio quality)`` of the known ones; NaN if neither is known."""
        parts = [1.0 - self.packet_loss(now_s), self.radio_quality(now_s)]
        known = [part for part in parts if not math.isnan(part)]
        return min(known) if known else math.nan
