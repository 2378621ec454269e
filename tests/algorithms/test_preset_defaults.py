"""Per-preset defaults (SPEC 12.6): the 1 kHz table, its source, and how rows use it."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest
from cueing_bench import ConfigError, CueingProblem, get_algorithm
from cueing_bench.algorithms.design import DESIGN_DEFAULTS, REALTIME_PRESETS
from cueing_bench.runs.config import RunConfig
from cueing_bench.runs.planning import plan_run
from cueing_bench.sim.algorithm import CueingAlgorithm
from cueing_bench.sim.algorithm_registry import available_algorithms

ROOT = Path(__file__).resolve().parents[2]
TUNED = ROOT / "reports" / "studies" / "tune_realtime_tuned.toml"
#: the families the tune of record gave values to (classical kept its defaults)
TUNED_FROM = {"lqr": "lqr", "lqr_aw": "lqr_aw", "mpc_unconstrained": "mpc_unconstrained",
              "mpc_daqp": "mpc_daqp", "mpc_osqp": "mpc_daqp", "mpc_qp": "mpc_daqp",
              "mpc_casadi": "mpc_daqp", "mpc_casadi_nl": "mpc_daqp"}


def _tuned() -> dict[str, dict]:
    runfile = tomllib.loads(TUNED.read_text())
    return {v["algorithm"]: v["params"] for v in runfile["variants"]}


@pytest.mark.parametrize("name", sorted(TUNED_FROM))
def test_the_1khz_defaults_are_the_tune_of_record(name: str) -> None:
    cls = get_algorithm(name)
    best = _tuned()[TUNED_FROM[name]]
    for preset in REALTIME_PRESETS:
        assert cls.preset_defaults[preset] == best
        assert "examples/tune_realtime.toml" in cls.preset_defaults_source[preset]
        assert (ROOT / "examples" / "tune_realtime.toml").is_file()
        assert cls.defaults_for(preset) == {**cls.defaults, **best}
    # the other presets keep section 5's weights, thesis above all
    for preset in ("thesis", "default", "flight", "four_flap", "host60"):
        got = cls.defaults_for(preset)
        assert {k: got[k] for k in DESIGN_DEFAULTS} == DESIGN_DEFAULTS


def test_every_builtin_names_the_source_of_each_preset_default() -> None:
    for spec in available_algorithms():
        if not spec.builtin:
            continue
        cls = get_algorithm(spec.name)
        name = spec.name
        assert set(cls.preset_defaults) == set(cls.preset_defaults_source), name
        for preset, table in cls.preset_defaults.items():
            assert set(table) <= set(cls.defaults), (name, preset)
    classical = get_algorithm("classical")  # no trial beat its defaults: kept, named
    assert classical.preset_defaults == {"realtime": {}, "flight_realtime": {}}
    assert classical.defaults_for("realtime") == classical.defaults
    assert all(v.startswith("kept: examples/tune_realtime.toml")
               for v in classical.preset_defaults_source.values())


def test_an_instance_takes_the_presets_defaults_and_given_parameters_win() -> None:
    lqr = get_algorithm("lqr")
    at_1khz = lqr(CueingProblem.from_preset("realtime"))
    assert at_1khz.params["R"] == lqr.preset_defaults["realtime"]["R"]
    assert lqr(CueingProblem.from_preset("default")).params["R"] == 1e-4
    assert lqr(CueingProblem.from_preset("realtime"), R=1e-4).params["R"] == 1e-4


def test_rows_record_the_presets_defaults(tmp_path) -> None:
    def task(preset: str):
        cfg = RunConfig(preset=preset, algorithms=["lqr"], datasets=["thesis_step"],
                        out=tmp_path / preset)
        (t,) = plan_run(cfg).tasks
        return t
    rt, flight_rt, default = task("realtime"), task("flight_realtime"), task("default")
    assert rt.full_params["Q"] == get_algorithm("lqr").preset_defaults["realtime"]["Q"]
    assert flight_rt.full_params == rt.full_params
    assert default.full_params["Q"] == 5.5e6
    assert rt.params == {}  # nothing given: the table is the default, recorded in full


def test_an_unknown_key_in_the_table_is_one_line() -> None:
    class Bad(CueingAlgorithm):
        defaults = {"gain": 1.0}
        preset_defaults = {"realtime": {"gian": 2.0}}
        preset_defaults_source = {"realtime": "a typo"}

    with pytest.raises(ConfigError, match=r"preset_defaults\['realtime'\] names unknown "
                                          r"parameter\(s\) gian"):
        Bad(CueingProblem.from_preset("realtime"))
    assert Bad(CueingProblem.from_preset("default")).params["gain"] == 1.0
