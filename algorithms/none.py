"""The no-cue reference (SPEC 11.2): the flaps hold their neutral angle.

Its sensed error is the vehicle's sensed pressure itself, so each pathway scores 1
exactly where the vehicle's content is above its just-noticeable floor (SPEC 12.2): the
reference every row is read against (below 1 the seat helps, above it the seat makes the
cue worse than no cue at all). With a preload (SPEC 11.6) it holds the
preload; on the four-flap seat it holds all four flaps there.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from cueing_bench.model.seat import CHANNELS, FLAP_NAMES
from cueing_bench.sim.algorithm import CueingAlgorithm

__all__ = ["NoCue"]


class NoCue(CueingAlgorithm):
    """No cue: every flap holds its neutral angle (the preload; the reference row,
    ``cue_nrmse = 1`` where the record has more than one just-noticeable event)."""

    reference: ClassVar[bool] = True
    channels: ClassVar[tuple[str, ...]] = CHANNELS

    def setup(self) -> None:
        self._neutral = float(self.problem.neutral_rad)
        self._flaps = np.full(len(FLAP_NAMES), self._neutral)
        self._seat = self.problem.seat is not None

    def step(self, demand: Any, future: np.ndarray | None = None) -> Any:
        if self._seat:
            return self._flaps
        return self._neutral
