"""``check_algorithm``: does an algorithm class keep the interface contract?

Gymnasium's ``check_env`` for cueing algorithms (SPEC sections 5 and 11.1). Plugin authors
run it (``cuebench check my_pkg.mod:MyAlgo``) before submitting rows; the test suite runs
it over every registered algorithm. Each rule is a small function that returns the
problems it found; :func:`check_algorithm` runs them all and reports every failure.

Rules
-----
``constructs``
    It builds on every preset with its defaults.
``rejects_unknown_parameters``
    An unknown keyword parameter raises :class:`~cueing_bench.errors.ConfigError`.
``documents_parameters``
    Every key of ``defaults`` is named in the class docstring (or a base class's).
``finite_commands``
    ``step()`` returns a finite real number on a step and a sine demand, with the
    harness's feedback samples.
``deterministic``
    Two runs (after ``reset()``, and on a fresh instance) give the same commands bit for
    bit.
``json_design``
    ``design()`` returns a dict that ``json.dumps`` accepts as it is.
``problem_untouched``
    Construction and runs leave the problem it was given unchanged.
``feedback_interface``
    ``observe(theta_rad, velocity_radps, age_periods)`` accepts the harness's samples,
    also with an older sample (``feedback_delay_periods = 2``), and returns None.
``within_limits``
    No command leaves the flap's (every flap's) angle limits, also with
    ``preload_deg = 4`` (an algorithm that refuses the preload with a
    :class:`~cueing_bench.errors.ConfigError` is listed as skipped there).
``lateral_both_ways``
    On ``four_flap`` the lateral command (half the difference of the two pan flaps)
    does not sit flat at its lowest or highest value for more than 20 % of a lateral
    sine (or never moves): a lateral cue of either sign is given (a clip to
    ``[0, theta_max]`` on the lateral channel holds it at 0 through the negative half).
``fits_control_period``
    The median wall time of ``observe()`` + ``step()`` (over :data:`TIMING_STEPS` steps
    of a step demand, after :data:`TIMING_WARMUP_STEPS` untimed ones) is within the
    control period on every preset it checks; above half the period it passes with a
    warning naming the measured time. It runs right after ``constructs``.

The whole check has a time limit (``time_limit_s``, default :data:`TIME_LIMIT_S`): every
closed loop runs with the time left as its budget, and when it runs out the rule that was
running fails with the time it took and the remaining rules are listed as not run. When
the time rule fails, the rules that run closed loops (:data:`LOOP_RULES`) are listed as
not run: at that speed they would take longer than real time.
Closed loops here run without SPEC 12.1's phase 2 (:data:`CHECK_SETTLE_S` = 0): every
command from ``reset()`` on is checked.

On ``four_flap`` the algorithm is built as the harness builds it: itself when its
``channels`` are all three, else one instance per channel
(:class:`cueing_bench.sim.per_channel.PerChannel`); a class that declares ``per_channel = False``
is skipped there (listed in :attr:`CheckReport.skipped`, not a failure).
"""

from __future__ import annotations

import inspect
import json
import math
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from cueing_bench.data.dataset import Dataset
from cueing_bench.errors import AlgorithmError, ConfigError, RowTimeoutError
from cueing_bench.model.overrides import PRESETS
from cueing_bench.model.problem import CueingProblem
from cueing_bench.model.seat import FLAP_NAMES, flap_column
from cueing_bench.sim.algorithm import CueingAlgorithm
from cueing_bench.sim.loop import run_closed_loop
from cueing_bench.sim.per_channel import ChannelSupportError, build_algorithm
from cueing_bench.units import G0_MPS2

__all__ = ["CHECK_SETTLE_S", "RULES", "TIME_LIMIT_S", "TIMING_STEPS", "TIMING_WARMUP_STEPS",
           "AlgorithmCheckError", "CheckReport", "check_algorithm"]

#: Default time limit [s] of one ``check_algorithm`` call (the built-in mpc_osqp, the
#: slowest linear MPC, takes about 80 s on an idle 2-core machine).
TIME_LIMIT_S = 300.0
#: Warm-up [s] of the check's closed loops: none, so that every command after
#: ``reset()`` is checked (the harness's 5 s warm-up calls ``step()`` the same way).
CHECK_SETTLE_S = 0.0
#: Timed steps of the time rule, and untimed steps before them (caches, first calls).
TIMING_STEPS = 50
TIMING_WARMUP_STEPS = 10
#: Above this fraction of the control period the time rule warns.
TIME_WARN_FRAC = 0.5


