"""Dataset loading and validation: every rule names the file, column and row."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from cueing_bench import DatasetError, load_dataset
from cueing_bench.data.catalog import builtin_datasets
from cueing_bench.data.dataset import Dataset
from cueing_bench.units import G0_MPS2

GOOD = "t,fx,fy,fz\n0,0,0,-9.80665\n0.01,0,0,-9.9\n0.02,0,0,-10.0\n0.03,0.1,0,-10.1\n"


def _write(tmp_path, text: str, name: str = "flight.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_good_csv_with_metadata(tmp_path) -> None:
    p = _write(tmp_path, "# name: my_flight\n# source: test log\n" + GOOD)
    ds = load_dataset(p)
    assert ds.name == "my_flight" and ds.source == "test log"
    assert ds.heave_demand_mps2 == pytest.approx([0.0, 9.9 - G0_MPS2, 10 - G0_MPS2,
                                                  10.1 - G0_MPS2])
    assert ds.surge_demand_mps2[-1] == pytest.approx(0.1)
    assert ds.sample_rate_hz == pytest.approx(100.0)


@pytest.mark.parametrize("text, pattern", [
    ("", "empty file"),
    ("# units: g\n", "empty file"),
    ("t,fx,fy,fz\n", "no data rows"),
    ("t,fx,fy,fz\n0,0,0,-9.8\n", "only one data row"),
    ("time,fz\n0,-9.8\n1,-9.8\n", "missing column 't'"),
    ("t,fx\n0,0\n1,0\n", "missing column 'fz'"),
    ("t,fz\n0,-9.8\n0.01,abc\n", r"column fz row 2 \(line 3\) is not a number \('abc'\)"),
    ("t,fz\n0,-9.8\n0.01,nan\n", r"column fz row 2 \(line 3\) is NaN"),
    ("t,fz\n0,-9.8\n0.01,inf\n", r"column fz row 2 \(line 3\) is not finite"),
    ("t,fz\n0,-9.8\n0.01,\n", r"column fz row 2 \(line 3\) is empty"),
    ("t,fz\n0,-9.8\n0.01,-9.8\n0.01,-9.8\n", r"column t row 3 \(line 4\) duplicates"),
    ("t,fz\n0,-9.8\n0.02,-9.8\n0.01,-9.8\n", r"column t row 3 \(line 4\) is before"),
    ("t,fz\n0,-9.8\n0.01,-9.8\n0.02,-9.8\n5.0,-9.8\n", r"column t row 4 \(line 5\) follows a gap"),
    ("# units: furlongs\nt,fz\n0,-9.8\n1,-9.8\n", "units 'furlongs' unknown; allowed"),
    ("t,fz\n0,-9.8\n0.01,-5000\n", r"column fz row 2 \(line 3\) is -5000 m/s\^2, above 100 g"),
    ("# units: g\nt,fz\n0,-1\n0.01,-101\n", r"column fz row 2 \(line 4\) is -101 g, above 100 g"),
])
def test_validation_rules(tmp_path, text: str, pattern: str) -> None:
    p = _write(tmp_path, text, "bad_input.csv")
    with pytest.raises(DatasetError, match=pattern) as info:
        load_dataset(p)
    assert "bad_input.csv" in str(info.value)


def test_g_units_equal_mps2(tmp_path) -> None:
    rng = np.random.default_rng(1)
    t = np.arange(200) * 0.01
    fz_g = -1.0 - 0.3 * rng.standard_normal(200)
    fx_g = 0.1 * rng.standard_normal(200)
    pd.DataFrame({"t": t, "fx": fx_g, "fz": fz_g}).to_csv(tmp_path / "g.csv", index=False)
    (tmp_path / "g_units.csv").write_text("# units: g\n" + (tmp_path / "g.csv").read_text())
    pd.DataFrame({"t": t, "fx": fx_g * G0_MPS2, "fz": fz_g * G0_MPS2}).to_csv(
        tmp_path / "si.csv", index=False, float_format="%.17g")
    a = load_dataset(tmp_path / "g_units.csv")
    b = load_dataset(tmp_path / "si.csv")
    assert np.allclose(a.heave_demand_mps2, b.heave_demand_mps2, rtol=0, atol=1e-12)
    assert np.allclose(a.surge_demand_mps2, b.surge_demand_mps2, rtol=0, atol=1e-12)


def test_parquet_and_platform_columns(tmp_path) -> None:
    t = np.arange(100) * 0.01
    fz = -G0_MPS2 - 2.0 * (t > 0.3)
    plat = -G0_MPS2 - 0.5 * (t > 0.3)
    pd.DataFrame({"t": t, "fz": fz, "fz_platform": plat}).to_parquet(tmp_path / "p.parquet")
    ds = load_dataset(tmp_path / "p.parquet")
    assert ds.heave_demand_mps2[-1] == pytest.approx(1.5)  # the seat cues the difference
    assert ds.heave_demand_mps2[0] == pytest.approx(0.0)


def test_unknown_name_lists_builtins() -> None:
    with pytest.raises(DatasetError, match="no such dataset.*thesis_step"):
        load_dataset("thesis_stpe")


def test_thesis_step_is_exact() -> None:
    ds = load_dataset("thesis_step")
    u = ds.heave_demand_mps2
    assert ds.kind == "step" and ds.step_time_s == 1.0 and ds.duration_s == pytest.approx(10.0)
    assert np.all(u[ds.t_s < 1.0 - 1e-12] == 0.0)
    assert np.all(u[ds.t_s >= 1.0 - 1e-12] == 2.0)
    for name, amp in (("step_8mps2", 8.0), ("step_10mps2", 10.0), ("step_neg_2mps2", -2.0)):
        assert load_dataset(name).heave_demand_mps2[-1] == amp


def test_every_builtin_loads_without_jsbsim(monkeypatch) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "jsbsim", None)  # import jsbsim would fail
    names = [d.name for d in builtin_datasets()]
    assert {"thesis_step", "step_8mps2", "step_10mps2", "step_neg_2mps2"} <= set(names)
    for name in names:
        ds = load_dataset(name)
        assert ds.duration_s <= 200.0 and np.all(np.isfinite(ds.heave_demand_mps2))
        assert builtin_datasets()[names.index(name)].purpose


def test_step_resampling_holds_and_trajectory_interpolates() -> None:
    from cueing_bench.data.dataset import Dataset

    t = np.array([0.0, 0.1, 0.2])
    step = Dataset.from_heave_demand("s", t, [0.0, 1.0, 1.0], kind="step")
    r = step.resample(0.05)
    assert list(r.heave_demand_mps2) == [0.0, 0.0, 1.0, 1.0, 1.0]
    traj = Dataset.from_heave_demand("s", t, [0.0, 1.0, 1.0])
    assert traj.resample(0.05).heave_demand_mps2 == pytest.approx([0, 0.5, 1, 1, 1])


def test_jsbsim_trajectories_are_listed_with_provenance() -> None:
    names = [d.name for d in builtin_datasets() if d.name.startswith("jsbsim_")]
    assert {"jsbsim_c172_elevator_doublet", "jsbsim_ah1s_flight_test",
            "jsbsim_737_cruise_steady_turn", "jsbsim_f16_pullup_pushover"} <= set(names)
    for name in names:
        ds = load_dataset(name)
        assert ds.duration_s <= 200.0
        for key in ("aircraft", "script", "jsbsim_version", "sample_time_s", "trim"):
            assert ds.metadata.get(key), (name, key)
        # level-ish flight reads about -1 g on z: the trimmed start is not a ground reaction
        assert -3 * G0_MPS2 < ds.f_mps2[0, 2] < 0.0
    f16 = load_dataset("jsbsim_f16_pullup_pushover")
    assert f16.heave_demand_mps2.max() > 2 * G0_MPS2  # heave peaks above 2 g


@pytest.mark.jsbsim
def test_regenerating_jsbsim_reproduces_committed_files(tmp_path) -> None:
    pytest.importorskip("jsbsim")
    import importlib.util
    import subprocess
    import sys

    from cueing_bench.data.catalog import datasets_dir

    spec = importlib.util.find_spec("jsbsim")
    assert spec is not None
    subprocess.run([sys.executable, str(datasets_dir() / "generate_jsbsim.py"), "--out",
                    str(tmp_path)], check=True, capture_output=True)
    for made in sorted(tmp_path.glob("*.csv")) + sorted(tmp_path.glob("v2/*.csv.gz")):
        committed = datasets_dir() / "trajectories" / made.relative_to(tmp_path)
        assert made.read_bytes() == committed.read_bytes(), made.name
    n_made = len(list(tmp_path.glob("*.csv"))) + len(list(tmp_path.glob("v2/*.csv.gz")))
    assert n_made == len(_flight_infos())
    manifest = (datasets_dir() / "flights_v2.toml").read_bytes()
    assert (tmp_path / "flights_v2.toml").read_bytes() == manifest


# ---------------------------------------------------------------- flight sets of the manifest
_PROVENANCE_KEYS = ("name", "source", "aircraft", "script", "jsbsim_version", "sample_time_s",
                    "window_s", "trim", "units", "signals", "description", "generator")
_TURN_1_FLIGHTS = {"jsbsim_c172_elevator_doublet", "jsbsim_ah1s_flight_test",
                   "jsbsim_737_cruise_steady_turn", "jsbsim_f16_pullup_pushover"}


def _flight_infos():
    return [d for d in builtin_datasets() if d.group == "flight"]


def test_every_manifest_entry_loads_with_purpose_and_source() -> None:
    infos = builtin_datasets()
    assert len({d.name for d in infos}) == len(infos)
    for info in infos:
        ds = load_dataset(info.name)
        assert ds.name == info.name
        assert ds.t_s.size >= 2 and np.all(np.isfinite(ds.f_mps2)), info.name
        assert info.purpose and info.source, info.name


def test_suite_v1_stays_the_17_sets_of_turn_1() -> None:
    v1 = builtin_datasets(suite="v1")
    assert len(v1) == 17
    assert {d.name for d in v1 if d.group == "flight"} == _TURN_1_FLIGHTS
    synthetic = {d.name for d in builtin_datasets() if d.group == "synthetic"}
    assert {d.name for d in v1 if d.group == "synthetic"} == synthetic
    for info in builtin_datasets():
        if info.name.startswith("jsbsim_") and info.name not in _TURN_1_FLIGHTS:
            assert info.suites == (), info.name  # the round-2 flights: named runs only


def test_default_suite_is_v2_flights_plus_the_synthetic_diagnostics() -> None:
    default = builtin_datasets(default_run_only=True)
    assert default == builtin_datasets(suite="v2")
    flights = [d for d in default if d.group == "flight"]
    assert all(d.name.startswith("v2_") for d in flights)
    assert {d.name for d in default if d.group == "synthetic"} == {
        d.name for d in builtin_datasets() if d.group == "synthetic"}
    assert all(d.klass == "synthetic" for d in default if d.group == "synthetic")
    with pytest.raises(DatasetError, match="unknown suite 'v3'"):
        builtin_datasets(suite="v3")


def test_every_entry_states_its_class_and_suites() -> None:
    for info in builtin_datasets():
        assert "class" in info.entry and "suites" in info.entry, info.name
        assert set(info.suites) <= {"v1", "v2"}, info.name
        if info.group == "flight":
            assert info.entry.get("split") in ("train", "test"), info.name


# ------------------------------------------------------------------ the v2 flight corpus
def _v2_flights():
    return [d for d in builtin_datasets(suite="v2") if d.group == "flight"]


def test_v2_corpus_is_a_population_of_classes_and_aircraft() -> None:
    """SPEC 12.6 / issue 23: >= 60 flights, >= 10 aircraft, >= 7 classes, every class
    >= 6 flights from >= 3 aircraft; no two files from the same script and seed."""
    flights = _v2_flights()
    assert len(flights) >= 60
    aircraft = {d.entry["aircraft"] for d in flights}
    assert len(aircraft) >= 10
    by_class: dict[str, list] = {}
    for d in flights:
        by_class.setdefault(d.klass, []).append(d)
    assert len(by_class) >= 7
    for klass, members in by_class.items():
        assert len(members) >= 6, klass
        assert len({d.entry["aircraft"] for d in members}) >= 3, klass
    keys = [(load_dataset(d.name).metadata["script"].split(":")[0], d.entry["seed"])
            for d in flights]
    assert len(set(keys)) == len(keys)
    # the header agrees with the manifest
    for d in flights:
        meta = load_dataset(d.name).metadata
        assert meta["class"] == d.klass and meta["split"] == d.split, d.name
        assert meta["aircraft"] == d.entry["aircraft"] and int(meta["seed"]) == d.entry["seed"]


def test_v2_split_keeps_each_aircraft_in_one_half_and_every_class_in_both() -> None:
    flights = _v2_flights()
    halves: dict[str, set[str]] = {}
    for d in flights:
        halves.setdefault(d.entry["aircraft"], set()).add(d.split)
    assert all(len(h) == 1 for h in halves.values()), halves
    test_aircraft = {a for a, h in halves.items() if h == {"test"}}
    assert len(test_aircraft) >= 3
    for klass in {d.klass for d in flights}:
        splits = [d.split for d in flights if d.klass == klass]
        assert "train" in splits and "test" in splits, klass
    n_test = sum(d.split == "test" for d in flights)
    assert 0.25 <= n_test / len(flights) <= 0.5


@pytest.mark.parametrize("info", _v2_flights(), ids=lambda d: d.name)
def test_every_v2_flight_passes_the_trim_rule(info) -> None:
    """SPEC 12.1: recording starts after the trim's transient, before the manoeuvre."""
    from cueing_bench import CueingProblem
    from cueing_bench.data.onset import onset_share

    share, bound, _ = onset_share(CueingProblem.from_preset("default"), load_dataset(info.name))
    assert share <= bound, (info.name, share, bound)
    assert "trim_s" not in info.entry


