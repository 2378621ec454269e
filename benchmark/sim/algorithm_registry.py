"""The algorithm registry: entry points, explicit registration and ``module:Class`` strings.

Built-in algorithms register through the entry-point group ``cueing_bench.algorithms``
exactly like third-party ones (the generic :class:`~cueing_bench.registry.Registry`): the
class is imported only when asked for. A plugin that fails to import is a one-line
:class:`~cueing_bench.errors.AlgorithmError` when a run asks for it and a warning line in
``cuebench list``; a duplicate name warns and the first registration wins; a class that
is not a :class:`~cueing_bench.sim.algorithm.CueingAlgorithm` is rejected. Whether an
algorithm is built-in is the registry's word (:func:`is_builtin`), not a module prefix.
"""

from __future__ import annotations

from typing import Any

from cueing_bench.errors import AlgorithmError, ConfigError
from cueing_bench.registry import EntrySpec, PluginWarning, Registry, import_path
from cueing_bench.sim.algorithm import CueingAlgorithm

__all__ = [
    "ALGORITHMS",
    "ALGORITHM_GROUP",
    "EntrySpec",
    "PluginWarning",
    "available_algorithms",
    "builtin_modules",
    "get_algorithm",
    "import_path",
    "is_builtin",
    "loadable_algorithms",
    "register",
    "split_label",
]

ALGORITHM_GROUP = "cueing_bench.algorithms"


def _check(obj: Any, what: str) -> type[CueingAlgorithm]:
    if not (isinstance(obj, type) and issubclass(obj, CueingAlgorithm)):
        raise AlgorithmError(f"{what}: {getattr(obj, '__qualname__', repr(obj))} is not a "
                             "subclass of cueing_bench.CueingAlgorithm")
    return obj


#: Every algorithm the suite knows (built-in and plugins).
ALGORITHMS: Registry[type[CueingAlgorithm]] = Registry(
    "algorithm", ALGORITHM_GROUP, unknown_error=ConfigError, load_error=AlgorithmError,
    check=_check, hint="; or give 'package.module:Class'")
_NAMED: dict[str, type[CueingAlgorithm]] = {}


def register(name: str, entry_point: str, package: str = "local") -> None:
    """Register an algorithm class under ``name``.

    Parameters
    ----------
    name : str
        Registered name (used in ``--algorithms`` and results).
    entry_point : str
        ``"package.module:Class"``, imported lazily on first use.
    package : str
        Distribution the algorithm comes from (shown by ``cuebench list``).
    """
    ALGORITHMS.register(name, entry_point, package)


def available_algorithms() -> list[EntrySpec]:
    """Every registered algorithm (built-in and plugins), sorted by name."""
    return ALGORITHMS.specs()


def is_builtin(name: str) -> bool:
    """True for an algorithm registered by this suite's own distribution."""
    return ALGORITHMS.is_builtin(name)


def builtin_modules() -> list[str]:
    """The modules of the built-in algorithms (what a worker imports when it starts)."""
    return sorted({s.module for s in ALGORITHMS.specs() if s.builtin})


def get_algorithm(name: str) -> type[CueingAlgorithm]:
    """Return the algorithm class for a registered name or a ``module:Class`` string.

    Raises
    ------
    ConfigError
        Unknown name (the message lists the registered ones and a close match).
    AlgorithmError
        The target cannot be imported or is not a ``CueingAlgorithm``.
    """
    if ":" in name:
        cls = ALGORITHMS.resolve(name, f"algorithm {name!r}")
        if not cls.name:
            cls.name = name
        return cls
    if name in _NAMED:
        return _NAMED[name]
    cls = ALGORITHMS.get(name)
    if cls.name != name:
        # a fresh subclass carries the registered name without mutating a shared class
        cls = type(cls.__name__, (cls,), {"name": name, "__module__": cls.__module__,
                                          "__doc__": cls.__doc__})
    _NAMED[name] = cls
    return cls


def loadable_algorithms(*, warn: bool = True) -> list[EntrySpec]:
    """Registered algorithms whose class imports; the others are warned about by name
    (one :class:`~cueing_bench.registry.PluginWarning` line each)."""
    import warnings

    good, bad = ALGORITHMS.loadable()
    if warn:
        for spec, message in bad:
            warnings.warn(f"skipping plugin {spec.name!r} from {spec.package}: {message}",
                          PluginWarning, stacklevel=2)
    return good


def split_label(label: str) -> tuple[str, str | None]:
    """``"lqr[open_loop]"`` -> ``("lqr", "open_loop")``; ``"lqr"`` -> ``("lqr", None)``.

    Raises
    ------
    ConfigError
        A malformed label (unbalanced brackets, an empty name or variant).
    """
    text = label.strip()
    if text.endswith("]") and "[" in text:
        name, _, variant = text[:-1].partition("[")
        if not name or not variant or "[" in variant or "]" in name:
            raise ConfigError(f"algorithm {label!r}: expected NAME or NAME[VARIANT]")
        return name, variant
    if "[" in text or "]" in text or not text:
        raise ConfigError(f"algorithm {label!r}: expected NAME or NAME[VARIANT]")
    return text, None