class AlgorithmCheckError(AlgorithmError):
    """An algorithm broke one or more rules of the contract (all are listed)."""


@dataclass
class CheckReport:
    """Outcome of :func:`check_algorithm`: ``failures`` maps rule -> list of problems."""

    algorithm: str
    failures: dict[str, list[str]] = field(default_factory=dict)
    passed: list[str] = field(default_factory=list)
    skipped: dict[str, str] = field(default_factory=dict)
    warnings: dict[str, list[str]] = field(default_factory=dict)
    not_run: dict[str, str] = field(default_factory=dict)
    elapsed_s: dict[str, float] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failures

    def summary(self) -> str:
        """One line per failed rule (or ``OK``), then one per warning."""
        if self.ok:
            lines = [f"{self.algorithm}: OK ({len(self.passed)} rules)"]
        else:
            lines = [f"{self.algorithm}: {rule}: {'; '.join(msgs)}"
                     for rule, msgs in self.failures.items()]
        lines += [f"{self.algorithm}: warning: {rule}: {'; '.join(msgs)}"
                  for rule, msgs in self.warnings.items()]
        return "\n".join(lines)

    def verbose(self) -> str:
        """Every rule with its result and time, the skipped presets and the warnings."""
        lines = []
        extra = [r for r in (*self.failures, *self.passed) if r not in RULES]
        for rule in (*RULES, *dict.fromkeys(extra)):
            t = self.elapsed_s.get(rule)
            took = f" ({t:.1f} s)" if t is not None else ""
            if rule in self.failures:
                lines.append(f"FAIL  {rule}{took}: {'; '.join(self.failures[rule])}")
            elif rule in self.passed:
                lines.append(f"PASS  {rule}{took}")
            elif rule in self.not_run:
                lines.append(f"----  {rule}: not run ({self.not_run[rule]})")
            else:
                lines.append(f"----  {rule}: not run (nothing built)")
            for w in self.warnings.get(rule, []):
                lines.append(f"      warning: {w}")
        lines += [f"SKIP  {what}: {why}" for what, why in self.skipped.items()]
        verdict = "OK" if self.ok else f"{len(self.failures)} rule(s) failed"
        n_rules = len(RULES) + len(dict.fromkeys(extra))
        lines.append(f"{self.algorithm}: {verdict} ({len(self.passed)} of {n_rules} "
                     f"rules passed, {sum(self.elapsed_s.values()):.1f} s)")
        return "\n".join(lines)


def _signals(problem: CueingProblem, duration_s: float) -> list[Dataset]:
    h = problem.sim_dt_s
    n = round(duration_s / h) + 1
    t = np.arange(n) * h
    step = np.where(t >= 0.2 * duration_s, 2.0, 0.0)
    sine = 2.0 * np.sin(2 * np.pi * 1.5 * t)
    if problem.seat is not None:  # every channel moves: surge step, lateral and heave sines
        f_step = np.column_stack([step, -0.5 * step, -(G0_MPS2 + step)])
        f_sine = np.column_stack([0.5 * sine, sine, -(G0_MPS2 + sine)])
        tt = np.asarray(t, dtype=np.float64)
        return [Dataset("check_step", tt, np.asarray(f_step, dtype=np.float64), kind="step",
                        step_time_s=0.2 * duration_s),
                Dataset("check_sine", tt, np.asarray(f_sine, dtype=np.float64))]
    return [Dataset.from_heave_demand("check_step", t, step, kind="step",
                                      step_time_s=0.2 * duration_s),
            Dataset.from_heave_demand("check_sine", t, sine)]


def _build(cls: type[CueingAlgorithm], prob: CueingProblem, **params: Any) -> CueingAlgorithm:
    """The algorithm as the harness builds it (per channel on the seat where it must)."""
    return build_algorithm(cls, prob.design_view(), **params)


class _TimeLimit(BaseException):
    """The check's time limit ran out inside a rule (a BaseException, so that the rules'
    own ``except Exception`` does not swallow it)."""


_DEADLINE: list[float] = []  # the running check's deadline (perf_counter), if any


