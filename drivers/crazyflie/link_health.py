"""How well a Crazyflie's link carries its telemetry: loss from log-block gaps, quality, counters.

Every log block the driver starts arrives at a fixed period, stamped by the
firmware with its clock in milliseconds (24 bits, wrapping after about
4.7 h). A timestamp further from the previous one than a period means
samples that never arrived: they are counted as :attr:`LinkCounter.LOST`,
and the fraction of the recent samples (the last :data:`WINDOW_SAMPLES` per
block) that were lost is the packet loss. On the radio cflib also reports a
link quality from the Crazyradio's retries (0..100 %); without it (UDP,
USB) the quality is one less the loss. No cflib here: plain numbers in,
numbers out.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

from drivers.state import LinkCounter

WINDOW_SAMPLES = 50
TIMESTAMP_WRAP_MS = 1 << 24
MAX_GAP_SAMPLES = 1000
"""A longer gap is not loss but a silence (the link was down) or a reboot: it starts over."""


class _BlockGaps:
    """The recent arrivals and gaps of one log block."""

    def __init__(self, period_ms: int) -> None:
        self.period_ms = period_ms
        self.last_ms: int | None = None
        self.recent: deque[tuple[int, int]] = deque(maxlen=WINDOW_SAMPLES)  # (received, lost) per arrival

    def arrived(self, timestamp_ms: int) -> int:
        """Note a sample; returns how many were lost before it."""
        lost = 0
        if self.last_ms is not None:
            step_ms = (timestamp_ms - self.last_ms) % TIMESTAMP_WRAP_MS
            periods = round(step_ms / self.period_ms)
            if 1 <= periods <= MAX_GAP_SAMPLES:
                lost = periods - 1
            elif periods > MAX_GAP_SAMPLES:
                self.recent.clear()
        self.last_ms = timestamp_ms
        self.recent.append((1, lost))
        return lost


class LinkHealth:
    """Packet loss, link quality and the link counters of one connection."""

    def __init__(self) -> None:
        self._blocks: dict[str, _BlockGaps] = {}
        self._counters = dict.fromkeys(LinkCounter, 0)
        self.radio_quality = math.nan

    def add_block(self, name: str, period_ms: int) -> None:
        """Watch log block ``name``, which the firmware sends every ``period_ms``."""
        if period_ms <= 0:
            raise ValueError(f"log block {name}: period_ms must be > 0, got {period_ms}")
        self._blocks[name] = _BlockGaps(period_ms)

    def sample(self, name: str, timestamp_ms: int) -> None:
        """A sample of block ``name`` stamped ``timestamp_ms`` by the firmware."""
        block = self._blocks.get(name)
        if block is not None:
            self._counters[LinkCounter.LOST] += block.arrived(int(timestamp_ms))

    def count(self, counter: LinkCounter, amount: int = 1) -> None:
        self._counters[counter] += amount

    def radio(self, quality_percent: float) -> None:
        """cflib's radio link quality (0..100 %, from the Crazyradio's retries)."""
        self.radio_quality = min(max(float(quality_percent) / 100.0, 0.0), 1.0)

    @property
    def packet_loss(self) -> float:
        """Fraction of the recent log samples lost; NaN before any arrived."""
        received = lost = 0
        for block in self._blocks.values():
            for got, missed in block.recent:
                received += got
                lost += missed
        return lost / (received + lost) if received else math.nan

    @property
    def link_quality(self) -> float:
        """The radio's quality when cflib reports one, else one less the packet loss."""
        if math.isfinite(self.radio_quality):
            return self.radio_quality
        loss = self.packet_loss
        return 1.0 - loss if math.isfinite(loss) else math.nan

    @property
    def counters(self) -> Mapping[LinkCounter, int]:
        return dict(self._counters)
