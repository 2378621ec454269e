"""The compiled flap drive against the Python reference, bit for bit (SPEC 3, 12.5)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from cueing_bench.model import flap_kernel
from cueing_bench.model.flap_drive import FlapSimulator
from cueing_bench.model.plant import CamMap, GSeatPlant, _interp
from cueing_bench.model.problem import CueingProblem

#: A coarse measured-style cam (three points) besides the stand-in's 0.01 deg table.
COARSE = CamMap(np.array([0.0, 60.0, 136.5]), np.array([0.0, 8.0, 16.5]), "coarse")


def _plants() -> list[tuple[str, GSeatPlant, float]]:
    out = []
    for preset in ("thesis", "default", "realtime", "flight", "four_flap"):
        for kw in ({}, {"drive_shaping": False}, {"quantum_at": "off"},
                   {"quantum_at": "motor"}, {"quantum_at": "off", "drive_shaping": False}):
            prob = CueingProblem.from_preset(preset, **kw)
            base = prob.simulated_plant
            for label, plant in (("", base),
                                 ("mismatched", dataclasses.replace(base, drive_cam=COARSE)),
                                 ("coarse", dataclasses.replace(base, cam=COARSE))):
                out.append((f"{preset}{kw}{label}", plant, prob.dt_s))
    return out


PLANTS = _plants()


def _bits(x: float) -> bytes:
    return np.float64(x).tobytes()  # tells -0.0 from 0.0


@pytest.mark.parametrize(("label", "plant", "dt"), PLANTS, ids=[p[0] for p in PLANTS])
def test_advance_is_the_reference_bit_for_bit(label: str, plant: GSeatPlant, dt: float) -> None:
    rng = np.random.default_rng(abs(hash(label)) % 2**32)
    sim = FlapSimulator(plant)
    row = flap_kernel.pack_plant([plant], dt)[0]
    tm = plant.limits.theta_max_rad
    for _ in range(600):
        theta = float(rng.choice([0.0, -0.0, tm, rng.uniform(0, tm)]))
        v = float(rng.choice([0.0, rng.normal(0, 1.0), rng.normal(0, 0.05)]))
        cmd = float(rng.choice([theta + rng.normal(0, 1e-3), rng.uniform(-0.1, tm + 0.1),
                                theta, 0.0, -0.0, tm, theta + rng.normal(0, 0.02)]))
        sim.theta_rad, sim.velocity_radps = theta, v
        want = sim.advance(cmd, dt)
        got = flap_kernel.advance_packed(row, theta, v, cmd)
        assert (_bits(got[0]), _bits(got[1]), got[2]) == (_bits(want[0]), _bits(want[1]),
                                                          want[2]), (theta, v, cmd)


@pytest.mark.parametrize("back", [1, 2, 3])
def test_a_run_buffer_replays_the_reference_and_its_feedback(back: int) -> None:
    prob = CueingProblem.from_preset("default")
    plant, dt = prob.simulated_plant, prob.dt_s
    n = 400
    cmds = 0.15 * np.abs(np.sin(np.arange(n) * 0.05)) + 0.02 * np.sin(np.arange(n) * 1.3)
    sim = FlapSimulator(plant)
    ref = np.array([sim.advance(float(c), dt) for c in cmds])
    run = flap_kernel.run_buffer(flap_kernel.pack_plant([plant], dt), n, np.zeros(1), back)
    feedback = [flap_kernel.step_one(run.buf, float(c)) for c in cmds]
    np.testing.assert_array_equal(run.state[1:, 0, :3], ref)
    np.testing.assert_array_equal(run.state[1:, 0, 3], cmds)
    for k, fb in enumerate(feedback):  # what step k + 1 observes: segment k + 1 - back
        j = k + 1 - back
        assert fb == ((ref[j, 0], ref[j, 1]) if j >= 0 else (0.0, 0.0))


def test_step_all_moves_each_flap_with_its_own_plant_and_flags_bad_commands() -> None:
    prob = CueingProblem.from_preset("four_flap")
    plants = list(prob.simulated_seat.flaps)
    dt = prob.dt_s
    nf = len(plants)
    run = flap_kernel.run_buffer(flap_kernel.pack_plant(plants, dt), 3, np.zeros(nf), 1)
    sims = [FlapSimulator(p) for p in plants]
    run.commands[:] = np.linspace(0.01, 0.05, nf)
    assert flap_kernel.step_all(run.buf) == 0
    for i, s in enumerate(sims):
        assert tuple(run.state[1, i, :3]) == s.advance(float(run.commands[i]), dt)
    np.testing.assert_array_equal(run.fb_theta, run.state[1, :, 0])  # back = 1
    run.commands[0] = plants[0].limits.theta_max_rad + 1e-6  # beyond the limit: counted
    assert flap_kernel.step_all(run.buf) == 1
    before = run.state.copy()
    run.commands[1] = np.nan
    assert flap_kernel.step_all(run.buf) == 2  # nothing moved
    np.testing.assert_array_equal(run.state, before)


def test_bucket_interp_is_bisect_interp() -> None:
    rng = np.random.default_rng(3)
    for cam in (CamMap.standin(), COARSE):
        plant = GSeatPlant(cam=cam)
        row = flap_kernel.pack_plant([plant], 0.01)[0]
        d, f = cam.disk_deg, cam.flap_deg
        d_list, f_list = d.tolist(), f.tolist()
        xs = np.concatenate([rng.uniform(-5, f[-1] + 5, 2000), f, f[:-1] + 1e-12])
        for x in xs:
            want = _interp(float(x), f_list, d_list)
            got = flap_kernel._flap_to_disk_bel(row, float(x))
            assert _bits(got) == _bits(want), x
        for x in np.concatenate([rng.uniform(-5, d[-1] + 5, 2000), d]):
            assert _bits(flap_kernel._disk_to_flap_true(row, float(x))) == _bits(
                _interp(float(x), d_list, f_list))


def test_a_feedback_from_the_segment_being_run_is_refused() -> None:
    packed = flap_kernel.pack_plant([GSeatPlant()], 0.01)
    with pytest.raises(ValueError, match="has not run yet"):
        flap_kernel.run_buffer(packed, 10, np.zeros(1), 0)


def test_the_cache_lives_in_the_users_cache_folder(monkeypatch, tmp_path) -> None:
    monkeypatch.delenv("CUEBENCH_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    from cueing_bench.model import exact_kernel, filter_kernel, jit

    monkeypatch.setattr(jit.sys, "platform", "linux")
    assert flap_kernel.cache_dir() == tmp_path / "cueing-bench" / "numba"
    monkeypatch.setenv("CUEBENCH_CACHE_DIR", str(tmp_path / "mine"))
    assert flap_kernel.cache_dir() == tmp_path / "mine" / "numba"
    assert flap_kernel.ensure_compiled() >= 0.0
    for kernel in (flap_kernel.step_one, *exact_kernel.kernels(), *filter_kernel.kernels()):
        assert not kernel.targetoptions.get("fastmath", False)


def test_the_cache_folder_changes_with_any_source_of_the_package(tmp_path) -> None:
    """numba checks a cached kernel against its own file only: a kernel built on another
    module's function or constant would outlive an edit of that module. The cache
    folder is one per digest of every source (and numba's version)."""
    import shutil

    from cueing_bench.model import jit

    tree = tmp_path / "pkg"
    shutil.copytree(Path(jit.__file__).absolute().parents[1], tree, symlinks=False,
                    ignore=shutil.ignore_patterns("__pycache__"))
    before = jit.source_stamp(tree)
    assert jit.source_stamp(tree) == before  # a digest, not a clock
    layout = tree / "model" / "packed.py"
    layout.write_text(layout.read_text(encoding="utf-8") + "\n# edited\n", encoding="utf-8")
    assert jit.source_stamp(tree) != before
    assert jit.kernel_cache_dir().parent == jit.cache_dir()
    assert jit.kernel_cache_dir().name == jit.source_stamp()


@pytest.mark.parametrize(("preset", "kw"), [("flight", {}), ("four_flap", {"preload_deg": 4}),
                                            ("default", {"preload_deg": 7.3})])
def test_the_compiled_warm_up_ends_where_the_reference_does(preset: str, kw: dict) -> None:
    from cueing_bench.sim.loop import FlapLayout
    from cueing_bench.sim.warmup import warm_up, warm_up_packed

    prob = CueingProblem.from_preset(preset, **kw)
    plants = FlapLayout.of(prob).plants
    packed = flap_kernel.pack_plant(list(plants), prob.dt_s)
    got = warm_up_packed(packed, plants, prob.preload_rad, prob.dt_s)
    want = [warm_up(FlapSimulator(p), prob.preload_rad, prob.dt_s) for p in plants]
    assert prob.preload_rad > 0 and got.tolist() == want


def test_the_first_run_states_the_compile_once_and_the_cache_serves_the_next(tmp_path) -> None:
    """With an empty cache folder the kernels compile and the notice says so; a second
    process loads them from the cache and says nothing (every kernel counted: flap
    drive, filters, exact response, MPC step)."""
    import os
    import subprocess
    import sys

    code = ("from cueing_bench.algorithms.mpc import kernels as k\n"
            "from cueing_bench.model import flap_kernel as f\n"
            "print(f.compile_notice(extra=[(k.compile_kernels, k.kernels())]))\n")
    env = {**os.environ, "CUEBENCH_CACHE_DIR": str(tmp_path)}
    env.pop("NUMBA_CACHE_DIR", None)
    first, second = (subprocess.run([sys.executable, "-c", code], env=env, check=True,
                                    capture_output=True, text=True).stdout.strip()
                     for _ in range(2))
    assert first.startswith("compiled the numba kernels") and str(tmp_path) in first
    assert second == "None"
    assert any((tmp_path / "numba").rglob("*.nbi"))
