"""The drive's command shaping (SPEC 12.5): the simulated drive, not the algorithm, turns a
command into a quantum level that its limited motion reaches.

Every expectation is computed independently from the plant's limits and its own
quantiser (``GSeatPlant.quantise_rad``), not from the shaping code.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from cueing_bench import ConfigError, CueingProblem
from cueing_bench.model.flap_drive import FlapSimulator
from cueing_bench.model.overrides import canonical_overrides, problem_hash
from cueing_bench.model.plant import LIMIT_ACCEL, LIMIT_RATE


def _sims(preset: str, **overrides):
    prob = CueingProblem.from_preset(preset, **overrides)
    shaped = FlapSimulator(prob.simulated_plant)
    plain = FlapSimulator(CueingProblem.from_preset(preset, drive_shaping=False,
                                                    **overrides).simulated_plant)
    return prob, shaped, plain


def test_a_flap_at_rest_starts_at_1khz() -> None:
    """From rest the acceleration limit allows a_max dt^2 = 1e-4 rad in the first 1 ms,
    under half a quantum: the unshaped drive rounds such a command to no motion; the
    shaping commands the next level up, which the limit stops exactly at the command."""
    prob, shaped, plain = _sims("realtime")
    dt = prob.dt_s
    a_max = prob.plant.limits.accel_max_radps2
    plan = a_max * dt ** 2
    assert prob.plant.quantise_rad(plan) == 0.0  # the drive's rounding: no motion
    theta_plain, _, _ = plain.advance(plan, dt)
    theta_shaped, v, flags = shaped.advance(plan, dt)
    assert theta_plain == 0.0
    assert theta_shaped == pytest.approx(plan, rel=1e-12)
    assert v == pytest.approx(a_max * dt, rel=1e-12)
    assert flags & LIMIT_ACCEL


def test_no_limit_acting_is_the_drives_rounding_bit_for_bit() -> None:
    """Where both quantum levels around a command are reachable, the shaping is exactly
    the unshaped drive (its own rounding): the same end angle, bit for bit."""
    _, shaped, plain = _sims("default")
    rng = np.random.default_rng(3)
    for _ in range(300):
        theta = float(rng.uniform(0.02, 0.26))
        shaped.reset(theta)
        plain.reset(theta)
        cmd = theta + float(rng.uniform(-5e-3, 5e-3))  # well within 100 Hz reach
        assert shaped.advance(cmd, 0.01) == plain.advance(cmd, 0.01)


def test_far_commands_move_at_the_limits_as_before() -> None:
    """A command beyond the reachable set ends where the limits stop the flap, with or
    without shaping (the clip is what the limits would do)."""
    prob, shaped, plain = _sims("realtime")
    rate = prob.plant.limits.rate_max_radps
    rng = np.random.default_rng(4)
    for _ in range(200):
        theta = float(rng.uniform(0.05, 0.23))
        v0 = float(rng.uniform(-0.5, 0.5)) * rate
        for sim in (shaped, plain):
            sim.reset(theta)
            sim.velocity_radps = v0
        cmd = theta + math.copysign(0.05, float(rng.uniform(-1, 1)))  # 50x the reach
        end_s, _, flags = shaped.advance(cmd, prob.dt_s)
        end_p, _, _ = plain.advance(cmd, prob.dt_s)
        assert end_s == pytest.approx(end_p, abs=1e-15)
        assert flags & (LIMIT_RATE | LIMIT_ACCEL)


def test_shaping_never_ends_farther_from_the_command() -> None:
    """Away from the angle limits (no braking), the shaped end angle is at least as near
    the command as the unshaped one (one period), on random states at 1 kHz and 100 Hz."""
    for preset in ("realtime", "default"):
        prob, shaped, plain = _sims(preset)
        dt = prob.dt_s
        a_max = prob.plant.limits.accel_max_radps2
        rng = np.random.default_rng(5)
        better = 0
        for _ in range(400):
            theta = float(rng.uniform(0.08, 0.2))
            v0 = float(rng.uniform(-0.02, 0.02))
            for sim in (shaped, plain):
                sim.reset(theta)
                sim.velocity_radps = v0
            cmd = theta + v0 * dt + float(rng.uniform(-2.0, 2.0)) * a_max * dt ** 2
            end_s, _, _ = shaped.advance(cmd, dt)
            end_p, _, _ = plain.advance(cmd, dt)
            assert abs(end_s - cmd) <= abs(end_p - cmd) + 1e-15
            better += abs(end_s - cmd) < abs(end_p - cmd) - 1e-12
        # at 1 kHz one segment's reach (a_max dt^2 = 1e-4 rad) is under a level gap
        # (3.1e-4 rad), so the shaping matters; at 100 Hz (1e-2 rad) it hardly does
        if preset == "realtime":
            assert better > 0


def test_without_quantisation_it_is_the_clip() -> None:
    """With quantisation off the shaping only clips: the flap moves exactly as without it
    (the thesis preset included)."""
    for preset, kw in (("thesis", {}), ("realtime", {"quantize": False})):
        prob, shaped, plain = _sims(preset, **kw)
        rng = np.random.default_rng(6)
        for _ in range(200):
            cmd = float(rng.uniform(-0.05, 0.35))
            a = shaped.advance(cmd, prob.dt_s)
            b = plain.advance(cmd, prob.dt_s)
            assert a[0] == pytest.approx(b[0], abs=1e-15)
            assert a[1] == pytest.approx(b[1], abs=1e-12)


def test_drive_shaping_is_a_problem_key() -> None:
    assert CueingProblem.from_preset("default").simulated_plant.drive_shaping is True
    off = CueingProblem.from_preset("default", drive_shaping=False)
    assert off.simulated_plant.drive_shaping is False
    assert off.describe()["drive_shaping"] is False
    assert canonical_overrides("default", {"drive_shaping": True}) == {}
    assert problem_hash("default", {"drive_shaping": False}) != problem_hash("default", {})
    with pytest.raises(ConfigError, match="drive_shaping must be true or false"):
        CueingProblem.from_preset("default", drive_shaping="no")


def test_the_mpcs_private_drive_target_is_refused() -> None:
    from cueing_bench import get_algorithm

    prob = CueingProblem.from_preset("default")
    with pytest.raises(ConfigError, match="drive_target: parameter removed.*drive_shaping"):
        get_algorithm("mpc_daqp")(prob, drive_target=False)


def test_a_run_that_sets_drive_target_is_refused_in_one_line(tmp_path) -> None:
    from helpers import assert_only_line_error, run_cli

    proc = run_cli("run", "--algorithms", "mpc_daqp", "--datasets", "thesis_step",
                   "--param", "mpc_daqp.drive_target=false", "--out", str(tmp_path / "r"))
    assert_only_line_error(proc, "drive_shaping")
    assert not (tmp_path / "r" / "results.csv").exists()
