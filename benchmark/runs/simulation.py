"""One closed-loop run as a result object: :func:`simulate_result` (issue 26).

:func:`cueing_bench.simulate` returns the time-series frame (SPEC section 10); scoring it
takes the problem, the dataset's kind and step time and the step timings, all of which the
run already knows. :class:`SimulationResult` keeps them together, so that
``result.score()`` takes no argument and gives the metrics ``cuebench run`` records for
the same row (the row's counters included), and ``result.plot()`` draws the run.

"The same row" holds when the algorithm is built as a run builds it:
``build_algorithm(cls, problem.design_view(), **params)`` (the design view is the problem
itself unless ``design.*`` overrides are set; on a four-flap problem a single-channel
class is wrapped per channel). ``get_algorithm(name)(problem)`` is that on the
single-channel presets without design overrides (``default``, ``thesis``, ``flight``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from cueing_bench.scoring.metrics import score as _score
from cueing_bench.sim.loop import SETTLE_S, run_closed_loop

if TYPE_CHECKING:  # pragma: no cover
    from cueing_bench.data.dataset import Dataset
    from cueing_bench.model.problem import CueingProblem
    from cueing_bench.sim.algorithm import CueingAlgorithm
    from matplotlib.figure import Figure
    from numpy.typing import NDArray

__all__ = ["SimulationResult", "simulate_result"]

_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class SimulationResult:
    """One closed-loop run: its frame, the problem it ran on, and its counters.

    Attributes
    ----------
    frame : pandas.DataFrame
        The :func:`~cueing_bench.simulate` frame (one row per simulation sample).
    problem : dict
        ``CueingProblem.describe()`` of the simulated problem.
    algorithm : str
        The algorithm's registry name (or its class name).
    dataset, kind : str
        The dataset's name and kind (``step`` enables the step metrics).
    step_time_s : float or None
        Step time of a step dataset [s].
    step_time_ns : ndarray of int64
        Wall time of each control step (``observe()`` + ``step()``) [ns].
    n_steps, command_violation_count, solver_failure_count : int
        Control steps, steps whose command left the angle limits, steps whose solver
        failed.
    """

    frame: pd.DataFrame
    problem: dict[str, Any]
    algorithm: str
    dataset: str
    kind: str
    step_time_s: float | None
    step_time_ns: NDArray[np.int64] = field(repr=False)
    n_steps: int
    command_violation_count: int
    solver_failure_count: int

    @property
    def counters(self) -> dict[str, int]:
        """``n_steps``, ``command_violation_count`` and ``solver_failure_count``."""
        return {"n_steps": self.n_steps,
                "command_violation_count": self.command_violation_count,
                "solver_failure_count": self.solver_failure_count}

    @property
    def step_time_median_us(self) -> float:
        """Median wall time of one control step [us]."""
        return float(np.median(self.step_time_ns)) / 1e3 if self.step_time_ns.size else math.nan

    def score(self) -> dict[str, Any]:
        """Every metric of this run, as ``cuebench run`` records them for the same row
        (:func:`cueing_bench.scoring.metrics.score` with this run's problem, kind, step
        time and step timings; the counters as the row's)."""
        row = _score(self.frame, self.problem, kind=self.kind, step_time_s=self.step_time_s,
                     step_time_ns=self.step_time_ns)
        row["command_violation_count"] = self.command_violation_count
        row["solver_failure_count"] = self.solver_failure_count
        return row

    def plot(self, path: Any = None) -> Figure:
        """Draw the run: the heave demand, the vehicle's and the seat's sensed pressure
        (normalised to the vehicle's peak) and the flap angle with its limit.

        Parameters
        ----------
        path : str or Path, optional
            Also save the figure there (the format from the suffix).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from matplotlib.figure import Figure

        f = self.frame
        t = f["t_s"].to_numpy()
        fig = Figure(figsize=(7.5, 6.4), layout="constrained")
        ax = fig.subplots(3, 1, sharex=True)
        ax[0].plot(t, f["demand_mps2"], "k", lw=1.1)
        ax[0].set(ylabel="demand [m/s^2]",
                  title=f"{self.algorithm} on {self.dataset}")
        peak = float(np.max(np.abs(f["sensed_vehicle"].to_numpy()), initial=0.0)) or 1.0
        ax[1].plot(t, f["sensed_vehicle"] / peak, "k--", lw=1.2, label="vehicle (target)")
        ax[1].plot(t, f["sensed_seat"] / peak, color="C0", lw=1.1, label="seat")
        ax[1].set(ylabel="sensed / max |vehicle| [-]")
        ax[1].legend(loc="best")
        ax[2].plot(t, f["theta_rad"] * _DEG, color="C0", lw=1.1, label="flap angle")
        theta_max = self.problem.get("theta_max_rad")
        if isinstance(theta_max, (int, float)) and math.isfinite(theta_max):
            ax[2].axhline(theta_max * _DEG, color="red", lw=0.8, ls=":", label="angle limit")
        ax[2].set(xlabel="time [s]", ylabel="flap angle [deg]")
        ax[2].legend(loc="best")
        if path is not None:
            fig.savefig(path)
        return fig


def simulate_result(problem: CueingProblem, algorithm: CueingAlgorithm, dataset: Dataset,
                    *, reset: bool = True, budget_s: float | None = None,
                    settle_s: float = SETTLE_S) -> SimulationResult:
    """Run ``algorithm`` in closed loop with the plant on ``dataset`` and keep what
    scoring and plotting need (:func:`~cueing_bench.simulate` returns the frame only).

    Parameters
    ----------
    problem : CueingProblem
        The problem the plant is simulated on.
    algorithm : CueingAlgorithm
        A constructed algorithm (``get_algorithm(name)(problem, **params)``).
    dataset : Dataset
        The demand (``load_dataset(name)``).
    reset : bool
        Call ``algorithm.reset()`` first (default).
    budget_s : float, optional
        Wall-time budget of the run [s] (``RowTimeoutError`` beyond it).
    settle_s : float
        Settling time before the record starts [s] (SPEC 12.3).

    Returns
    -------
    SimulationResult
        ``.frame``, ``.score()``, ``.plot()`` and the counters.

    Examples
    --------
    >>> from cueing_bench import CueingProblem, get_algorithm, load_dataset, simulate_result
    >>> problem = CueingProblem.from_preset("default")
    >>> res = simulate_result(problem, get_algorithm("lqr")(problem), load_dataset("thesis_step"))
    >>> res.score()["cue_nrmse"]  # doctest: +SKIP
    """
    sim = run_closed_loop(problem, algorithm, dataset, reset=reset, budget_s=budget_s,
                          settle_s=settle_s)
    name = getattr(algorithm, "name", None) or type(algorithm).__name__
    return SimulationResult(
        frame=sim.frame, problem=sim.problem, algorithm=str(name), dataset=sim.dataset,
        kind=sim.kind, step_time_s=sim.step_time_s, step_time_ns=sim.step_time_ns,
        n_steps=sim.n_steps, command_violation_count=sim.command_violation_count,
        solver_failure_count=sim.solver_failure_count)