@pytest.mark.parametrize("info", _flight_infos(), ids=lambda d: d.name)
def test_flight_csv_provenance_and_honest_window(info) -> None:
    import gzip

    from cueing_bench.data.catalog import datasets_dir

    path = datasets_dir() / info.entry["file"]
    header = {}
    text = (gzip.decompress(path.read_bytes()).decode() if path.suffix == ".gz"
            else path.read_text())
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        key, _, value = line.lstrip("# ").partition(":")
        header[key.strip()] = value.strip()
    for key in _PROVENANCE_KEYS:
        assert header.get(key), (info.name, key)
    assert header["name"] == info.name and header["units"] == "m/s^2"
    assert header["jsbsim_version"] in info.source and header["aircraft"] in info.source
    if any(w in info.name for w in ("runway", "takeoff", "landing")):
        assert "gear reaction" in header.get("ground", ""), info.name  # say it is on the ground
    ds = load_dataset(info.name)
    assert 0.0 < ds.duration_s <= 200.0
    dt = np.diff(ds.t_s)
    assert float(dt.min()) > 0.0 and float(dt.max()) < 1.01 * float(np.median(dt))  # no gaps
    assert abs(float(np.median(dt)) - float(header["sample_time_s"])) < 1e-4


@pytest.mark.parametrize("info", _flight_infos(), ids=lambda d: d.name)
def test_flight_sets_follow_the_sign_convention(info) -> None:
    """SPEC section 1: z down, level flight reads about -1 g, a pull-up reads more negative."""
    ds = load_dataset(info.name)
    fz = ds.f_mps2[:, 2]
    assert np.all(np.isfinite(ds.f_mps2))
    # the window starts trimmed (or at rest on the gear), not in free fall or a ground impact
    assert -3 * G0_MPS2 < fz[0] < -0.5 * G0_MPS2, info.name
    # plausible: mostly pressed into the seat (push-overs may read fz > 0), peaks below 8 g
    assert np.median(fz) < -0.5 * G0_MPS2 and np.abs(ds.f_mps2).max() < 8 * G0_MPS2, info.name
    assert ds.heave_demand_mps2 == pytest.approx(-(fz + G0_MPS2))
    assert ds.surge_demand_mps2 == pytest.approx(ds.f_mps2[:, 0])