def _budget_s() -> float | None:
    """The time left of the running check [s] (None: no limit); raises :class:`_TimeLimit`
    when it is gone."""
    if not _DEADLINE or math.isinf(_DEADLINE[-1]):
        return None
    budget = _DEADLINE[-1] - time.perf_counter()
    if budget <= 0:
        raise _TimeLimit
    return budget


def _loop(problem: CueingProblem, algo: CueingAlgorithm, ds: Dataset) -> Any:
    """One closed loop of the check, within the time left (raises :class:`_TimeLimit`)."""
    budget = _budget_s()
    try:
        return run_closed_loop(problem, algo, ds, budget_s=budget, settle_s=CHECK_SETTLE_S)
    except RowTimeoutError:
        raise _TimeLimit from None


def _commands(problem: CueingProblem, algo: CueingAlgorithm, ds: Dataset,
              res: Any = None) -> np.ndarray:
    """The commands of a closed loop (of ``res`` when given, else of a new run)."""
    res = _loop(problem, algo, ds) if res is None else res
    frame = res.frame
    cols = ([flap_column("theta_cmd", f, "rad") for f in FLAP_NAMES]
            if problem.seat is not None else ["theta_cmd_rad"])
    return frame[cols].to_numpy()[::problem.steps_per_control]


def _fingerprint(problem: CueingProblem) -> bytes:
    return pickle.dumps(problem)


class _Context:
    """What the rules share: the class, its problems and one instance per preset."""

    def __init__(self, cls: type[CueingAlgorithm], presets: tuple[str, ...],
                 duration_s: float) -> None:
        self.cls = cls
        self.presets = presets
        self.duration_s = duration_s
        self.instances: dict[str, tuple[CueingProblem, CueingAlgorithm]] = {}
        self.errors: dict[str, str] = {}
        self.skipped: dict[str, str] = {}
        self.warnings: dict[str, list[str]] = {}
        #: Closed loops of the per-preset instances, by (preset, signal): the rules that
        #: run the same instance on the same signal share one run (the harness resets
        #: the instance before each run, so a second one would be the same closed loop).
        self.runs: dict[tuple[str, str], Any] = {}
        for preset in presets:
            prob = CueingProblem.from_preset(preset)
            try:
                self.instances[preset] = (prob, _build(cls, prob))
            except ChannelSupportError as exc:  # declared: not a failure
                self.skipped[preset] = str(exc)
            except Exception as exc:
                self.errors[preset] = f"{type(exc).__name__}: {exc}"


    def instance_run(self, preset: str, ds: Dataset) -> Any:
        """The closed loop of ``preset``'s instance on ``ds`` (run once, then shared)."""
        key = (preset, ds.name)
        if key not in self.runs:
            prob, algo = self.instances[preset]
            self.runs[key] = _loop(prob, algo, ds)
        return self.runs[key]


def _constructs(ctx: _Context) -> list[str]:
    return [f"fails to build on preset {p!r} with its defaults ({e})"
            for p, e in ctx.errors.items()]


def _rejects_unknown(ctx: _Context) -> list[str]:
    prob = CueingProblem.from_preset("default")
    try:
        _build(ctx.cls, prob, __cuebench_no_such_parameter__=1)
    except ConfigError:
        return []
    except Exception as exc:
        return [f"an unknown parameter raised {type(exc).__name__}, not ConfigError"]
    return ["accepts an unknown parameter silently"]


def _documents(ctx: _Context) -> list[str]:
    docs = " ".join(inspect.getdoc(c) or "" for c in ctx.cls.__mro__
                    if issubclass(c, CueingAlgorithm))
    return [f"parameter {k!r} is not described in the docstring" for k in ctx.cls.defaults
            if k not in docs]


