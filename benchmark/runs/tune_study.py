"""The Optuna side of ``cuebench tune``: the defaults as trial 0 of a study.

A study's trial 0 is the algorithm's defaults (the preset's, or section 5's with
``defaults = "section5"``) with the objective its default rows already scored, added with
:func:`optuna.trial.create_trial` so it costs no rows. The sampler sees it like any other
trial, and the best trial can never be worse than the defaults on the training objective.
Where a default lies outside the search space (a narrowed range, or a choice not offered)
the defaults cannot be a trial of that space: they are scored beside the study instead,
and the caller keeps the better of the two.
"""

from __future__ import annotations

import math
from typing import Any

from cueing_bench.sim.algorithm import Tunable

__all__ = ["add_defaults_trial", "distribution", "in_space", "outside_space"]

#: ``user_attrs`` key marking the trial that holds the defaults.
DEFAULTS_ATTR = "cuebench_defaults"


def in_space(value: Any, space: Tunable) -> bool:
    """Whether a parameter value is a point of its search space."""
    if space.choices is not None:
        return any(value == c and type(value) is type(c) for c in space.choices)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if space.integer and float(value) != int(value):
        return False
    assert space.low is not None and space.high is not None
    return math.isfinite(float(value)) and space.low <= float(value) <= space.high


def outside_space(defaults: dict[str, Any], space: dict[str, Tunable]) -> list[str]:
    """``key = value not in [low, high]`` for every default outside its search space."""
    out = []
    for key, t in space.items():
        v = defaults.get(key)
        if not in_space(v, t):
            rng = (f"{list(t.choices)}" if t.choices is not None
                   else f"[{t.low:g}, {t.high:g}]")
            out.append(f"{key} = {v!r} not in {rng}")
    return out


def distribution(space: Tunable) -> Any:
    """The Optuna distribution ``suggest_*`` builds for a search space (the same one, so
    an added trial and sampled trials share one space)."""
    import optuna

    if space.choices is not None:
        return optuna.distributions.CategoricalDistribution(list(space.choices))
    assert space.low is not None and space.high is not None
    if space.integer:
        return optuna.distributions.IntDistribution(int(space.low), int(space.high),
                                                    log=space.log)
    return optuna.distributions.FloatDistribution(float(space.low), float(space.high),
                                                  log=space.log)


def add_defaults_trial(study: Any, defaults: dict[str, Any], space: dict[str, Tunable],
                       value: float) -> bool:
    """Add the defaults as trial 0 of an empty study, with their objective ``value``.

    Returns
    -------
    bool
        True when the study holds the defaults as a trial (added now or before); False
        when a default lies outside the space or ``value`` is not finite (the caller
        scores the defaults beside the study).
    """
    import optuna

    if any(t.user_attrs.get(DEFAULTS_ATTR) for t in study.trials):
        return True
    if study.trials or outside_space(defaults, space) or not math.isfinite(value):
        return False
    params = {k: (int(defaults[k]) if t.integer and t.choices is None else
                  float(defaults[k]) if t.choices is None else defaults[k])
              for k, t in space.items()}
    study.add_trial(optuna.trial.create_trial(
        params=params, distributions={k: distribution(t) for k, t in space.items()},
        value=float(value), user_attrs={DEFAULTS_ATTR: True}))
    return True
