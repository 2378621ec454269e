"""The interface every cueing algorithm implements (built-in and plugins alike).

A subclass declares its parameters with defaults in ``defaults`` (and their meaning, with
units, in its docstring), does its offline work in :meth:`CueingAlgorithm.setup`, returns
to neutral in :meth:`CueingAlgorithm.reset`, and maps one heave demand sample [m/s^2] to
one flap command [rad] in :meth:`CueingAlgorithm.step`, called once per control period.

Example
-------
>>> import numpy as np
>>> from cueing_bench import CueingAlgorithm, CueingProblem
>>> class Static(CueingAlgorithm):
...     '''theta = gain * m u / (r k).'''
...     defaults = {"gain": 1.0}
...     def setup(self):
...         c = self.problem.plant.cushion
...         self._k = self.params["gain"] * c.mass_kg / (c.lever_m_per_rad * c.stiffness_Npm)
...     def step(self, demand, future=None):
...         return self._k * demand
>>> Static(CueingProblem.from_preset("thesis")).step(2.0)  # doctest: +ELLIPSIS
0.07
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, ClassVar

import numpy as np
from cueing_bench.errors import AlgorithmError, ConfigError
from cueing_bench.model.problem import CueingProblem
from numpy.typing import NDArray

__all__ = ["REMOVED_PARAMETERS", "CueingAlgorithm", "Tunable", "params_hash",
           "refuse_removed_parameters"]

#: Parameters that built-in algorithms had and lost, with what replaces them: a run file,
#: ``--param``, sweep or tune file that still sets one is refused with this line.
REMOVED_PARAMETERS: dict[str, str] = {
    "drive_target": "the drive shapes every algorithm's commands now (SPEC 12.5); "
                    "set the problem key drive_shaping = true | false instead",
}


def refuse_removed_parameters(where: str, names: Iterable[str]) -> None:
    """Raise a one-line :class:`ConfigError` when ``names`` hold a removed parameter.

    Parameters
    ----------
    where : str
        What set it (``--param mpc_daqp``, a file and table), the line's prefix.
    names : iterable of str
        The parameter names given.
    """
    for name in names:
        if name in REMOVED_PARAMETERS:
            raise ConfigError(f"{where}.{name}: parameter removed: {REMOVED_PARAMETERS[name]}")


@dataclass(frozen=True)
class Tunable:
    """A tunable parameter's search range, declared next to ``defaults``.

    Either a numeric range ``[low, high]`` (``log``: sampled on a log scale; ``integer``:
    whole numbers) or a tuple of ``choices``.
    """

    low: float | None = None
    high: float | None = None
    log: bool = False
    integer: bool = False
    choices: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        if self.choices is not None:
            if not self.choices or self.low is not None or self.high is not None:
                raise ConfigError("Tunable: give a non-empty tuple of choices or a range, "
                                  "not both")
            return
        lo, hi = self.low, self.high
        if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise ConfigError(f"Tunable: needs finite low < high, got {lo!r}, {hi!r}")
        if self.log and lo <= 0:
            raise ConfigError(f"Tunable: a log range needs low > 0, got {lo!r}")

    def contains(self, other: Tunable) -> bool:
        """True when ``other`` lies within this range (or its choices are a subset)."""
        if self.choices is not None:
            return other.choices is not None and set(other.choices) <= set(self.choices)
        return (other.choices is None and other.low is not None and other.high is not None
                and self.low is not None and self.high is not None
                and self.low <= other.low and other.high <= self.high)


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in sorted(value.items())}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    return value


def params_hash(name: str, params: Mapping[str, Any]) -> str:
    """Stable short hash (16 hex digits) of an algorithm name and its parameters.

    Identical parameters give identical hashes across processes and machines (canonical
    JSON with sorted keys, ``repr`` of floats).
    """
    text = json.dumps({"algorithm": name, "params": _jsonable(params)}, sort_keys=True,
                      separators=(",", ":"), default=repr)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _defaults_text(cls: type) -> dict[str, str]:
    """``cls.defaults`` and ``cls.preset_defaults``, one canonical JSON text per key."""
    out = {f"defaults.{k}": json.dumps(_jsonable(v), sort_keys=True, default=repr)
           for k, v in getattr(cls, "defaults", {}).items()}
    for preset, entry in getattr(cls, "preset_defaults", {}).items():
        for k, v in entry.items():
            out[f"preset_defaults.{preset}.{k}"] = json.dumps(_jsonable(v), sort_keys=True,
                                                               default=repr)
    return out


def _check_declared_defaults(cls: type) -> None:
    """Refuse an instance of ``cls`` whose defaults were edited after its class statement
    (row isolation in one process: code that ran before, e.g. a plugin editing a
    built-in's ``defaults``, cannot make a row compute other numbers than the class
    declares).

    Raises
    ------
    AlgorithmError
        The defaults differ from the declared ones (the message names the keys).
    """
    declared: dict[str, str] = getattr(cls, "_declared_defaults", {})
    here = _defaults_text(cls)
    if here == declared:
        return
    changed = sorted(k for k in set(here) | set(declared) if here.get(k) != declared.get(k))
    shown = ", ".join(f"{k}: declared {declared.get(k, '(none)')}, now "
                      f"{here.get(k, '(none)')}" for k in changed[:3])
    name = getattr(cls, "name", "") or cls.__name__
    raise AlgorithmError(f"{name}: its defaults were changed after its class was defined "
                         f"({shown}): code that ran before in this process edited them; "
                         "define a subclass or pass parameters instead")


class CueingAlgorithm:
    """Base class of all cueing algorithms.

    Parameters
    ----------
    problem : CueingProblem
        The shared plant, perception model and timing.
    **params
        Algorithm parameters; names not in the class's ``defaults`` raise
        :class:`~cueing_bench.errors.ConfigError`.

    Attributes
    ----------
    params : Mapping
        The effective parameters (defaults updated with the given ones), read-only.
    solver_failure_count : int
        Control steps whose solver failed or hit a limit (model-predictive algorithms).
    """

    #: Parameter names and default values; subclasses override.
    defaults: ClassVar[dict[str, Any]] = {}
    #: Defaults per preset (SPEC 12.6): preset name -> the parameters whose default
    #: differs there from ``defaults`` (keys of ``defaults`` only); the ``thesis`` preset
    #: keeps section 5's. Given parameters override them as they override ``defaults``.
    preset_defaults: ClassVar[dict[str, dict[str, Any]]] = {}
    #: Where each entry of ``preset_defaults`` comes from, e.g. ``"tuned: examples/
    #: tune_realtime.toml"`` (SPEC 12.6: a default set by tuning names its tune file).
    preset_defaults_source: ClassVar[dict[str, str]] = {}
    #: True when ``step`` needs the next demand samples (offline upper bounds only); an
    #: algorithm may set it per instance in ``setup()``.
    needs_preview: bool = False
    #: How many demand samples ahead ``step(demand, future)`` is given when
    #: ``needs_preview`` is set (the harness reads this, never a parameter by name); an
    #: algorithm sets it with ``needs_preview``, per instance in ``setup()``.
    preview_steps: int = 0
    #: Registered name (set by the registry; the class name otherwise).
    name: ClassVar[str] = ""
    #: Named parameter sets the default run adds beside the default one (SPEC 11.2), e.g.
    #: ``{"open_loop": {"feedback": False}}``; rows are labelled ``name[variant]``.
    variants: ClassVar[dict[str, dict[str, Any]]] = {}
    #: False for algorithms too slow for the default run (they run when named).
    in_default_run: ClassVar[bool] = True
    #: True for a reference row (``none``): shown, but left out of the best = 1.0
    #: normalisation and of rank tests (SPEC 11.2).
    reference: ClassVar[bool] = False
    #: Search ranges of the parameters ``cuebench tune`` may change (the others stay at
    #: their defaults); every key must also be in ``defaults``.
    tunable: ClassVar[dict[str, Tunable]] = {}
    #: The channels one instance handles (SPEC 11.6). ``("heave",)``: a single-channel
    #: algorithm (one demand in, one flap angle out); on a four-flap problem the harness
    #: runs one instance per channel through :class:`cueing_bench.sim.per_channel.PerChannel`.
    #: All of ``("surge", "lateral", "heave")``: it takes the four-flap interface itself
    #: on a four-flap problem (``step([u_x, u_y, u_z])`` returns the four flap angles,
    #: ``observe`` gets arrays) and the single-channel one on the other presets.
    channels: ClassVar[tuple[str, ...]] = ("heave",)
    #: False when a single-channel algorithm cannot cue the lateral and surge channels as
    #: if each were a flap (e.g. it relies on heave-only knowledge): its rows on a
    #: four-flap problem are then ``skipped`` with a message saying so.
    per_channel: ClassVar[bool] = True
    #: For an algorithm that handles the seat itself: the name of a boolean parameter
    #: whose false value makes the harness run it per channel instead (the linear MPCs'
    #: ``mimo``), so that both runs of one algorithm can be compared; None: no switch.
    seat_switch: ClassVar[str | None] = None
    #: ``defaults`` and ``preset_defaults`` as the class statement declared them (set
    #: for every subclass; an instance refuses defaults edited since).
    _declared_defaults: ClassVar[dict[str, str]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls._declared_defaults = _defaults_text(cls)  # as the class statement wrote them

    def __init__(self, problem: CueingProblem, **params: Any) -> None:
        _check_declared_defaults(type(self))
        if not isinstance(problem, CueingProblem):
            raise ConfigError(f"{type(self).__name__}: the first argument must be a "
                              f"CueingProblem, got {type(problem).__name__}")
        unknown = sorted(set(params) - set(self.defaults))
        if unknown:
            refuse_removed_parameters(self.algorithm_name(), unknown)
            allowed = ", ".join(sorted(self.defaults)) or "none"
            raise ConfigError(f"{self.algorithm_name()}: unknown parameter(s) "
                              f"{', '.join(unknown)}; allowed: {allowed}")
        merged = self.defaults_for(problem.preset)
        for key, value in params.items():  # a boolean is not a number (--param Q=true)
            default = merged.get(key)
            if isinstance(value, bool) and isinstance(default, (int, float)) and not \
                    isinstance(default, bool):
                raise ConfigError(f"{self.algorithm_name()}: parameter {key} must be a "
                                  f"number (default {default!r}), got {value!r}")
        merged.update(params)
        self.problem = problem
        self.params: Mapping[str, Any] = MappingProxyType(merged)
        self.solver_failure_count = 0
        self.setup()
        self.reset()

    @classmethod
    def defaults_for(cls, preset: str) -> dict[str, Any]:
        """The default parameters on ``preset``: ``defaults`` updated with the preset's
        entry of ``preset_defaults`` (a new dict).

        Raises
        ------
        ConfigError
            The preset's entry names a parameter that ``defaults`` does not have.
        """
        extra = cls.preset_defaults.get(preset, {})
        unknown = sorted(set(extra) - set(cls.defaults))
        if unknown:
            raise ConfigError(f"{cls.algorithm_name()}: preset_defaults[{preset!r}] names "
                              f"unknown parameter(s) {', '.join(unknown)}")
        return {**cls.defaults, **extra}

    @classmethod
    def algorithm_name(cls) -> str:
        """Registered name, or the class name for unregistered classes."""
        return cls.name or cls.__name__

    @property
    def params_hash(self) -> str:
        """Stable hash of the algorithm name and its effective parameters."""
        return params_hash(self.algorithm_name(), self.params)

    def setup(self) -> None:
        """Offline work (filter design, QP construction); called once by ``__init__``."""

    def reset(self) -> None:
        """Return to the neutral state (flaps at their neutral angle
        ``problem.neutral_rad``, the preload, filters at rest)."""

    def observe(self, theta_rad: float, velocity_radps: float, age_periods: float) -> None:
        """Receive the drive's position feedback; called right before each :meth:`step`.

        The sample is the last *completed* servo segment: its end angle and its constant
        velocity, i.e. the quantised, limited motion the plant really made (SPEC 11.1).
        The base class ignores it, so an algorithm that only defines :meth:`step` works
        unchanged.

        Parameters
        ----------
        theta_rad : float
            Flap angle [rad] at the end of that segment.
        velocity_radps : float
            Flap velocity [rad/s] over that segment.
        age_periods : float
            How many control periods before ``t_k`` the segment ended: 0 with an
            interpolating servo, 1 with the ideal servo of ``thesis``, plus the problem's
            ``feedback_delay_periods``. An algorithm brings the sample forward with the
            commands it issued since. At the first step the sample is
            ``(neutral angle, 0, 0)``.

        Notes
        -----
        On a four-flap problem (an algorithm that handles every channel) ``theta_rad`` and
        ``velocity_radps`` are arrays of the four flaps in
        :data:`~cueing_bench.model.seat.FLAP_NAMES` order; the harness reuses them, so copy what
        you keep.
        """

    def step(self, demand: float, future: NDArray[np.float64] | None = None) -> float:
        """Map one demand sample to one flap command.

        Parameters
        ----------
        demand : float
            Heave demand ``u_a`` [m/s^2] at ``t_k`` (increment from 1 g, positive presses
            the pilot into the seat).
        future : ndarray, optional
            The next demand samples on the control grid, only for ``needs_preview``.

        Returns
        -------
        float
            Flap angle [rad] wanted at ``t_k + problem.command_lead_s``.

        Notes
        -----
        On a four-flap problem (an algorithm whose ``channels`` are all three) ``demand``
        is the array ``[u_x, u_y, u_z]`` [m/s^2] (SPEC 11.6), ``future`` has shape (N, 3),
        and the return value is the four absolute flap angles [rad] in
        :data:`~cueing_bench.model.seat.FLAP_NAMES` order.
        """
        raise NotImplementedError

    def design(self) -> dict[str, Any]:
        """JSON-ready description of the offline design (for reports); empty by default."""
        return {}

    # helpers for subclasses -----------------------------------------------------
    def _param_bool(self, name: str) -> bool:
        """Read a true/false parameter, raising ``ConfigError`` that names it otherwise."""
        value = self.params[name]
        if not isinstance(value, bool):
            raise ConfigError(f"{self.algorithm_name()}: parameter {name} must be true or "
                              f"false, got {value!r}")
        return value

    def _param_float_or_none(self, name: str, **checks: Any) -> float | None:
        """Like :meth:`_param_float`, but ``None`` is allowed and returned as is."""
        if self.params[name] is None:
            return None
        return self._param_float(name, **checks)

    def _param_float(self, name: str, *, minimum: float | None = None,
                     strictly_positive: bool = False) -> float:
        """Read a numeric parameter, raising ``ConfigError`` that names it when invalid."""
        value = self.params[name]
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise ConfigError(f"{self.algorithm_name()}: parameter {name} must be a number, "
                              f"got {value!r}") from None
        if not math.isfinite(x):
            raise ConfigError(f"{self.algorithm_name()}: parameter {name} must be finite")
        if strictly_positive and x <= 0:
            raise ConfigError(f"{self.algorithm_name()}: parameter {name} must be > 0, got {x}")
        if minimum is not None and x < minimum:
            raise ConfigError(f"{self.algorithm_name()}: parameter {name} must be >= "
                              f"{minimum}, got {x}")
        return x