def _finite(ctx: _Context) -> list[str]:
    out = []
    for preset, (prob, algo) in ctx.instances.items():
        for ds in _signals(prob, ctx.duration_s):
            try:
                cmd = _commands(prob, algo, ds, ctx.instance_run(preset, ds))
            except AlgorithmError as exc:
                out.append(f"{preset}/{ds.name}: {exc}")
                continue
            if not np.all(np.isfinite(cmd)):
                out.append(f"{preset}/{ds.name}: non-finite command")
        algo.reset()
        if prob.seat is not None:
            seat_step: Any = algo.step  # the four-flap interface: arrays
            flaps = np.asarray(seat_step(np.zeros(3)), dtype=float)
            if flaps.shape != (4,) or not np.all(np.isfinite(flaps)):
                out.append(f"{preset}: step([0, 0, 0]) returned {flaps!r}, not 4 finite "
                           "flap angles")
            continue
        sample = algo.step(0.0)
        if isinstance(sample, bool) or not isinstance(sample, (int, float, np.floating)):
            out.append(f"{preset}: step() returned {type(sample).__name__}, not a float")
    return out


def _within_limits(ctx: _Context) -> list[str]:
    """The commands stay inside every flap's angle limits, also with a preload (SPEC 11.6:
    the preload is the neutral angle; commands outside are counted as violations)."""
    out = []
    for preset, (prob, algo) in ctx.instances.items():
        for label, problem, a in (("", prob, algo),
                                  (" with preload_deg = 4",
                                   CueingProblem.from_preset(preset, preload_deg=4.0), None)):
            try:
                try:
                    a = a if a is not None else _build(ctx.cls, problem)
                except (ConfigError, ChannelSupportError) as exc:  # a declared refusal
                    ctx.skipped[f"{preset}{label}"] = str(exc)
                    continue
                for ds in _signals(problem, ctx.duration_s):
                    res = (ctx.instance_run(preset, ds) if a is algo
                           else _loop(problem, a, ds))
                    if res.command_violation_count:
                        out.append(f"{preset}{label}/{ds.name}: {res.command_violation_count} "
                                   "commands outside the angle limits")
            except Exception as exc:
                out.append(f"{preset}{label}: {type(exc).__name__}: {exc}")
    return out


#: A lateral command that sits flat at its lowest (or highest) value for more than this
#: fraction of a lateral sine is clipped on one side (``lateral_both_ways``).
ONE_SIDED_FRAC = 0.2


