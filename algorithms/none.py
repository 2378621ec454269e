"""The no-cue reference (SPEC 11.2): the flap stays at its neutral angle.

Its sensed error is the vehicle's sensed pressure itself, so ``sensed_nrmse = 1``
exactly: the reference every row is read against (below 1 the seat helps, above it the
seat makes the cue worse than no cue at all).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from benchmark import CueingAlgorithm

__all__ = ["NoCue"]


class NoCue(CueingAlgorithm):
    """No cue: the flap holds its neutral angle (the reference row, ``sensed_nrmse = 1``)."""

    reference: ClassVar[bool] = True

    def step(self, demand: float, future: np.ndarray | None = None) -> float:
        return 0.0