def test_level_segments_read_minus_one_g_and_pull_ups_more() -> None:
    # trimmed straight and level before the inputs: within 1 % of -g0 on z, sideways force ~0
    for name, t_end in (("jsbsim_c172_elevator_doublet", 2.5), ("jsbsim_f16_pullup_pushover", 3.5),
                        ("jsbsim_t38_turn_entry", 1.5), ("jsbsim_a320_thrust_change", 3.5),
                        ("jsbsim_c182_rudder_doublet", 1.5)):
        ds = load_dataset(name)
        level = ds.f_mps2[ds.t_s < t_end]
        assert np.all(np.abs(level[:, 2] + G0_MPS2) < 0.01 * G0_MPS2), name
        assert np.all(np.abs(level[:, 1]) < 0.05), name
    # at rest on the runway the gear carries 1 g
    rest = load_dataset("jsbsim_737_runway_roll")
    assert np.abs(rest.f_mps2[rest.t_s < 2.0, 2] + G0_MPS2).max() < 0.01 * G0_MPS2
    # pulling into a turn or a climb presses the pilot into the seat: fz more negative than -g0
    turn = load_dataset("jsbsim_t38_turn_entry")
    assert turn.f_mps2[(turn.t_s > 8) & (turn.t_s < 18), 2].max() < -1.3 * G0_MPS2
    x15 = load_dataset("jsbsim_x15_boost_climb")
    assert x15.f_mps2[:, 2].min() < -2.5 * G0_MPS2 and x15.f_mps2[:, 0].min() > 0.8 * G0_MPS2


