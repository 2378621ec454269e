"""Plugin registry: entry points, module:Class strings, failures and duplicates."""

from __future__ import annotations

import subprocess
import sys
import warnings
from importlib import metadata

import numpy as np
import pytest
from cueing_bench import AlgorithmError, ConfigError, CueingProblem, get_algorithm, simulate
from cueing_bench.sim import algorithm_registry as registry
from helpers import make_step


def test_dummy_plugin_is_listed_with_its_package() -> None:
    out = subprocess.run([sys.executable, "-m", "cueing_bench", "list"], capture_output=True,
                         text=True, check=True).stdout
    line = next(ln for ln in out.splitlines() if "dummy_static" in ln)
    assert "cueing-bench-dummy" in line
    for name in ("classical", "lqr"):
        assert any(ln.strip().startswith(name) and "[cueing-bench]" in ln
                   for ln in out.splitlines())


def test_dummy_plugin_runs_like_a_builtin() -> None:
    prob = CueingProblem.from_preset("thesis")
    cls = get_algorithm("dummy_static")
    df = simulate(prob, cls(prob, tau_s=0.05), make_step(2.0))
    c = prob.plant.cushion
    final = 2.0 * c.mass_kg / (c.lever_m_per_rad * c.stiffness_Npm)
    assert df["theta_rad"].iloc[-1] == pytest.approx(final, rel=1e-6)


def test_module_class_string_without_installation(tmp_path, monkeypatch) -> None:
    (tmp_path / "my_cueing.py").write_text(
        "from cueing_bench import CueingAlgorithm\n"
        "class Zero(CueingAlgorithm):\n"
        "    def step(self, demand, future=None):\n"
        "        return 0.0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    cls = get_algorithm("my_cueing:Zero")
    prob = CueingProblem.from_preset("thesis")
    df = simulate(prob, cls(prob), make_step(1.0, duration_s=2.0))
    assert np.all(df["theta_rad"] == 0.0)


def test_bad_targets_are_clear_errors() -> None:
    with pytest.raises(AlgorithmError, match="not a subclass of cueing_bench.CueingAlgorithm"):
        get_algorithm("cueing_bench_dummy.faulty:NotAnAlgorithm")
    with pytest.raises(AlgorithmError, match="cannot import module 'no_such_mod'"):
        get_algorithm("no_such_mod:X")
    with pytest.raises(AlgorithmError, match="has no attribute 'Missing'"):
        get_algorithm("cueing_bench_dummy:Missing")
    with pytest.raises(ConfigError, match="unknown algorithm 'nope'.*registered: .*lqr"):
        get_algorithm("nope")


def test_failing_plugin_import_is_a_warning_naming_it(monkeypatch) -> None:
    registry.ALGORITHMS.specs()  # the entry points are read
    monkeypatch.setitem(registry.ALGORITHMS._specs, "broken_plugin",
                        registry.EntrySpec("broken_plugin", "no_such_pkg.mod:Algo", "evil"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        names = [s.name for s in registry.loadable_algorithms()]
    assert "broken_plugin" not in names and "lqr" in names
    assert any("broken_plugin" in str(w.message) for w in caught)


def test_duplicate_registration_warns(monkeypatch) -> None:
    registry.ALGORITHMS.specs()
    monkeypatch.setattr(registry.ALGORITHMS, "_specs", dict(registry.ALGORITHMS._specs))
    with pytest.warns(registry.PluginWarning, match="duplicates the one from cueing-bench"):
        registry.register("lqr", "cueing_bench_dummy:StaticGain", "someone")
    assert registry.ALGORITHMS.spec("lqr").target == "cueing_bench.algorithms.lqr:LQRWashout"


def test_builtins_use_the_same_entry_point_group() -> None:
    eps = {ep.name: ep for ep in metadata.entry_points(group="cueing_bench.algorithms")}
    for name in ("classical", "lqr", "mpc_osqp", "mpc_casadi", "mpc_qp"):
        assert eps[name].dist.name == "cueing-bench"
