"""One generic registry of named, lazily imported objects (Gymnasium's registry idiom).

The suite keeps three registries of this one kind: algorithms
(:mod:`cueing_bench.sim.algorithm_registry`, entry-point group
``cueing_bench.algorithms``), perception models (:mod:`cueing_bench.model.perception`,
``cueing_bench.perception``) and synthetic signal generators
(:mod:`cueing_bench.data.generators`, ``cueing_bench.generators``). Each name maps to a
``"package.module:attribute"`` target that is imported only when asked for.

- **One source of truth.** Built-in entries and plugins register the same way, through
  their distribution's entry points (the built-ins in this project's ``pyproject.toml``);
  :meth:`Registry.register` adds one at run time. An entry is *built-in* when the
  distribution that declares it is this suite's (:meth:`Registry.is_builtin`).
- **Close-match hints.** An unknown name raises the registry's ``unknown_error`` with the
  names it knows and, where one is close, "did you mean ...".
- **Failures are one line.** A target that cannot be imported, lacks its attribute or fails
  the registry's ``check`` raises ``load_error`` naming the entry and the cause, never a
  traceback; :meth:`Registry.loadable` lists the failures for a warning line.
- **Duplicates.** A second registration of a name under another target warns
  (:class:`PluginWarning`) and the first one wins.

This module is the lowest layer of the package: it imports nothing of the project, so
that every layer can resolve names through it. The domain modules pass in their own
error classes.
"""

from __future__ import annotations

import difflib
import importlib
import os
import sys
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Generic, NoReturn, TypeVar

__all__ = ["BUILTIN_DISTRIBUTION", "EntrySpec", "PluginWarning", "Registry",
           "caused_by_interrupt", "did_you_mean", "import_path", "import_target"]

#: The distribution whose entries are the built-in ones.
BUILTIN_DISTRIBUTION = "cueing-bench"

T = TypeVar("T")


class PluginWarning(UserWarning):
    """A plugin could not be loaded, or a name was registered twice."""


@dataclass(frozen=True)
class EntrySpec:
    """A registered entry: its name, ``module:attribute`` target and source distribution."""

    name: str
    target: str
    package: str

    @property
    def builtin(self) -> bool:
        """True for an entry of this suite's own distribution."""
        return self.package == BUILTIN_DISTRIBUTION

    @property
    def module(self) -> str:
        """The module part of the target."""
        return self.target.partition(":")[0]


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``"; did you mean X?"`` for the closest known name, or ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def import_path() -> list[str]:
    """The import path used for ``module:attribute`` targets: ``sys.path`` with the current
    directory first, as ``python -m`` has it (worker processes get the same path)."""
    cwd = os.getcwd()
    paths = [p for p in sys.path if p not in ("", cwd)]
    return [cwd, *paths]


def import_target(target: str, *, what: str, error: Callable[[str], Exception]) -> Any:
    """Import ``"package.module:attribute"`` (the attribute may be dotted).

    Parameters
    ----------
    target : str
        The target.
    what : str
        How to name it in a message (e.g. ``algorithm 'lqr'``).
    error : callable
        Builds the exception to raise from a one-line message.

    Raises
    ------
    Exception
        ``error(message)`` when the target is malformed, its module cannot be imported
        (for any reason, including an exception raised while importing it) or it lacks
        the attribute.
    """
    module_name, _, attr = target.partition(":")
    if not module_name or not attr:
        raise error(f"{what}: expected 'package.module:attribute', got {target!r}")
    cwd = os.getcwd()
    if cwd not in sys.path and "" not in sys.path:
        sys.path.insert(0, cwd)  # resolve against the current directory, as python -m does
    try:
        module = importlib.import_module(module_name)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        if caused_by_interrupt(exc):  # Ctrl-C inside a C extension's import: an interrupt
            raise KeyboardInterrupt from exc
        _import_failed(error, what, module_name, cwd, exc)
    obj: Any = module
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise error(f"{what}: module {module_name!r} has no attribute {attr!r}") from None
    return obj


