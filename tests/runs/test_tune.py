"""cuebench tune (cueing_bench.runs.tune): equal budget, reproducible studies from a seed,
resume, held-out scores, and bad files as one-line exit-2 errors."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from cueing_bench.report.leaderboard import shifted_geometric_mean
from cueing_bench.results.table import read_results
from helpers import assert_only_line_error, run_cli

TUNE = """
out = "{out}"
algorithms = ["classical", "lqr"]
trials = {trials}
batch = 2
seed = 7
jobs = 2
train = ["thesis_step", "sine_1hz", "jsbsim_c172_elevator_doublet"]
test = ["jsbsim_737_rudder_kick", "step_8mps2"]
[space.lqr]
Q = {{ low = 1e5, high = 1e8 }}
"""


def _trial_params(out: Path) -> dict[str, list[dict]]:
    import optuna

    storage = f"sqlite:///{out / 'tune.db'}"
    got = {}
    for name in ("classical", "lqr"):
        study = optuna.load_study(study_name=name, storage=storage)
        got[name] = [t.params for t in study.trials]
    return got


@pytest.fixture(scope="module")
def tune_dirs(tmp_path_factory) -> tuple[Path, Path, Path]:
    pytest.importorskip("optuna")
    d = tmp_path_factory.mktemp("tune")
    a, b, c = d / "a", d / "b", d / "c"
    for out, trials in ((a, 3), (b, 3), (c, 2)):
        spec = d / f"{out.name}.toml"
        spec.write_text(TUNE.format(out=out, trials=trials))
        proc = run_cli("tune", str(spec), "-q")
        assert proc.returncode == 0, proc.stderr
    # resume c from 2 to 3 trials
    spec = d / "c.toml"
    spec.write_text(TUNE.format(out=c, trials=3))
    assert run_cli("tune", str(spec), "-q").returncode == 0
    return a, b, c


def test_a_seed_reproduces_the_study_and_a_resume_continues_it(tune_dirs) -> None:
    a, b, c = tune_dirs
    pa, pb, pc = _trial_params(a), _trial_params(b), _trial_params(c)
    assert pa == pb
    assert pa == pc
    assert all(len(v) == 3 for v in pa.values())  # the same budget for every algorithm
    assert all(1e5 <= p["Q"] <= 1e8 for p in pa["lqr"])


def test_tune_outputs_and_held_out_scores(tune_dirs) -> None:
    a, _, _ = tune_dirs
    summary = json.loads((a / "tune.json").read_text())
    res = read_results(a)
    for algo in ("classical", "lqr"):
        tuned = res[(res["algorithm"] == algo) & (res["variant"] == "tuned")
                    & res["dataset"].isin(["jsbsim_737_rudder_kick", "step_8mps2"])]
        assert len(tuned) == 2
        scored = tuned[tuned["nothing_to_cue"] != 1.0]  # left out, as the leaderboard does
        assert 1 <= len(scored) <= 2
        assert summary["summary"][algo]["tuned_test"] == pytest.approx(
            shifted_geometric_mean(scored["cue_nrmse"]), rel=1e-9)
        # the held-out sets were never used by a trial
        trials = res[(res["algorithm"] == algo) & res["variant"].str.startswith("trial")]
        assert not set(trials["dataset"]) & {"jsbsim_737_rudder_kick", "step_8mps2"}
        # three trials, trial 0 the defaults (no rows) where they lie inside the space
        assert trials["variant"].nunique() == 3 - (algo not in
                                                   summary["defaults_outside_space"])
    md = (a / "tune.md").read_text()
    assert "default vs tuned" in md
    for algo in ("classical", "lqr"):  # Optuna's figures, linked from tune.md
        for kind in ("history", "importance"):
            name = f"figures/tune_{kind}_{algo}.png"
            assert f"]({name})" in md and (a / name).stat().st_size > 5000
        # the held-out warning is raised exactly when tuned is worse than the default
        s = summary["summary"][algo]
        assert any(w.startswith(f"{algo}:") for w in summary["warnings"]) == (
            s["tuned_test"] > s["default_test"])
    run = run_cli("run", "--config", str(a / "tuned.toml"), "--out", str(a / "again"),
               "--no-report", "-q")
    assert run.returncode == 0, run.stderr
    again = read_results(a / "again")
    lqr = again[(again["algorithm"] == "lqr") & (again["variant"] == "tuned")]
    ref = res[(res["algorithm"] == "lqr") & (res["variant"] == "tuned")
              & res["dataset"].isin(lqr["dataset"])]
    assert np.allclose(np.sort(lqr["sensed_nrmse"]), np.sort(ref["sensed_nrmse"]), rtol=1e-12)


@pytest.mark.parametrize("body, pattern", [
    ('algorithms = ["lqr"]\n[space.lqr]\nQx = { low = 1, high = 2 }\n', "not a tunable"),
    ('algorithms = ["lqr"]\n[space.lqr]\nQ = { low = 1, high = 1e12 }\n',
     "outside the declared range"),
    ('algorithms = ["lqr"]\ntrials = 0\n', "trials must be"),
    ('algorithms = ["lqr"]\ntrain = []\n', "train must be a non-empty"),
    ('algorithms = ["lqr"]\ntrain = ["thesis_step"]\ntest = ["thesis_step"]\n',
     "in both train and test"),
    ('algorithms = ["none"]\n', "declares no tunable"),
    ('algorithms = ["lqr"]\nexecutor = "dask"\nscheduler = "tcp://127.0.0.1:9"\n'
     'train = ["thesis_step"]\ntest = ["sine_2hz"]\ntrials = 1\n', "scheduler"),
])
def test_bad_tune_files_are_one_line_errors(tmp_path, body, pattern) -> None:
    pytest.importorskip("optuna")
    f = tmp_path / "bad.toml"
    f.write_text(f'out = "{tmp_path / "out"}"\n' + body)
    assert_only_line_error(run_cli("tune", str(f)), pattern)
    assert not (tmp_path / "out" / "results.csv").exists()


def test_the_defaults_stay_when_no_trial_beats_them(tmp_path) -> None:
    """A space narrowed far from the defaults (a 100x smaller Q, a 100x larger theta
    weight: a flap that hardly moves) cannot beat them: the tuned rows are the defaults,
    and tune.md and tune.json say so."""
    pytest.importorskip("optuna")
    spec = tmp_path / "t.toml"
    spec.write_text(f"""
