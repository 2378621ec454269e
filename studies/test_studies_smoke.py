"""Smoke test of the study scripts (their own, outside the unit tests: ``tox`` runs it
after them, ``pytest studies`` alone). A study takes minutes to hours, so this does not
run one: it imports every script (no study starts: each runs only under ``__main__``) and
parses ``--help`` of every script that has options, so that a renamed module, function
or option of the suite breaks here and not on the day of a study."""

from __future__ import annotations

import importlib.util
import runpy
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SCRIPTS = sorted(p for p in HERE.glob("*.py") if not p.name.startswith("test_"))


@pytest.fixture(autouse=True)
def _studies_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(HERE))  # the scripts import _closed_loop


def test_every_study_script_is_covered() -> None:
    assert len(SCRIPTS) >= 15
    for path in SCRIPTS:
        if path.name.startswith("_"):
            continue
        text = path.read_text(encoding="utf-8")
        assert 'if __name__ == "__main__":' in text, f"{path.name} runs on import"


@pytest.mark.parametrize("path", SCRIPTS, ids=[p.stem for p in SCRIPTS])
def test_a_study_imports_and_parses_its_options(path, monkeypatch, capsys) -> None:
    spec = importlib.util.spec_from_file_location(f"study_{path.stem}", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)  # (dataclasses look it up)
    spec.loader.exec_module(module)  # every name the script imports from the suite exists
    if "argparse" not in path.read_text(encoding="utf-8"):
        return
    monkeypatch.setattr(sys, "argv", [str(path), "--help"])
    with pytest.raises(SystemExit) as stop:
        runpy.run_path(str(path), run_name="__main__")
    assert stop.value.code == 0
    assert "usage:" in capsys.readouterr().out
