"""The state history that a model-based algorithm keeps for the measured feedback.

SPEC 11.1: the drive's position feedback describes the flap at the end of the last
completed servo segment, ``age`` control periods before the step. An algorithm that
predicts with a model corrects its history at that time and brings the state forward with
the inputs it issued since. :class:`FeedbackHistory` is that history, one ring of
:data:`HISTORY_PERIODS` rows per channel, with the pending feedback sample, the reset, the
rule that says whether a sample is still in the ring, and the replay. The MPCs (linear,
MIMO, nonlinear) use it; the linear filters keep the same length of history
(:class:`~cueing_bench.model.filters.LeadFilter`).

A row holds what the owner stores for one period ``i``: the model state ``x_i`` at
``t_i`` in its first ``n_state`` entries, then whatever the model needs to step from
``t_i`` to ``t_(i+1)`` (the input over the period, a constant 1 for affine maps).
Preallocated arrays only: nothing is allocated per step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

__all__ = ["HISTORY_PERIODS", "FeedbackHistory", "sample_period"]

#: Periods of state/input history kept (the oldest feedback sample a model can use).
HISTORY_PERIODS = 64

Array = NDArray[np.float64]


def sample_period(k: int, age_periods: float) -> int:
    """The period ``s = k - age`` whose start a feedback sample of this age describes at
    step ``k``, or -1 when the row ``s - 1`` its correction needs has left the ring (or
    ``s < 1``, or the age is not a number). The rule of :meth:`FeedbackHistory.take`;
    compiled kernels compile this same function."""
    if not 0.0 <= age_periods <= HISTORY_PERIODS:  # older than the ring (or NaN): none
        return -1
    s = k - round(age_periods)
    if s < 1 or s <= k - HISTORY_PERIODS + 1:  # x_(s-1) must still be in the ring
        return -1
    return s


class FeedbackHistory:
    """Rings of the last :data:`HISTORY_PERIODS` rows of each channel's model history.

    Parameters
    ----------
    width : int
        Entries per row.
    n_state : int
        The first ``n_state`` entries of a row are the model state ``x_i``.
    channels : int
        Independent histories (one per channel of a MIMO model).

    Attributes
    ----------
    data : ndarray, shape (channels, HISTORY_PERIODS, width)
        All rows.
    rows, states : list of list of ndarray
        ``rows[c][i]`` is row slot ``i`` of channel ``c`` and ``states[c][i]`` its first
        ``n_state`` entries (views, bound once).
    pending_age : float
        Age [control periods] of the feedback sample not yet applied, -1 for none.
    """

    __slots__ = ("data", "n_state", "pending_age", "rows", "states")

    def __init__(self, width: int, n_state: int, channels: int = 1) -> None:
        H = HISTORY_PERIODS
        self.n_state = n_state
        self.data = np.zeros((channels, H, width))
        self.rows = [[self.data[c, i] for i in range(H)] for c in range(channels)]
        self.states = [[self.data[c, i, :n_state] for i in range(H)] for c in range(channels)]
        self.pending_age = -1.0

    def reset(self, columns: slice = slice(None)) -> None:
        """Zero the given columns of every row (default all) and drop a pending sample."""
        self.data[:, :, columns] = 0.0
        self.pending_age = -1.0

    def hold(self, age_periods: float) -> None:
        """Keep a feedback sample of this age until the next step applies it."""
        self.pending_age = age_periods

    def take(self, k: int) -> int | None:
        """The period ``s = k - age`` whose start the pending sample describes, or None
        (no sample, or the row ``s - 1`` its correction needs has left the ring); the
        sample is consumed either way."""
        if self.pending_age < 0.0:
            return None
        s = sample_period(k, self.pending_age)
        self.pending_age = -1.0
        return None if s < 0 else s

    def __getstate__(self) -> dict[str, object]:
        return {"data": self.data, "n_state": self.n_state, "pending_age": self.pending_age}

    def __setstate__(self, state: dict[str, object]) -> None:
        """A copy's row views are views of its own data (not copies of the original's)."""
        data = state["data"]
        assert isinstance(data, np.ndarray)
        self.data = data
        self.n_state = int(state["n_state"])  # type: ignore[call-overload]
        self.pending_age = float(state["pending_age"])  # type: ignore[arg-type]
        ch, H, n = data.shape[0], data.shape[1], self.n_state
        self.rows = [[data[c, i] for i in range(H)] for c in range(ch)]
        self.states = [[data[c, i, :n] for i in range(H)] for c in range(ch)]

    def replay(self, c: int, s: int, k: int, theta_rad: float, i_theta: int, i_keep: int,
               advance: Callable[[Array, Array], object]) -> None:
        """Recompute ``x_s .. x_k`` of channel ``c`` from ``x_(s-1)`` after its row was
        corrected, with the inputs stored since.

        ``advance(row_j, out)`` writes ``x_(j+1)`` into ``out`` from row ``j`` (e.g.
        ``functools.partial(numpy.dot, A)`` for ``x_(j+1) = A row_j``). Entry ``i_keep`` of
        each recomputed state (the demand that step saw) is kept as it was, and the angle
        entry ``i_theta`` of ``x_s`` is set to the measured ``theta_rad`` exactly, whatever
        the round-off.
        """
        H = HISTORY_PERIODS
        rows, states = self.rows[c], self.states[c]
        for j in range(s - 1, k):
            nxt = states[(j + 1) % H]
            kept = nxt.item(i_keep)
            advance(rows[j % H], nxt)
            nxt[i_keep] = kept
            if j == s - 1:
                nxt[i_theta] = theta_rad
