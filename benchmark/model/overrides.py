"""Problem presets and overrides: the names, their validation and canonical form (SPEC
sections 4, 11.3 and 11.4).

An override is validated once here (one-line :class:`~cueing_bench.errors.ConfigError`
naming the key and what is allowed); the canonical form drops what equals the preset's
value and normalises aliases, so that two spellings of one problem get one hash.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

from cueing_bench.errors import ConfigError
from cueing_bench.model.perception import get_perception
from cueing_bench.model.plant import QUANTUM_AT, CamMap, CushionParams

__all__ = ["DESIGN_KEYS", "FLIGHT_PRELOAD_DEG", "HOST_HZ", "OVERRIDES", "PRESETS", "SEAT_KEYS",
           "SEAT_PRESETS", "canonical_overrides", "preset_base", "problem_hash",
           "validate_override"]

#: Names of the presets (part of the contract).
PRESETS: tuple[str, ...] = ("thesis", "default", "realtime", "four_flap", "flight",
                             "flight_realtime", "host60", "host50")
#: The flaps' common neutral angle [deg] of the v2 presets (SPEC 12.6).
FLIGHT_PRELOAD_DEG = 4.0
#: Host frame rates [Hz] of the host presets (SPEC 12.7).
HOST_HZ: dict[str, float] = {"host60": 60.0, "host50": 50.0}
#: Presets that simulate the four-flap seat (SPEC 11.6).
SEAT_PRESETS: tuple[str, ...] = ("four_flap",)
#: Overrides that only a four-flap preset accepts.
SEAT_KEYS: tuple[str, ...] = ("lateral_gain", "mass_back_kg")

#: Plant keys that ``design.<key>`` can set for the design view only (SPEC 11.3).
DESIGN_KEYS: tuple[str, ...] = ("mass_kg", "stiffness_Npm", "damping_Nspm", "lever_m_per_rad",
                                "cam_csv")
#: Every accepted problem override (SPEC sections 4 and 11.3).
OVERRIDES: tuple[str, ...] = (
    "perception", "cushion", "dt_s", "sim_dt_s", "theta_ddot_max", "delay_s", "quantize",
    "quantum_deg", "quantum_at", "pade_order", "cam_csv", "mass_kg", "stiffness_Npm",
    "damping_Nspm", "lever_m_per_rad", "feedback_delay_periods", "preload_deg",
    "drive_shaping", *SEAT_KEYS, *(f"design.{k}" for k in DESIGN_KEYS),
)
_CUSHION_DAMPING = {"default": CushionParams().damping_Nspm, "soft_cushion": 500.0}


def preset_base(name: str) -> dict[str, Any]:
    """The preset's values of every override key (before aliases)."""
    c = CushionParams()
    common: dict[str, Any] = dict(
        cushion="default", delay_s=0.0, pade_order=3, cam_csv=None, mass_kg=c.mass_kg,
        stiffness_Npm=c.stiffness_Npm, damping_Nspm=c.damping_Nspm,
        lever_m_per_rad=c.lever_m_per_rad, quantum_deg=0.1, feedback_delay_periods=0,
        preload_deg=0.0, drive_shaping=True, host_hz=0.0)
    if name in ("flight", "flight_realtime", *HOST_HZ):
        base = preset_base("realtime" if name == "flight_realtime" else "default")
        return dict(base, preload_deg=FLIGHT_PRELOAD_DEG, host_hz=HOST_HZ.get(name, 0.0))
    if name in SEAT_PRESETS:
        common.update(lateral_gain=1.0, mass_back_kg=35.0)
    if name == "thesis":
        return dict(common, perception="thesis_reduced", dt_s=0.001, sim_dt_s=0.001,
                    theta_ddot_max=None, quantum_at="off", servo="ideal")
    return dict(common, perception="modified_borah",
                dt_s=0.001 if name == "realtime" else 0.01, sim_dt_s=0.001,
                theta_ddot_max=100.0, quantum_at="disk", servo="interpolating")


