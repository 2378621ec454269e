"""Somatosensory perception models: force [N] -> sensed pressure (model units).

A :class:`PerceptionModel` is a delay-free LTI part (a python-control transfer function)
followed by a pure transport delay. Evaluation applies the delay exactly; design models
(LQR, MPC) use a Pade approximation of configurable order.

Built-in models (SPEC section 2), registered like plugins through the entry-point group
``cueing_bench.perception`` (:data:`PERCEPTION_MODELS`) and reached with
:func:`get_perception`; each declares the model it is cross-scored with
(``alternative``, the ``sensed_nrmse_alt`` column):

- ``modified_borah`` (default): ``9.8 s / ((s^2 + 12 s + 453)(s + 100)) e^{-0.05 s}``
  (Cardullo, Stanco & Hosman 2010).
- ``thesis_reduced``: ``3.289 s / (s^3 + 44.47 s^2 + 828.3 s + 15230)`` (thesis eq. 2.5,
  sign corrected), delay-free.
- ``gum_1s``: ``9.8 s / ((s^2 + 12 s + 453)(s + 1)) e^{-0.05 s}``, the modified-Borah body
  dynamics with Gum's 1 s receptor adaptation (SPEC 12.3): not a reduction of the default
  model, so cross-scoring with it tests a sensitivity.

Alternatives (SPEC 12.3): modified_borah -> gum_1s, thesis_reduced -> gum_1s,
gum_1s -> modified_borah.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.signal
from cueing_bench.errors import ConfigError
from cueing_bench.model.exact import AffineSegments, affine_response
from cueing_bench.registry import Registry
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # pragma: no cover
    import control as ct

__all__ = [
    "BUILTIN_MODELS",
    "PERCEPTION_MODELS",
    "PerceptionModel",
    "available_perception_models",
    "get_perception",
    "gum_1s",
    "modified_borah",
    "scored_models",
    "thesis_reduced",
]

PERCEPTION_GROUP = "cueing_bench.perception"


@functools.lru_cache(maxsize=64)
def _companion(num: tuple[float, ...], den: tuple[float, ...]) -> tuple[NDArray[np.float64], ...]:
    """``scipy.signal.tf2ss`` of ``num / den`` (controllable companion form), once per
    process for each transfer function (read-only arrays: every model of it shares
    them)."""
    mats = scipy.signal.tf2ss(np.asarray(num), np.asarray(den))
    for m in mats:
        m.setflags(write=False)
    return tuple(mats)


@functools.lru_cache(maxsize=64)
def _h2_squared(num: tuple[float, ...], den: tuple[float, ...]) -> float:
    """``||num / den||_2^2`` by :func:`control.norm`, once per process for each transfer
    function (a float: nothing to share but the value)."""
    import control as ct

    return float(ct.norm(ct.tf(list(num), list(den)), p=2) ** 2)


@dataclass(frozen=True)
class PerceptionModel:
    """Linear perception model ``P(s) = G(s) e^{-delay_s s}``.

    Parameters
    ----------
    name : str
        Registered name.
    num, den : tuple of float
        Coefficients (highest power first) of the delay-free part ``G(s)``, from force [N]
        to sensed pressure (dimensionless model units). ``G`` must be strictly proper.
    delay_s : float
        Pure transport delay [s], applied exactly in evaluation.
    description : str
        One line on provenance.
    alternative : str or None
        The registered model it is cross-scored with in ``sensed_nrmse_alt`` (design on
        this one, score on that one); None: no cross-score.
    """

    name: str
    num: tuple[float, ...]
    den: tuple[float, ...]
    delay_s: float = 0.0
    description: str = ""
    alternative: str | None = None
    _ss: tuple[NDArray[np.float64], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.delay_s < 0 or not math.isfinite(self.delay_s):
            raise ConfigError(f"perception {self.name!r}: delay_s must be >= 0, "
                              f"got {self.delay_s}")
        num = np.trim_zeros(np.asarray(self.num, dtype=float), "f")
        den = np.trim_zeros(np.asarray(self.den, dtype=float), "f")
        if num.size >= den.size:
            raise ConfigError(f"perception {self.name!r}: the delay-free part must be "
                              "strictly proper (numerator degree < denominator degree)")
        object.__setattr__(self, "_ss", _companion(tuple(num.tolist()), tuple(den.tolist())))

    @property
    def lti(self) -> ct.TransferFunction:
        """Delay-free part ``G(s)`` as a python-control transfer function."""
        import control as ct
        return ct.tf(list(self.num), list(self.den))

    def companion(self) -> tuple[NDArray[np.float64], ...]:
        """``(A, B, C, D)`` of ``G(s)`` in controllable companion form (delay-free)."""
        return tuple(m.copy() for m in self._ss)

    def design_tf(self, pade_order: int = 3) -> ct.TransferFunction:
        """``G(s)`` times a Pade approximation of the delay, for model-based design.

        Parameters
        ----------
        pade_order : int
            Order of the Pade approximant (numerator and denominator). Ignored when the
            model has no delay.
        """
        import control as ct
        if self.delay_s == 0.0:
            return self.lti
        if pade_order < 1:
            raise ConfigError(f"pade_order must be a positive integer, got {pade_order}")
        pnum, pden = ct.pade(self.delay_s, int(pade_order))
        return self.lti * ct.tf(pnum, pden)

    def freqresp(self, f_hz: ArrayLike) -> NDArray[np.complex128]:
        """Complex frequency response ``P(j 2 pi f)`` including the exact delay.

        Parameters
        ----------
        f_hz : array_like
            Frequencies [Hz].
        """
        f = np.asarray(f_hz, dtype=float)
        s = 2j * np.pi * f
        g = np.polyval(self.num, s) / np.polyval(self.den, s)
        return np.asarray(g * np.exp(-s * self.delay_s))

    @property
    def dc_gain(self) -> float:
        """``P(0)``: sensed pressure per newton of a constant force (0 for the built-in
        models, which have a zero at DC)."""
        return float(np.polyval(self.num, 0.0) / np.polyval(self.den, 0.0))

    @property
    def step_energy(self) -> float:
        """``E = ||P(s)/s||_2^2``: the energy of the response to a unit force step (model
        units squared x s per N^2, SPEC 12.2); ``inf`` when ``P(0) != 0``. The delay does
        not change it. Computed with :func:`control.norm`."""
        num = np.trim_zeros(np.asarray(self.num, dtype=float), "f")
        if num[-1] != 0.0:
            return math.inf
        return _h2_squared(tuple(num[:-1].tolist()), tuple(float(c) for c in self.den))

    def sensed_from_steady(self, force: AffineSegments, steady_N: float
                           ) -> NDArray[np.float64]:
        """:meth:`sensed` with the model at steady state for the constant force
        ``steady_N`` before the first sample (SPEC 12.1): ``P(0) steady_N`` plus the
        response from rest to ``force - steady_N`` (the model is linear)."""
        if steady_N == 0.0:
            return self.sensed(force)
        rel = AffineSegments(force.start - steady_N, force.end - steady_N, force.h_s)
        return self.sensed(rel) + self.dc_gain * steady_N

    def sensed(self, force: AffineSegments, *, floor_zero: bool = False,
               gain: float = 1.0) -> NDArray[np.float64]:
        """Exact sensed pressure on the sample grid for a piecewise-affine force.

        Parameters
        ----------
        force : AffineSegments
            Force [N], affine on each sample period (see :mod:`cueing_bench.model.exact`).
        floor_zero : bool
            Apply the contact-loss floor ``max(0, F)`` exactly.
        gain : float
            Scale applied to the force before perception.

        Returns
        -------
        ndarray
            ``y(t_k)`` for every sample; the delay shifts the response and the system is
            at rest before the first sample.
        """
        A, B, C, D = self._ss
        h = force.h_s
        seg = AffineSegments(force.start * gain, force.end * gain, h)
        n = seg.start.size
        shift = self.delay_s / h
        whole = math.floor(shift + 1e-9)
        frac = shift - whole
        if frac < 1e-9:
            y_free = affine_response(A, B, C, float(D[0, 0]), seg, floor_zero=floor_zero)
            out = np.zeros(n)
            if whole < n:
                out[whole:] = y_free[: n - whole]
            return out
        # y(t_k - delay) = y_free(t_{k - whole - 1} + (1 - frac) h)
        y_mid = affine_response(A, B, C, float(D[0, 0]), seg, floor_zero=floor_zero,
                                offset_s=(1.0 - frac) * h)
        out = np.zeros(n)
        lag = whole + 1
        if lag < n:
            out[lag:] = y_mid[: n - lag]
        return out


def modified_borah(**params: float) -> PerceptionModel:
    """Modified Borah model (default): ``9.8 s / ((s^2+12s+453)(s+100)) e^{-0.05 s}``.

    Parameters
    ----------
    delay_s : float, optional
        Central-nervous delay [s], default 0.05.
    adaptation_rad_s : float, optional
        Pacinian adaptation pole [rad/s], default 100 (10 ms).
    """
    _reject_unknown("modified_borah", params, {"delay_s", "adaptation_rad_s"})
    delay_s = float(params.get("delay_s", 0.05))
    p = float(params.get("adaptation_rad_s", 100.0))
    den = np.polymul([1.0, 12.0, 453.0], [1.0, p])
    return PerceptionModel("modified_borah", (9.8, 0.0), tuple(float(c) for c in den),
                           delay_s, "Cardullo, Stanco & Hosman 2010 (modified Borah)",
                           alternative="gum_1s")


def thesis_reduced(**params: float) -> PerceptionModel:
    """Thesis reduced model (eq. 2.5, sign corrected): ``3.289 s / (s^3+44.47s^2+828.3s+15230)``."""
    _reject_unknown("thesis_reduced", params, set())
    return PerceptionModel("thesis_reduced", (3.289, 0.0), (1.0, 44.47, 828.3, 15230.0), 0.0,
                           "Nazzaro thesis eq. 2.5, order-3 reduction of the 10 ms model",
                           alternative="gum_1s")


def gum_1s(**params: float) -> PerceptionModel:
    """Modified-Borah body dynamics with Gum's 1 s adaptation (SPEC 12.3):
    ``9.8 s / ((s^2+12s+453)(s+1)) e^{-0.05 s}``.

    Parameters
    ----------
    delay_s : float, optional
        Central-nervous delay [s], default 0.05.
    adaptation_s : float, optional
        Receptor adaptation time constant [s], default 1 (Gum 1973).
    """
    _reject_unknown("gum_1s", params, {"delay_s", "adaptation_s"})
    delay_s = float(params.get("delay_s", 0.05))
    tau = float(params.get("adaptation_s", 1.0))
    if not (math.isfinite(tau) and tau > 0):
        raise ConfigError(f"perception 'gum_1s': adaptation_s must be > 0, got {tau}")
    den = np.polymul([1.0, 12.0, 453.0], [1.0, 1.0 / tau])
    return PerceptionModel("gum_1s", (9.8, 0.0), tuple(float(c) for c in den), delay_s,
                           "modified-Borah body dynamics with Gum's 1 s adaptation (Gum "
                           "1973; Cardullo, Stanco & Hosman 2010)", alternative="modified_borah")


def _reject_unknown(name: str, params: dict[str, float], allowed: set[str]) -> None:
    unknown = sorted(set(params) - allowed)
    if unknown:
        allowed_txt = ", ".join(sorted(allowed)) or "none"
        raise ConfigError(f"perception {name!r}: unknown parameter(s) {', '.join(unknown)}; "
                          f"allowed: {allowed_txt}")


def _check(obj: Any, what: str) -> Callable[..., PerceptionModel]:
    if not callable(obj):
        raise ConfigError(f"{what}: {obj!r} is not a callable returning a PerceptionModel")
    return obj


#: Every perception model (built-in and plugins): name -> factory ``(**params) ->
#: PerceptionModel``.
PERCEPTION_MODELS: Registry[Callable[..., PerceptionModel]] = Registry(
    "perception model", PERCEPTION_GROUP, unknown_error=ConfigError, load_error=ConfigError,
    check=_check)


#: The built-in models, each of which every run is also scored under (SPEC 12.3: the
#: report's leaderboard under each model).
BUILTIN_MODELS: tuple[str, ...] = ("modified_borah", "thesis_reduced", "gum_1s")


def scored_models(model: PerceptionModel) -> tuple[PerceptionModel, ...]:
    """The models a run on ``model`` is scored under besides ``model`` itself: its declared
    ``alternative`` (when registered), then every built-in model (default parameters), each
    once and never ``model``'s own name."""
    names = [model.alternative] if model.alternative else []
    names += [n for n in BUILTIN_MODELS if n not in names]
    out = []
    for n in names:
        if n == model.name:
            continue
        try:
            out.append(get_perception(n))
        except ConfigError:  # a plugin's alternative that is not installed here
            continue
    return tuple(out)


def available_perception_models() -> list[str]:
    """Names of the registered perception models (built-in and plugins)."""
    return PERCEPTION_MODELS.names()


def get_perception(name: str | PerceptionModel, **params: float) -> PerceptionModel:
    """Return the perception model registered as ``name``.

    Parameters
    ----------
    name : str
        ``modified_borah``, ``thesis_reduced`` or a name registered in the entry-point
        group ``cueing_bench.perception`` (a callable returning a ``PerceptionModel``).
    **params
        Model parameters (unknown ones raise :class:`ConfigError`).

    Raises
    ------
    ConfigError
        Unknown model name (with a close match) or parameter, a plugin that fails to
        load, or one that does not return a ``PerceptionModel``.
    """
    if isinstance(name, PerceptionModel):
        return name
    factory = PERCEPTION_MODELS.get(name)
    try:
        model = factory(**params)
    except ConfigError:
        raise
    except Exception as exc:
        raise ConfigError(f"perception model {name!r}: its factory raised "
                          f"{type(exc).__name__}: {exc}") from None
    if not isinstance(model, PerceptionModel):
        raise ConfigError(f"perception plugin {name!r} did not return a PerceptionModel")
    return model