def test_new_flight_sets_exercise_lateral_and_surge() -> None:
    def peak(name, axis):
        return float(np.abs(load_dataset(name).f_mps2[:, axis]).max())

    lateral = ("jsbsim_737_rudder_kick", "jsbsim_c182_rudder_doublet", "jsbsim_t38_turn_entry",
               "jsbsim_c172_takeoff_climb")
    surge = ("jsbsim_737_runway_roll", "jsbsim_t37_takeoff", "jsbsim_t38_afterburner",
             "jsbsim_a320_thrust_change", "jsbsim_x15_boost_climb")
    assert all(peak(n, 1) > 1.5 for n in lateral)
    assert all(peak(n, 0) > 1.5 for n in surge)
    # runway roll and take-off: small heave demand (issue 12)
    for name in ("jsbsim_737_runway_roll", "jsbsim_t37_takeoff"):
        u = load_dataset(name).heave_demand_mps2
        assert np.sqrt(np.mean(u**2)) < 0.5, name


def test_tuning_split_marks_every_flight_set() -> None:
    """The hand-made flights' split (issue 13); the v2 corpus has its own rule (below)."""
    flights = [d for d in _flight_infos() if "v2" not in d.suites]
    splits = {d.name: d.entry.get("split") for d in flights}
    assert set(splits.values()) <= {"train", "test"}, splits
    assert None not in splits.values()
    test = [n for n, s in splits.items() if s == "test"]
    train = [n for n, s in splits.items() if s == "train"]
    assert len(test) >= 4 and abs(len(test) - len(train)) <= 1
    for info in builtin_datasets():
        if info.group == "synthetic":
            assert "split" not in info.entry, info.name  # synthetic sets always train

    def aircraft(names):
        return {load_dataset(n).metadata["aircraft"] for n in names}

    # both halves mix aircraft and signal sizes (peak heave demand below and above 0.3 g)
    assert len(aircraft(test)) >= 4 and len(aircraft(train)) >= 4

    def peaks(names):
        return [float(np.abs(load_dataset(n).heave_demand_mps2).max()) for n in names]

    for half in (test, train):
        p = peaks(half)
        assert min(p) < 0.3 * G0_MPS2 < max(p), half


