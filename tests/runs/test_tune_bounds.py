"""tune.md flags a tuned value at the edge of its range (SPEC 12.4)."""

from __future__ import annotations

import math

from cueing_bench.runs.tune import at_bound
from cueing_bench.sim.algorithm import Tunable


def test_linear_range_edges() -> None:
    space = Tunable(0.0, 2.0)
    assert at_bound(0.03, space)          # 1.5 % of the range from the low bound
    assert at_bound(1.97, space)
    assert not at_bound(0.05, space)      # 2.5 %
    assert not at_bound(1.0, space)


def test_log_range_is_measured_in_log_space() -> None:
    space = Tunable(0.5, 200.0, log=True)
    span = math.log(200.0 / 0.5)
    near = 200.0 * math.exp(-0.01 * span)   # 1 % below the top in log space
    mid_linear = 0.97 * 200.0                # 3 % below in linear terms, 0.5 % in log
    assert at_bound(near, space)
    assert at_bound(mid_linear, space)
    assert not at_bound(200.0 * math.exp(-0.05 * span), space)
    # the tuned classical filter of the issue: omega 182 of [0.5, 200] sits at 98.4 % of
    # the log range (zeta 16.3 of [0.2, 20] at 95.6 %: not flagged at 2 %)
    assert at_bound(182.0, space)
    assert not at_bound(16.3, Tunable(0.2, 20.0, log=True))


def test_choices_are_never_flagged() -> None:
    assert not at_bound(True, Tunable(choices=(False, True)))