def _number(key: str, value: Any, lo: float, hi: float, *, lo_open: bool = False,
            integer: bool = False) -> float:
    """A validated number: int/float (never bool or text), finite, within [lo, hi]."""
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            integer and not isinstance(value, int)):
        raise ConfigError(f"problem override {key} must be {kind}, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or x > hi or x < lo or (lo_open and x <= lo):
        low = f"> {lo:g}" if lo_open else f">= {lo:g}"
        raise ConfigError(f"problem override {key} must be {low} and <= {hi:g}, got {value!r}")
    return x


def validate_override(key: str, value: Any) -> Any:
    """Validate one override value (strict types: no silent coercion)."""
    base = key.removeprefix("design.")
    if base in ("perception", "cushion", "quantum_at"):
        if not isinstance(value, str):
            raise ConfigError(f"problem override {key} must be a name, got {value!r}")
        if base == "cushion" and value not in _CUSHION_DAMPING:
            raise ConfigError(f"unknown cushion {value!r}; allowed: default, soft_cushion")
        if base == "quantum_at" and value not in QUANTUM_AT:
            raise ConfigError(f"problem override quantum_at must be one of "
                              f"{', '.join(QUANTUM_AT)}, got {value!r}")
        if base == "perception":
            get_perception(value)  # unknown names raise ConfigError listing the known ones
        return value
    if base in ("quantize", "drive_shaping"):
        if not isinstance(value, bool):
            raise ConfigError(f"problem override {key} must be true or false, got {value!r}")
        return value
    if base == "cam_csv":
        if not isinstance(value, str) or not value:
            raise ConfigError(f"problem override {key} must be a file path, got {value!r}")
        return value
    if base == "theta_ddot_max":
        if value is None or (isinstance(value, str) and value.lower() == "none"):
            return None
        return _number(key, value, 0.0, 1e6, lo_open=True)
    limits: dict[str, tuple[float, float, bool, bool]] = {
        "dt_s": (0.0, 1.0, True, False), "sim_dt_s": (1e-5, 0.1, False, False),
        "delay_s": (0.0, 1.0, False, False), "pade_order": (1, 10, False, True),
        "quantum_deg": (0.0, 10.0, True, False), "mass_kg": (0.0, 500.0, True, False),
        "stiffness_Npm": (0.0, 1e8, True, False), "damping_Nspm": (0.0, 1e7, False, False),
        "lever_m_per_rad": (0.0, 10.0, True, False),
        "feedback_delay_periods": (0, 100, False, True),
        "preload_deg": (0.0, 16.5, False, False), "lateral_gain": (0.0, 10.0, True, False),
        "mass_back_kg": (0.0, 500.0, True, False),
    }
    lo, hi, lo_open, integer = limits[base]
    x = _number(key, value, lo, hi, lo_open=lo_open, integer=integer)
    return int(x) if integer else x


def canonical_overrides(preset: str, overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Validated overrides in canonical form (SPEC 11.4): aliases resolved
    (``quantize`` -> ``quantum_at``, ``cushion`` -> ``damping_Nspm``), a measured cam as
    the hash of its table, and values equal to the preset's dropped.

    Raises
    ------
    ConfigError
        Unknown key, invalid value, or contradictory aliases.
    """
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; allowed: {', '.join(PRESETS)}")
    unknown = sorted(set(overrides) - set(OVERRIDES))
    if unknown:
        raise ConfigError(f"unknown problem override(s) {', '.join(unknown)}; allowed: "
                          f"{', '.join(OVERRIDES)}")
    if preset not in SEAT_PRESETS:
        seat_only = sorted(set(overrides) & set(SEAT_KEYS))
        if seat_only:
            raise ConfigError(f"problem override(s) {', '.join(seat_only)} apply to the "
                              f"four-flap seat only (preset {', '.join(SEAT_PRESETS)}), not "
                              f"to preset {preset!r}")
    given = {k: validate_override(k, v) for k, v in overrides.items()}
    base = preset_base(preset)
    out: dict[str, Any] = {}
    for key, value in given.items():
        if key == "quantize":
            q_at = "disk" if value else "off"
            if "quantum_at" in given and (given["quantum_at"] == "off") == value:
                raise ConfigError(f"problem overrides quantize={str(value).lower()} and "
                                  f"quantum_at={given['quantum_at']} contradict each other")
            if "quantum_at" not in given:
                out["quantum_at"] = q_at
            continue
        if key == "cushion":
            damping = _CUSHION_DAMPING[value]
            if "damping_Nspm" in given and given["damping_Nspm"] != damping:
                raise ConfigError(f"problem overrides cushion={value} (damping {damping:g} "
                                  f"N s/m) and damping_Nspm={given['damping_Nspm']:g} "
                                  "contradict each other")
            out["damping_Nspm"] = damping
            continue
        out[key] = value
    if "cam_csv" in out:
        out["cam_csv"] = "cam:" + CamMap.from_csv(out["cam_csv"]).content_hash()
    if "design.cam_csv" in out:
        out["design.cam_csv"] = "cam:" + CamMap.from_csv(out["design.cam_csv"]).content_hash()
    canon = {}
    for key, value in out.items():
        if key.startswith("design."):  # compared with the true plant's value
            plain = key.removeprefix("design.")
            ref = out.get(plain, base.get(plain))
        else:
            ref = base.get(key)
        if value != ref:
            canon[key] = value
    return dict(sorted(canon.items()))


def problem_hash(preset: str, overrides: Mapping[str, Any]) -> str:
    """Short stable hash (16 hex digits) of a preset and its canonical overrides."""
    text = json.dumps({"preset": preset, "overrides": canonical_overrides(preset, overrides)},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