def test_gzip_csv_loads_and_a_corrupt_one_is_a_clear_error(tmp_path) -> None:
    import gzip

    good = tmp_path / "flight.csv.gz"
    good.write_bytes(gzip.compress(("# source: test\n" + GOOD).encode()))
    ds = load_dataset(good)
    assert ds.name == "flight" and ds.heave_demand_mps2[-1] == pytest.approx(10.1 - G0_MPS2)
    bad = tmp_path / "broken.csv.gz"
    bad.write_bytes(gzip.compress(GOOD.encode())[:-12])  # truncated
    with pytest.raises(DatasetError, match=r"broken\.csv\.gz: cannot read"):
        load_dataset(bad)
    flipped = bytearray(gzip.compress(("# source: test\n" + GOOD * 20).encode()))
    flipped[20:30] = bytes(10)  # corrupt deflate data: zlib.error inside gzip
    corrupt = tmp_path / "corrupt.csv.gz"
    corrupt.write_bytes(bytes(flipped))
    with pytest.raises(DatasetError, match=r"corrupt\.csv\.gz: cannot read"):
        load_dataset(corrupt)
    notgz = tmp_path / "plain.csv.gz"
    notgz.write_text(GOOD)
    with pytest.raises(DatasetError, match=r"plain\.csv\.gz: cannot read"):
        load_dataset(notgz)


def test_dataset_samples_are_read_only_and_the_callers_stay_theirs() -> None:
    """A dataset's samples cannot be written (its content hash is computed once), and a
    writable array given to it is copied, not frozen."""
    import pickle

    t = np.linspace(0.0, 1.0, 11)
    f = np.zeros((11, 3))
    f[:, 2] = -9.80665
    ds = Dataset("mine", t, f)
    assert t.flags.writeable and f.flags.writeable
    with pytest.raises(ValueError, match="read-only"):
        ds.f_mps2[0, 2] = 0.0
    first = ds.content_hash()
    f[0, 2] = 5.0  # the caller's own array: the dataset kept a copy
    assert ds.f_mps2[0, 2] == -9.80665
    assert ds.content_hash() == first == Dataset("mine", t, ds.f_mps2).content_hash()
    back = pickle.loads(pickle.dumps(ds))
    assert not back.t_s.flags.writeable and not back.f_mps2.flags.writeable
    assert back.content_hash() == first
    other = Dataset("mine", t, f)  # the edited samples hash differently
    assert other.content_hash() != first
