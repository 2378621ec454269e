"""Algorithm registry: entry points, explicit registration and ``module:Class`` strings.

Built-in algorithms register through the entry-point group ``cueing_bench.algorithms``
exactly like third-party ones (Gymnasium's registry idiom): the class is imported only
when asked for. A plugin that fails to import is a warning naming it; a duplicate name
warns and the first registration wins; a class that is not a :class:`CueingAlgorithm`
is rejected with :class:`~benchmark.errors.AlgorithmError`.
"""

from __future__ import annotations

import importlib
import os
import sys
import warnings
from dataclasses import dataclass
from importlib import metadata

from benchmark.algorithm import CueingAlgorithm
from benchmark.errors import AlgorithmError, ConfigError

__all__ = [
    "ALGORITHM_GROUP",
    "AlgorithmSpec",
    "PluginWarning",
    "available_algorithms",
    "get_algorithm",
    "import_path",
    "register",
    "split_label",
]

ALGORITHM_GROUP = "cueing_bench.algorithms"


class PluginWarning(UserWarning):
    """A plugin could not be loaded or registered twice."""


@dataclass(frozen=True)
class AlgorithmSpec:
    """A registered algorithm: its name, ``module:Class`` target and source package."""

    name: str
    entry_point: str
    package: str


_REGISTRY: dict[str, AlgorithmSpec] = {}
_CLASSES: dict[str, type[CueingAlgorithm]] = {}
_LOADED_EPS = False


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
    _load_entry_points()
    if name in _REGISTRY:
        if _REGISTRY[name].entry_point != entry_point:
            warnings.warn(f"algorithm {name!r} is already registered by "
                          f"{_REGISTRY[name].package} ({_REGISTRY[name].entry_point}); "
                          f"ignoring {entry_point}", PluginWarning, stacklevel=2)
        return
    _REGISTRY[name] = AlgorithmSpec(name, entry_point, package)


def _load_entry_points() -> None:
    global _LOADED_EPS
    if _LOADED_EPS:
        return
    _LOADED_EPS = True
    for ep in metadata.entry_points(group=ALGORITHM_GROUP):
        package = ep.dist.name if ep.dist is not None else "unknown"
        if ep.name in _REGISTRY:
            if _REGISTRY[ep.name].entry_point != ep.value:
                warnings.warn(f"algorithm {ep.name!r} from {package} duplicates the one from "
                              f"{_REGISTRY[ep.name].package}; keeping the first",
                              PluginWarning, stacklevel=3)
            continue
        _REGISTRY[ep.name] = AlgorithmSpec(ep.name, ep.value, package)


def available_algorithms() -> list[AlgorithmSpec]:
    """Every registered algorithm (built-in and plugins), sorted by name."""
    _load_entry_points()
    return [_REGISTRY[k] for k in sorted(_REGISTRY)]


def import_path() -> list[str]:
    """The import path used for ``module:Class`` targets: ``sys.path`` with the current
    directory first, as ``python -m`` has it (worker processes get the same path)."""
    cwd = os.getcwd()
    paths = [p for p in sys.path if p not in ("", cwd)]
    return [cwd, *paths]


def _import_target(target: str, label: str) -> type[CueingAlgorithm]:
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise ConfigError(f"algorithm {label!r}: expected 'package.module:Class'")
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)  # resolve against the current directory, as python -m does
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name is not None and module_name.startswith(exc.name):
            raise AlgorithmError(f"algorithm {label!r}: cannot import module {module_name!r} "
                                 f"(not found from {cwd}; add its folder to PYTHONPATH or "
                                 "install its package)") from None
        raise AlgorithmError(f"algorithm {label!r}: cannot import module {module_name!r} "
                             f"({type(exc).__name__}: {exc})") from None
    except Exception as exc:
        raise AlgorithmError(f"algorithm {label!r}: cannot import module {module_name!r} "
                             f"({type(exc).__name__}: {exc})") from None
    obj = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise AlgorithmError(f"algorithm {label!r}: module {module_name!r} has no "
                                 f"attribute {attr!r}") from None
    if not (isinstance(obj, type) and issubclass(obj, CueingAlgorithm)):
        raise AlgorithmError(f"algorithm {label!r}: {target} is not a subclass of "
                             "benchmark.CueingAlgorithm")
    return obj


def get_algorithm(name: str) -> type[CueingAlgorithm]:
    """Return the algorithm class for a registered name or a ``module:Class`` string.

    Raises
    ------
    ConfigError
        Unknown name (the message lists the registered ones).
    AlgorithmError
        The target cannot be imported or is not a ``CueingAlgorithm``.
    """
    if ":" in name:
        cls = _import_target(name, name)
        if not cls.name:
            cls.name = name
        return cls
    if name in _CLASSES:
        return _CLASSES[name]
    _load_entry_points()
    spec = _REGISTRY.get(name)
    if spec is None:
        known = ", ".join(s.name for s in available_algorithms()) or "none"
        raise ConfigError(f"unknown algorithm {name!r}; registered: {known} "
                          "(or give 'package.module:Class')")
    cls = _import_target(spec.entry_point, name)
    if cls.name != name:
        # a fresh subclass carries the registered name without mutating a shared class
        cls = type(cls.__name__, (cls,), {"name": name, "__module__": cls.__module__,
                                          "__doc__": cls.__doc__})
    _CLASSES[name] = cls
    return cls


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


def loadable_algorithms() -> list[AlgorithmSpec]:
    """Registered algorithms whose class imports; the others are warned about by name."""
    good = []
    for spec in available_algorithms():
        try:
            _import_target(spec.entry_point, spec.name)
        except (AlgorithmError, ConfigError) as exc:
            warnings.warn(f"skipping plugin {spec.name!r} from {spec.package}: {exc}",
                          PluginWarning, stacklevel=2)
            continue
        good.append(spec)
    return good
