"""The design weights the model-based algorithms share (lqr and the MPCs).

The optimal washout's cost ``J = int (Q e^2 + r1 theta^2 + r2 theta_dot^2 + R u^2 +
Q_sus z_sus^2) dt`` (SPEC section 5, the thesis's weights as defaults; ``Q_sus`` weighs the
sustained force error ``z_sus = LP1(F_seat - m u)`` of SPEC 12.4, a first-order low-pass at
:data:`SUSTAINED_HZ`, default 0: the thesis's design), the shaping filter's ``gamma`` and
the Pade order of the design model: their defaults, their search ranges for ``cuebench
tune`` and their validation, in one place.
"""

from __future__ import annotations

from typing import Any

from cueing_bench.errors import ConfigError
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable

__all__ = ["DESIGN_DEFAULTS", "DESIGN_TUNABLE", "REALTIME_PRESETS", "REALTIME_TUNE_FILE",
           "SUSTAINED_HZ", "read_design_params", "realtime_defaults", "sustained_hz"]

#: Corner [Hz] of the first-order low-pass of the sustained-force output (SPEC 12.4).
SUSTAINED_HZ = 0.5


#: The thesis's weights and the design-model options, shared by every model-based
#: algorithm (lqr and the MPCs): Q on the sensed error, r1 on theta [1/rad^2], r2 on the
#: flap rate [s^2/rad^2], R on the flap acceleration [s^4/rad^2], Q_sus on the sustained
#: force error z_sus [1/N^2] (0: the thesis's design, without the z_sus state).
DESIGN_DEFAULTS: dict[str, Any] = {
    "Q": 5.5e6,
    "r1": 1.25e4,
    "r2": 1.0e3,
    "R": 1.0e-4,
    "Q_sus": 0.0,
    "gamma_radps": None,
    "pade_order": None,
}


#: Search ranges of the design weights for ``cuebench tune`` (lqr and the MPCs): four
#: decades around the thesis's weights on a log scale (r1 > 0 keeps the LQR stable); R
#: reaches 1e2, six decades above the thesis's 1e-4, because at 1 kHz the acceleration
#: limit wants R >= 0.1 (the limit cycle of issue 23; lqr_aw's low-gain rule gives 0.18).
DESIGN_TUNABLE: dict[str, Tunable] = {
    "Q": Tunable(5.5e4, 5.5e8, log=True),
    "r1": Tunable(1.25e2, 1.25e6, log=True),
    "r2": Tunable(1e1, 1e5, log=True),
    "R": Tunable(1e-6, 1e2, log=True),
    # z_sus of 100 N costs Q_sus 1e4: 1e-5 .. 10 spans from nothing to far above the
    # thesis's Q e^2 (5.5e6 x (1e-2)^2 = 550 for a typical sensed error)
    "Q_sus": Tunable(1e-5, 1e1, log=True),
}


#: The presets whose control runs at 1 kHz on the SPEC drive: they share per-preset
#: defaults (SPEC 12.6; flight_realtime is realtime with the flight preload).
REALTIME_PRESETS: tuple[str, ...] = ("realtime", "flight_realtime")
#: The tune file that produced the 1 kHz defaults (equal budget for every family).
REALTIME_TUNE_FILE = "examples/tune_realtime.toml"


def realtime_defaults(algorithm: str, values: dict[str, Any]
                      ) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """``preset_defaults`` and ``preset_defaults_source`` of one algorithm whose 1 kHz
    defaults are ``values``, the best parameters ``cuebench tune`` found for
    ``algorithm`` with :data:`REALTIME_TUNE_FILE` (``reports/tune_realtime/tuned.toml``)."""
    source = f"tuned: {REALTIME_TUNE_FILE} (best {algorithm} of 16 trials, seed 1)"
    return ({p: dict(values) for p in REALTIME_PRESETS},
            {p: source for p in REALTIME_PRESETS})


def sustained_hz(params: dict[str, Any]) -> float | None:
    """The corner of the design model's sustained-force state: :data:`SUSTAINED_HZ` when
    ``Q_sus > 0``, None (the model of section 4, unchanged) otherwise."""
    return SUSTAINED_HZ if params["Q_sus"] > 0 else None


def read_design_params(algo: CueingAlgorithm) -> dict[str, Any]:
    """Validated ``Q, r1, r2, R, Q_sus, gamma, pade_order`` of a model-based algorithm.

    Raises
    ------
    ConfigError
        A negative weight, ``R <= 0``, ``gamma_radps <= 0`` or a bad Pade order (named).
    """
    order = algo.params["pade_order"]
    if order is not None and not (isinstance(order, int) and order >= 1):
        raise ConfigError(f"{algo.algorithm_name()}: parameter pade_order must be a positive "
                          f"integer or None, got {order!r}")
    return {
        "Q": algo._param_float("Q", minimum=0.0),
        "r1": algo._param_float("r1", minimum=0.0),
        "r2": algo._param_float("r2", minimum=0.0),
        "R": algo._param_float("R", strictly_positive=True),
        "Q_sus": algo._param_float("Q_sus", minimum=0.0),
        "gamma": algo._param_float_or_none("gamma_radps", strictly_positive=True),
        "pade_order": order,
    }