out = "{tmp_path / 'out'}"
algorithms = ["lqr"]
trials = 2
seed = 3
jobs = 1
train = ["thesis_step", "sine_1hz"]
test = ["step_8mps2"]
[space.lqr]
Q = {{ low = 5.5e4, high = 5.6e4 }}
r1 = {{ low = 1.2e6, high = 1.25e6 }}
r2 = {{ low = 1e1, high = 1.1e1 }}
R = {{ low = 1e-4, high = 1.1e-4 }}
Q_sus = {{ low = 1e-5, high = 1.1e-5 }}
""")
    proc = run_cli("tune", str(spec), "-q")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    summary = json.loads((out / "tune.json").read_text())
    assert summary["defaults_kept"] == ["lqr"]
    assert summary["best"]["lqr"] == {"Q": 5.5e6, "r1": 1.25e4, "r2": 1e3, "R": 1e-4,
                                      "Q_sus": 0.0}  # section 5's, written out
    md = (out / "tune.md").read_text()
    assert "its defaults (no trial beat them" in md
    assert "its defaults lie outside the search space (Q = 5500000.0 not in" in md
    assert summary["defaults_outside_space"]["lqr"][0].startswith("Q = 5500000.0 not in")
    res = read_results(out)
    res = res[res["algorithm"] == "lqr"]
    trials = res[res["variant"].str.startswith("trial")]
    default = res[(res["variant"] == "default") & res["dataset"].isin(trials["dataset"])]
    objective = {v: shifted_geometric_mean(g["cue_nrmse"]) for v, g in trials.groupby("variant")}
    assert len(objective) == 2
    assert min(objective.values()) > shifted_geometric_mean(default["cue_nrmse"])  # premise
    held = res[res["dataset"] == "step_8mps2"].set_index("variant")["cue_nrmse"]
    assert held["tuned"] == held["default"]


def test_section5_defaults_bypass_the_presets_table(tmp_path) -> None:
    """defaults = "section5": at realtime the default rows run section 5's weights, not
    the 1 kHz table (so the tune that made the table reruns against what it replaced)."""
    from cueing_bench.runs.tune import TuneSpec, _Tuner

    body = ('algorithms = ["lqr"]\npreset = "realtime"\ntrain = ["thesis_step"]\n'
            'test = ["sine_2hz"]\ntrials = 1\n')
    for mode, q in (("preset", None), ("section5", 5.5e6)):
        spec = TuneSpec.from_dict(
            {**tomllib.loads(body), "defaults": mode, "out": str(tmp_path / mode)}, "t.toml")
        (task,) = [t for t in _Tuner(spec).plan(["lqr"], [], ["thesis_step"], True).tasks]
        from cueing_bench import get_algorithm
        table_q = get_algorithm("lqr").preset_defaults["realtime"]["Q"]
        assert task.full_params["Q"] == (table_q if q is None else q)
    with pytest.raises(Exception, match="defaults must be one of preset, section5"):
        TuneSpec.from_dict({**tomllib.loads(body), "defaults": "thesis"}, "t.toml")


def test_the_defaults_are_trial_0_and_tuned_is_never_worse_on_training(tmp_path) -> None:
    """A 4-trial tune (``--trials`` over the file's 1): trial 0 of the classical study is
    its defaults with the objective recomputed here from the default rows, the sampled
    trials are the other three, and no algorithm's tuned training score is worse than its
    default one; the progress says ``trial k/4``."""
    import optuna

    spec = tmp_path / "t.toml"
    spec.write_text(f"""
out = "{tmp_path / 'out'}"
algorithms = ["classical", "lqr"]
trials = 1
seed = 11
jobs = 2
train = ["thesis_step", "sine_1hz", "jsbsim_c172_elevator_doublet"]
test = ["step_8mps2"]
""")
    proc = run_cli("tune", str(spec), "--trials", "4", "--figure-format", "png,pdf")
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "out"
    for kind in ("history", "importance"):
        assert (out / "figures" / f"tune_{kind}_lqr.pdf").read_bytes()[:5] == b"%PDF-"
    for k in range(1, 5):
        assert f"classical: trial {k}/4 " in proc.stderr
    assert "classical: trial 1/4 (the defaults)" in proc.stderr
    res = read_results(out)
    summary = json.loads((out / "tune.json").read_text())
    for algo in ("classical", "lqr"):
        s = summary["summary"][algo]
        assert s["tuned_train"] <= s["default_train"]
        default = res[(res["algorithm"] == algo) & (res["variant"] == "default")
                      & res["dataset"].isin(["thesis_step", "sine_1hz",
                                             "jsbsim_c172_elevator_doublet"])]
        scored = default[default["nothing_to_cue"] != 1.0]
        assert s["default_train"] == pytest.approx(
            shifted_geometric_mean(scored["cue_nrmse"]), rel=1e-12)
    study = optuna.load_study(study_name="classical", storage=f"sqlite:///{out / 'tune.db'}")
    assert len(study.trials) == 4
    from cueing_bench import get_algorithm

    cls_ = get_algorithm("classical")
    zero = study.trials[0]
    assert zero.params == {k: cls_.defaults_for("default")[k] for k in zero.params}
    assert zero.value == pytest.approx(summary["summary"]["classical"]["default_train"],
                                       rel=1e-12)
    sampled = res[(res["algorithm"] == "classical") & res["variant"].str.startswith("trial")]
    assert sorted(sampled["variant"].unique()) == ["trial0001", "trial0002", "trial0003"]
    # lqr's defaults lie outside its declared space (Q_sus = 0 on a log range)
    assert "lqr" in summary["defaults_outside_space"]


def test_trials_option_is_checked(tmp_path) -> None:
    spec = tmp_path / "t.toml"
    spec.write_text(f'out = "{tmp_path / "out"}"\nalgorithms = ["lqr"]\n')
    assert_only_line_error(run_cli("tune", str(spec), "--trials", "0"),
                           "--trials must be an integer from 1 to")
    assert not (tmp_path / "out").exists()


RESUME = """
out = "{out}"
algorithms = ["lqr"]
trials = {trials}
seed = {seed}
batch = 1
jobs = 1
train = {train}
test = ["step_8mps2"]
[space.lqr]
Q = {{ low = {low}, high = 1e8 }}
"""


def _resume_file(path: Path, out: Path, **kw) -> Path:
    args = {"trials": 2, "seed": 7, "train": '["thesis_step", "sine_1hz"]', "low": 1e5, **kw}
    path.write_text(RESUME.format(out=out, **args))
    return path


@pytest.fixture(scope="module")
def tuned_once(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("resume")
    proc = run_cli("tune", str(_resume_file(d / "t.toml", d / "out")), "-q")
    assert proc.returncode == 0, proc.stderr
    return d / "out"


@pytest.mark.parametrize("change, named", [
    ({"seed": 8}, "seed 7 -> 8"),
    ({"low": 1.46e6}, "space.Q"),
    ({"train": '["thesis_step"]'}, 'train ["thesis_step", "sine_1hz"] -> ["thesis_step"]'),
    ({"trials": 1}, "already holds 2 finished trials"),
])
def test_a_resume_under_another_spec_is_refused_before_any_work(tuned_once, tmp_path, change,
                                                                named) -> None:
    import shutil

    out = tmp_path / "out"
    shutil.copytree(tuned_once, out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = run_cli("tune", str(_resume_file(tmp_path / "t.toml", out, **change)))
    assert_only_line_error(proc, named)
    assert "start afresh" in proc.stderr or "raise trials" in proc.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_a_damaged_study_storage_is_one_line_and_left_as_it_was(tuned_once, tmp_path) -> None:
    import shutil

    out = tmp_path / "out"
    shutil.copytree(tuned_once, out)
    db = out / "tune.db"
    db.write_bytes(b"SQLite format 3\x00" + b"\x13" * 3000)
    damaged = db.read_bytes()
    proc = run_cli("tune", str(_resume_file(tmp_path / "t.toml", out)))
    assert_only_line_error(proc, "tune.db: not a readable Optuna study storage")
    assert db.read_bytes() == damaged
