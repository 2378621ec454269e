"""What several studies share: one scored closed loop, and a pool of them.

Imported by the study scripts (``python studies/<name>.py`` puts this folder on the path).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import pandas as pd
from cueing_bench import CueingAlgorithm, CueingProblem, simulate
from cueing_bench.data.dataset import Dataset
from cueing_bench.scoring.metrics import score

__all__ = ["run_tasks", "scored_closed_loop"]


def scored_closed_loop(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset
                       ) -> tuple[pd.DataFrame, dict[str, Any]]:
    """``simulate`` one row and score it as the harness scores a row: the frame and the
    metrics record."""
    frame = simulate(problem, algorithm, dataset)
    row = score(frame, problem.describe(), kind=dataset.kind, step_time_s=dataset.step_time_s,
                step_time_ns=frame.attrs["step_time_ns"])
    return frame, row


def run_tasks(fn: Callable[..., dict[str, Any]], tasks: Sequence[tuple[Any, ...]], jobs: int
              ) -> tuple[list[dict[str, Any]], float]:
    """``fn(*task)`` for every task on ``jobs`` processes, in order; the records and the
    wall time [s]."""
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        rows = list(pool.map(fn, *zip(*tasks, strict=True), chunksize=4))
    return rows, time.perf_counter() - t0