class Registry(Generic[T]):
    """Names -> lazily imported objects, from entry points and explicit registration.

    Parameters
    ----------
    kind : str
        What an entry is, for messages (``algorithm``, ``perception model``).
    group : str
        The entry-point group read on first use.
    unknown_error : callable
        Builds the exception for an unknown name from its one-line message.
    load_error : callable
        Builds the exception for an entry that fails to load.
    check : callable, optional
        ``check(obj, what)`` returns the object to hand out (e.g. the object itself) or
        raises ``load_error`` itself when the object is not of the right kind.
    hint : str
        Appended to the message of an unknown name (e.g. the other ways to name one).
    """

    def __init__(self, kind: str, group: str, *, unknown_error: Callable[[str], Exception],
                 load_error: Callable[[str], Exception],
                 check: Callable[[Any, str], T] | None = None, hint: str = "") -> None:
        self.kind = kind
        self._hint = hint
        self.group = group
        self._unknown = unknown_error
        self._error = load_error
        self._check = check
        self._specs: dict[str, EntrySpec] = {}
        self._loaded: dict[str, T] = {}
        self._read_eps = False

    # ------------------------------------------------------------------ registration
    def _entry_points(self) -> None:
        if self._read_eps:
            return
        self._read_eps = True
        for ep in metadata.entry_points(group=self.group):
            package = ep.dist.name if ep.dist is not None else "unknown"
            self._add(EntrySpec(ep.name, ep.value, package), stacklevel=4)

    def _add(self, spec: EntrySpec, stacklevel: int) -> None:
        old = self._specs.get(spec.name)
        if old is not None:
            if old.target != spec.target:
                warnings.warn(f"{self.kind} {spec.name!r} from {spec.package} ({spec.target}) "
                              f"duplicates the one from {old.package} ({old.target}); "
                              "keeping the first", PluginWarning, stacklevel=stacklevel)
            return
        self._specs[spec.name] = spec

    def register(self, name: str, target: str, package: str = "local") -> None:
        """Register ``name`` for the ``"package.module:attribute"`` target (imported on
        first use). A name already registered under another target warns and keeps the
        first."""
        self._entry_points()
        self._add(EntrySpec(name, target, package), stacklevel=3)

    # ------------------------------------------------------------------ look-up
    def specs(self) -> list[EntrySpec]:
        """Every registered entry (built-in and plugins), sorted by name."""
        self._entry_points()
        return [self._specs[k] for k in sorted(self._specs)]

    def names(self) -> list[str]:
        """The registered names, sorted."""
        return [s.name for s in self.specs()]

    def spec(self, name: str) -> EntrySpec:
        """The entry registered as ``name``.

        Raises
        ------
        Exception
            ``unknown_error``: not registered (the message lists the registered names and
            a close match).
        """
        self._entry_points()
        spec = self._specs.get(name)
        if spec is None:
            known = self.names()
            raise self._unknown(f"unknown {self.kind} {name!r}{did_you_mean(name, known)} "
                                f"(registered: {', '.join(known) or 'none'}{self._hint})")
        return spec

    def is_builtin(self, name: str) -> bool:
        """True when ``name`` is registered by this suite's own distribution."""
        self._entry_points()
        spec = self._specs.get(name)
        return spec is not None and spec.builtin

    def resolve(self, target: str, what: str | None = None) -> T:
        """Import and check a ``"package.module:attribute"`` target (not cached)."""
        label = what or f"{self.kind} {target!r}"
        obj = import_target(target, what=label, error=self._error)
        return self._check(obj, label) if self._check is not None else obj

    def get(self, name: str) -> T:
        """The object registered as ``name`` (imported once, then cached)."""
        if name in self._loaded:
            return self._loaded[name]
        spec = self.spec(name)
        obj = self.resolve(spec.target, f"{self.kind} {name!r} from {spec.package}")
        self._loaded[name] = obj
        return obj

    def loadable(self) -> tuple[list[EntrySpec], list[tuple[EntrySpec, str]]]:
        """The entries whose target loads, and ``(entry, message)`` for those that do not
        (for a warning line each)."""
        good: list[EntrySpec] = []
        bad: list[tuple[EntrySpec, str]] = []
        for spec in self.specs():
            try:
                self.get(spec.name)
            except Exception as exc:
                bad.append((spec, str(exc)))
                continue
            good.append(spec)
        return good, bad


def caused_by_interrupt(exc: BaseException) -> bool:
    """The exception is, or was caused by, a Ctrl-C: a C extension whose import is
    interrupted raises ``ImportError`` from the ``KeyboardInterrupt``."""
    seen: set[int] = set()
    cur: BaseException | None = exc
    while cur is not None and id(cur) not in seen:
        if isinstance(cur, KeyboardInterrupt):
            return True
        seen.add(id(cur))
        cur = cur.__cause__ or cur.__context__
    return False


def _import_failed(error: Callable[[str], Exception], what: str, module_name: str, cwd: str,
                   exc: Exception) -> NoReturn:
    """Raise the one-line error of a module that cannot be imported."""
    if (isinstance(exc, ModuleNotFoundError) and exc.name is not None
            and module_name.startswith(exc.name)):
        raise error(f"{what}: cannot import module {module_name!r} (not found from "
                    f"{cwd}; add its folder to PYTHONPATH or install its package)") from None
    raise error(f"{what}: cannot import module {module_name!r} "
                f"({type(exc).__name__}: {exc})") from None
