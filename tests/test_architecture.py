"""The floor plan (SPEC 12.8): one import name, layered subpackages, no import cycle, no
inner module importing the facade, small modules. The layer order itself is the
import-linter contract in ``pyproject.toml`` (``lint-imports``, run by ``tox -e lint``);
these tests check what a contract does not say."""

from __future__ import annotations

from pathlib import Path

import cueing_bench
import grimp
import pytest

PACKAGE = "cueing_bench"
#: The longest a module of the package may be (lines).
MAX_MODULE_LINES = 600


@pytest.fixture(scope="module")
def graph() -> grimp.ImportGraph:
    return grimp.build_graph(PACKAGE, include_external_packages=False)


def test_no_import_cycle_anywhere(graph) -> None:
    # a direct import m -> n is on a cycle iff n reaches m back
    cycles = sorted((m, n) for m in graph.modules
                    for n in graph.find_modules_directly_imported_by(m)
                    if graph.chain_exists(importer=n, imported=m))
    assert not cycles, cycles


def test_no_inner_module_imports_the_facade(graph) -> None:
    importers = graph.find_modules_that_directly_import(PACKAGE)
    assert importers <= {f"{PACKAGE}.__main__"}, sorted(importers)


def test_the_layers_are_folders() -> None:
    root = Path(cueing_bench.__file__).parent
    folders = {p.name for p in root.iterdir() if (p / "__init__.py").is_file()}
    assert (root / "datasets" / "manifest.toml").is_file()  # the data package
    assert {"model", "data", "sim", "algorithms", "scoring", "results", "report",
            "runs"} <= folders
    top = {p.stem for p in root.glob("*.py")}
    # the top keeps only the facade, the entry points, the CLI and the lowest layer
    assert top <= {"__init__", "__main__", "_entry", "cli", "errors", "units", "tomlfile",
                   "registry"}, sorted(top)


def test_no_module_is_longer_than_the_limit() -> None:
    root = Path(cueing_bench.__file__).parent
    long = {str(p.relative_to(root)): n for p in root.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, long


def test_the_registry_imports_nothing_of_the_project(graph) -> None:
    assert graph.find_modules_directly_imported_by(f"{PACKAGE}.registry") == set()


def test_the_public_names_import_from_the_top_as_the_docs_show() -> None:
    import re

    root = Path(__file__).resolve().parents[1]
    for name in cueing_bench.__all__:
        assert getattr(cueing_bench, name) is not None, name
    # every `from cueing_bench import ...` line of the README and the docs resolves
    texts = [root / "README.md", *sorted((root / "docs").glob("*.md"))]
    seen = set()
    for path in texts:
        for names in re.findall(r"^\s*from cueing_bench import ([\w, ]+)$",
                                path.read_text(encoding="utf-8"), flags=re.M):
            for n in (x.strip() for x in names.split(",")):
                assert hasattr(cueing_bench, n), f"{path.name}: {n}"
                seen.add(n)
    assert {"CueingAlgorithm", "CueingProblem", "get_algorithm", "load_dataset", "simulate",
            "get_perception"} <= seen
    for n in ("CueingAlgorithm", "CueingProblem", "Tunable", "get_perception",
              "get_algorithm", "load_dataset", "simulate", "run", "PerceptionModel",
              "Dataset", "check_algorithm"):
        assert n in cueing_bench.__all__, n