def _lateral_both_ways(ctx: _Context) -> list[str]:
    """On the four-flap seat a lateral demand of either sign is cued: on the lateral sine
    the lateral command ``(theta_seat_left - theta_seat_right) / 2`` does not sit flat at
    its lowest or highest value for more than :data:`ONE_SIDED_FRAC` of the time (a clip
    to ``[0, theta_max]`` on the lateral channel holds it at 0 through every negative
    half-wave). A constant offset is allowed (the perception is blind to it), as is an
    algorithm that cues no lateral at all (a command that never moves)."""
    if "four_flap" not in ctx.instances:
        return []
    prob, algo = ctx.instances["four_flap"]
    ds = _signals(prob, ctx.duration_s)[1]
    try:
        cmd = _commands(prob, algo, ds, ctx.instance_run("four_flap", ds))
    except Exception as exc:
        return [f"four_flap: {type(exc).__name__}: {exc}"]
    left, right = FLAP_NAMES.index("seat_left"), FLAP_NAMES.index("seat_right")
    lateral = (cmd[:, left] - cmd[:, right]) / 2.0
    lateral = lateral[len(lateral) // 10:]  # after the start from rest
    span = float(np.ptp(lateral)) if lateral.size else 0.0
    if span <= 1e-9:
        return []
    tol = 1e-6 * span
    out = []
    for side, value in (("lowest", float(lateral.min())), ("highest", float(lateral.max()))):
        frac = float(np.mean(np.abs(lateral - value) <= tol))
        if frac > ONE_SIDED_FRAC:
            sign = "negative" if side == "lowest" else "positive"
            out.append(f"four_flap/{ds.name}: the lateral command sits flat at its {side} "
                       f"value ({value:.3g} rad) for {100 * frac:.0f} % of a lateral sine: "
                       f"{sign} lateral cues are lost (a clip to [0, theta_max] on the "
                       "lateral channel? It is signed: see docs/plugins.md)")
    return out


def _deterministic(ctx: _Context) -> list[str]:
    out = []
    for preset, (prob, algo) in ctx.instances.items():
        ds = _signals(prob, ctx.duration_s)[1]
        try:
            a = _commands(prob, algo, ds, ctx.instance_run(preset, ds))
            b = _commands(prob, algo, ds)  # a new run: reset() by the harness first
            c = _commands(prob, _build(ctx.cls, prob), ds)
        except Exception as exc:
            out.append(f"{preset}: {type(exc).__name__}: {exc}")
            continue
        if not np.array_equal(a, b, equal_nan=True):
            out.append(f"{preset}: a second run after reset() gives other commands")
        if not np.array_equal(a, c, equal_nan=True):
            out.append(f"{preset}: a fresh instance gives other commands")
    return out


def _json_design(ctx: _Context) -> list[str]:
    out = []
    for preset, (_, algo) in ctx.instances.items():
        try:
            d = algo.design()
        except Exception as exc:
            out.append(f"{preset}: design() raised {type(exc).__name__}: {exc}")
            continue
        if not isinstance(d, dict):
            out.append(f"{preset}: design() returned {type(d).__name__}, not a dict")
            continue
        try:
            json.dumps(d, allow_nan=True)
        except (TypeError, ValueError) as exc:
            out.append(f"{preset}: design() is not JSON-serialisable ({exc})")
    return out


def _problem_untouched(ctx: _Context) -> list[str]:
    out = []
    for preset in ctx.presets:
        prob = CueingProblem.from_preset(preset).design_view()
        before = _fingerprint(prob)
        try:
            algo = build_algorithm(ctx.cls, prob)
            _commands(prob, algo, _signals(prob, ctx.duration_s)[0])
        except Exception:
            continue  # reported by the other rules
        if _fingerprint(prob) != before:
            out.append(f"{preset}: the algorithm changed the problem it was given")
    return out


def _feedback(ctx: _Context) -> list[str]:
    out = []
    sig = inspect.signature(ctx.cls.observe)
    try:
        sig.bind(None, 0.0, 0.0, 0.0)
    except TypeError:
        return [f"observe{sig} does not take (theta_rad, velocity_radps, age_periods)"]
    for preset, (prob, algo) in ctx.instances.items():
        algo.reset()
        zero: Any = np.zeros(len(FLAP_NAMES)) if prob.seat is not None else 0.0
        try:
            returned: object = algo.observe(zero, zero, 0.0)  # type: ignore[func-returns-value]
            if returned is not None:
                out.append(f"{preset}: observe() returned a value (it must return None)")
        except Exception as exc:
            out.append(f"{preset}: observe() raised {type(exc).__name__}: {exc}")
    try:
        old = CueingProblem.from_preset("default", feedback_delay_periods=2)
        algo = _build(ctx.cls, old)
        cmd = _commands(old, algo, _signals(old, ctx.duration_s)[0])
        if not np.all(np.isfinite(cmd)):
            out.append("feedback_delay_periods = 2: non-finite command")
    except Exception as exc:
        out.append(f"feedback_delay_periods = 2: {type(exc).__name__}: {exc}")
    return out


def _fits_period(ctx: _Context) -> list[str]:
    """The median ``observe()`` + ``step()`` fits the control period (warns above half)."""
    out = []
    for preset, (prob, algo) in ctx.instances.items():
        n = TIMING_WARMUP_STEPS + TIMING_STEPS
        h = prob.sim_dt_s
        t = np.arange(n * prob.steps_per_control + 1, dtype=np.float64) * h
        if prob.seat is not None:
            f = np.zeros((t.size, 3))
            f[:, 2] = -(G0_MPS2 + 2.0)
            ds = Dataset("check_timing", t, f)
        else:
            ds = Dataset.from_heave_demand("check_timing", t, np.full(t.size, 2.0))
        try:
            res = _loop(prob, algo, ds)  # the time limit (_TimeLimit) passes through
        except Exception:  # a broken step(): the other rules report it, not the time rule
            continue
        med_us = float(np.median(res.step_time_ns[TIMING_WARMUP_STEPS:])) / 1e3
        period_us = prob.dt_s * 1e6
        text = (f"{preset}: median observe() + step() {med_us:.4g} us against the control "
                f"period {period_us:.4g} us")
        if med_us > period_us:
            out.append(text)
        elif med_us > TIME_WARN_FRAC * period_us:
            ctx.warnings.setdefault("fits_control_period", []).append(
                text + f" (above {100 * TIME_WARN_FRAC:g} %)")
    return out


#: The rules, in the order they run.
RULES: dict[str, Callable[[_Context], list[str]]] = {
    "constructs": _constructs,
    "fits_control_period": _fits_period,
    "rejects_unknown_parameters": _rejects_unknown,
    "documents_parameters": _documents,
    "finite_commands": _finite,
    "deterministic": _deterministic,
    "json_design": _json_design,
    "problem_untouched": _problem_untouched,
    "feedback_interface": _feedback,
    "within_limits": _within_limits,
    "lateral_both_ways": _lateral_both_ways,
}


#: The rules that run closed loops: not run when the time rule failed (they would take
#: longer than real time).
LOOP_RULES = frozenset({"finite_commands", "deterministic", "problem_untouched",
                        "feedback_interface", "within_limits", "lateral_both_ways"})


def check_algorithm(cls: type[CueingAlgorithm] | str, *, presets: tuple[str, ...] = PRESETS,
                    duration_s: float = 1.0, raise_on_failure: bool = True,
                    time_limit_s: float = TIME_LIMIT_S, timing: bool = True,
                    on_rule: Callable[[str], None] | None = None) -> CheckReport:
    """Check an algorithm class (or a registered name / ``module:Class``) against the
    interface contract (the rules of this module).

    Parameters
    ----------
    cls : type or str
        The class, or a name for :func:`cueing_bench.get_algorithm`.
    presets : tuple of str
        Presets to build it on (default all).
    duration_s : float
        Length [s] of the test signals.
    raise_on_failure : bool
        Raise :class:`AlgorithmCheckError` listing every failure (default), else return
        the report.
    time_limit_s : float
        Wall-time limit [s] of the whole check (default :data:`TIME_LIMIT_S`; ``inf``: none);
        the rule running when it is reached fails, the rest are listed as not run.
    timing : bool
        Run the time rule ``fits_control_period`` (default). False lists it as not run:
        for a test suite on a loaded machine, where a measured time is no unit test.
    on_rule : callable, optional
        Called with each rule's name before it runs (the CLI's child process notes it,
        :mod:`cueing_bench.sim.check_child`).

    Raises
    ------
    AlgorithmCheckError
        A rule failed (with ``raise_on_failure``).
    """
    if isinstance(cls, str):
        from cueing_bench.sim.algorithm_registry import get_algorithm

        cls = get_algorithm(cls)
    if not (isinstance(cls, type) and issubclass(cls, CueingAlgorithm)):
        raise AlgorithmCheckError(f"{cls!r} is not a CueingAlgorithm subclass")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ConfigError(f"duration_s must be > 0, got {duration_s}")
    if not time_limit_s > 0:  # inf: no limit
        raise ConfigError(f"time_limit_s must be > 0, got {time_limit_s}")
    start = time.perf_counter()
    _DEADLINE.append(start + time_limit_s)
    try:
        ctx = _Context(cls, tuple(presets), duration_s)
        report = CheckReport(cls.algorithm_name(), skipped=ctx.skipped,
                             warnings=ctx.warnings)
        out_of_time = False
        for rule, fn in RULES.items():
            if out_of_time:
                report.not_run[rule] = "the check's time limit was reached"
                continue
            if rule == "fits_control_period" and not timing:
                report.not_run[rule] = "timing=False"
                continue
            if rule in LOOP_RULES and "fits_control_period" in report.failures:
                report.not_run[rule] = ("too slow for its control period: its closed loops "
                                        "would run slower than real time")
                continue
            if rule != "constructs" and not ctx.instances and rule not in (
                    "rejects_unknown_parameters", "documents_parameters",
                    "feedback_interface"):
                continue
            t0 = time.perf_counter()
            if on_rule is not None:
                on_rule(rule)
            try:
                problems = fn(ctx)
            except _TimeLimit:
                out_of_time = True
                problems = [f"stopped at the check's time limit of {time_limit_s:g} s "
                            f"({time.perf_counter() - start:.1f} s in)"]
            except Exception as exc:  # a rule must report, not crash
                problems = [f"check raised {type(exc).__name__}: {exc}"]
            report.elapsed_s[rule] = time.perf_counter() - t0
            if problems:
                report.failures[rule] = problems
            else:
                report.passed.append(rule)
    finally:
        _DEADLINE.pop()
    if raise_on_failure and not report.ok:
        raise AlgorithmCheckError(report.summary().replace("\n", " | "))
    return report
