"""The design weights the model-based algorithms share (lqr and the MPCs).

The optimal washout's cost ``J = int (Q e^2 + r1 theta^2 + r2 theta_dot^2 + R u^2) dt``
(SPEC section 5, the thesis's weights as defaults), the shaping filter's ``gamma`` and the
Pade order of the design model: their defaults, their search ranges for ``cuebench tune``
and their validation, in one place.
"""

from __future__ import annotations

from typing import Any

from cueing_bench.errors import ConfigError
from cueing_bench.sim.algorithm import CueingAlgorithm, Tunable

__all__ = ["DESIGN_DEFAULTS", "DESIGN_TUNABLE", "read_design_params"]


#: The thesis's weights and the design-model options, shared by every model-based
#: algorithm (lqr and the MPCs): Q on the sensed error, r1 on theta [1/rad^2], r2 on the
#: flap rate [s^2/rad^2], R on the flap acceleration [s^4/rad^2].
DESIGN_DEFAULTS: dict[str, Any] = {
    "Q": 5.5e6,
    "r1": 1.25e4,
    "r2": 1.0e3,
    "R": 1.0e-4,
    "gamma_radps": None,
    "pade_order": None,
}


#: Search ranges of the design weights for ``cuebench tune`` (lqr and the MPCs): four
#: decades around the thesis's weights on a log scale (r1 > 0 keeps the LQR stable).
DESIGN_TUNABLE: dict[str, Tunable] = {
    "Q": Tunable(5.5e4, 5.5e8, log=True),
    "r1": Tunable(1.25e2, 1.25e6, log=True),
    "r2": Tunable(1e1, 1e5, log=True),
    "R": Tunable(1e-6, 1e-2, log=True),
}


def read_design_params(algo: CueingAlgorithm) -> dict[str, Any]:
    """Validated ``Q, r1, r2, R, gamma, pade_order`` of a model-based algorithm.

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
        "gamma": algo._param_float_or_none("gamma_radps", strictly_positive=True),
        "pade_order": order,
    }
