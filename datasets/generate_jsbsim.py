#!/usr/bin/env python3
"""Generate the JSBSim trajectories of cueing-bench (body-axis specific force at the pilot).

Runs JSBSim scripts (shipped with the ``jsbsim`` package, or ours in ``datasets/jsbsim/``)
through the Python API in a temporary directory (shipped scripts may write output files
into the current directory), records ``accelerations/a-pilot-{x,y,z}-ft_sec2`` (specific
force at the pilot in body axes; level flight reads z = -32.17 ft/s^2, i.e. SPEC section
1's ``f``) at every JSBSim step, converts to m/s^2 and writes
``datasets/trajectories/<name>.csv`` with a provenance header.

Start-up transients are handled honestly: each case keeps only a stated window, which
starts after the script's trim (and, for the helicopter, after lift-off: on the ground
the pilot's specific force is the gear reaction); the window is written into the header.
Ground cases (runway roll, take-offs) keep their ground segment on purpose: there the
pilot's specific force includes the gear reaction, which is real for a ground roll, and
their header says so in a ``ground`` line.

Every run is deterministic (no script uses turbulence; the one that sets a random seed,
c1723.xml, sets a fixed one), so regenerating reproduces the committed files byte for byte
with the same JSBSim version (1.3.3, the project's dev extra). The committed files were
made with exactly::

    pip install jsbsim==1.3.3
    python datasets/generate_jsbsim.py

The v2 flight corpus (SPEC 12.6, ``--corpus v2``) is flown by the scripted pilot of
``datasets/jsbsim_flights.py`` (every flight: aircraft, manoeuvre class, parameters, seed)
and written as gzip-compressed CSV (``trajectories/v2/<name>.csv.gz``, 120 Hz, the gzip
header without a time stamp so that a regeneration is byte-identical) together with its
manifest ``flights_v2.toml`` (class, suites, split, aircraft, seed of every flight).

Usage::

    python datasets/generate_jsbsim.py                # both corpora into datasets/
    python datasets/generate_jsbsim.py --corpus v1    # only the hand-made flights
    python datasets/generate_jsbsim.py --corpus v2    # only the v2 corpus and its manifest
    python datasets/generate_jsbsim.py --out DIR      # elsewhere (the test compares with ours)
    python datasets/generate_jsbsim.py --only jsbsim_t38_turn_entry,v2_turn_c172x_s301
"""

from __future__ import annotations

import argparse
import gzip
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

FT_TO_M = 0.3048
HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # jsbsim_flights, next to this script (also when installed)

import jsbsim_flights as v2  # noqa: E402


@dataclass(frozen=True)
class Case:
    """One trajectory: script, aircraft, the kept window and why."""

    name: str
    aircraft: str
    script: str  # shipped script name, or a path under datasets/jsbsim/
    own: bool
    t_start_s: float
    t_end_s: float
    trim: str
    description: str
    ground: str = ""  # set for cases with a ground segment: what the gear reaction does


CASES = (
    Case("jsbsim_c172_elevator_doublet", "c172x", "c172_elevator_doublet.xml", False, 2.0, 20.0,
         "script trims at t = 1 s; window 2-20 s starts after that trim and ends before the "
         "script's re-trim at 20 s (a re-trim resets the state instantly)",
         "Cessna 172 elevator doublet at 5-7 s (3-5 s here): a fast -3 g / +4 g heave "
         "transient, then a slow phugoid"),
    Case("jsbsim_ah1s_flight_test", "ah1s", "ah1s_flight_test.xml", False, 30.0, 230.0,
         "the script starts on the ground (gear reaction, engine spool-up) and lifts off at "
         "15-25 s; window 30-230 s starts in the air after lift-off",
         "AH-1S Cobra flight test: hover, transition and manoeuvring flight, 200 s"),
    Case("jsbsim_737_cruise_steady_turn", "737", "737_cruise_steady_turn.xml", False, 6.0,
         100.0, "script trims for a steady turn at t = 0.1 s with a 5 s delay before the trimmed "
         "state is flown (before it the pilot force is a pre-trim artefact); window 6-100 s "
         "starts in the trimmed turn, so its 1.15 g load is present from t = 0 and reaches "
         "the seat as a step at the start",
         "Boeing 737 cruise steady turn: a sustained 1.15 g load, the washout test"),
    Case("jsbsim_f16_pullup_pushover", "f16", "jsbsim/f16_pullup_pushover.xml", True, 1.0,
         45.0, "our script trims at t = 0.5 s; window 1-45 s drops the trim step",
         "F-16 5 g pull-up, push-over to -1.2 g, roll into a bank and a loaded turn (ours)"),
    # ---- added in round 2 (issues 12, 13, 15, 16): ground rolls, take-offs, lateral and
    # surge cues, and aircraft/scripts the MPC was not tuned on. Not in the default run.
    Case("jsbsim_737_runway_roll", "737", "b737_runway_new.xml", False, 45.0, 85.0,
         "the script trims on the ground at 0.25 s, tests the brakes at rest (5-20 s) and "
         "starts the engines (20-48 s); window 45-85 s starts at rest with the engines "
         "spooling up to full throttle",
         "Boeing 737 runway roll (shipped b737_runway_new.xml): full-throttle acceleration "
         "to 41 kt (surge +3.4 m/s^2), full braking against full thrust (-3.2 m/s^2), "
         "release at 30 % throttle, braking to a stop (-6.4 m/s^2), at rest; the model's "
         "brakes act as steps; heave demand near zero",
         "the whole window is on the ground: fz includes the gear reaction (strut "
         "oscillation when the brakes bite, up to 2.4 m/s^2 for under a second); "
         "real for a ground roll"),
    Case("jsbsim_t37_takeoff", "T37", "T37.xml", False, 20.0, 100.0,
         "the script has no trim: the aircraft settles onto its gear in the first seconds "
         "(fz swings up to -9 g there) and the engines spool up from 6 s; window 20-100 s "
         "starts settled at rest, before the roll begins (at about 30 s of script time, 10 s "
         "here)",
         "Cessna T-37 take-off (shipped T37.xml): engine spool-up at rest, ground roll at "
         "full throttle (surge up to 4.4 m/s^2, decaying as drag grows), lift-off without "
         "a rotation input at about 45 s (65 s of script time) and climb-out; heave demand "
         "within 1 m/s^2",
         "ground roll 0-45 s of the window: fz includes the gear reaction; real for a "
         "ground roll; airborne after lift-off"),
    Case("jsbsim_c172_takeoff_climb", "c172x", "c1723.xml", False, 2.0, 200.0,
         "the script starts on the runway with brakes on and no trim: the gear settles "
         "from the initial drop in the first 2 s; window 2-200 s starts at rest, 1 s before "
         "brake release (a residual 0.1 m/s^2 rocking of the gear is left)",
         "Cessna 172 take-off and autopilot climb (shipped c1723.xml, fixed random seed): "
         "brake release, ground roll in which the heading hold steers through a 90 deg "
         "turn (lateral up to 3.2 m/s^2 on the ground), rotation at 51 kt, altitude-hold "
         "climb with a slow pitch oscillation (about +-0.2 g) and a 30 deg banked heading "
         "change",
         "ground roll 0-22 s of the window: fx, fy and fz include the gear reaction (the "
         "lateral cue of the ground turn is the nose-wheel and tyre side force); real for a "
         "ground roll; airborne after lift-off"),
    Case("jsbsim_c310_engine_failure", "c310", "c3105.xml", False, 215.0, 315.0,
         "the script takes off at 0 s and flies an autopilot route; window 215-315 s starts "
         "in the autopilot's steady 30 deg left turn at 1000 ft, after its roll-in at "
         "208 s (an instantaneous aileron step of the autopilot that would show as a "
         "1.7 m/s^2 lateral spike), so the 1.15 g of the turn is present from t = 0 and "
         "reaches the seat as a step at the start",
         "Cessna 310 engine failure in a turn (shipped c3105.xml): engine 2 fails at 250 s "
         "(35 s here): the surge drops by up to 0.9 m/s^2 (0.45 sustained), the aircraft "
         "rolls out of the turn to a 2 deg bank (heave demand back from 1.5 m/s^2 to 0) and "
         "flies on with a sustained 0.35 m/s^2 sideslip force; small lateral and surge "
         "cues"),
    Case("jsbsim_737_rudder_kick", "737", "rudder_kick.xml", False, 0.1, 20.0,
         "script trims at t = 0 and ramps rudder (0.92) and aileron (1.0) from 0.1 s over "
         "3 s; window 0.1-20 s starts at the trimmed state, right before the inputs",
         "Boeing 737 rudder kick (shipped rudder_kick.xml): a steady-heading sideslip of "
         "13 deg held by opposite aileron, a sustained lateral force of -3.4 m/s^2 built up "
         "over 3 s; surge and heave within 1.4 m/s^2"),
    Case("jsbsim_x15_boost_climb", "X15", "x153.xml", False, 6.0, 33.0,
         "the script has no trim: the aircraft is dropped at 40000 ft and its pitch "
         "autopilot chatters while engaging (0-5 s, fz from -8 to +15 m/s^2 between "
         "steps); window 6-33 s starts in smooth powered flight and ends before the pitch "
         "hold at 45 deg starts a step-to-step limit cycle (34-52 s), both numerical "
         "artefacts of the model's autopilot; the boost is under way at t = 0, so its 1 g "
         "surge reaches the seat as a step at the start",
         "X-15 rocket boost (shipped x153.xml): the altitude hold recovers from the drop at "
         "70 % thrust (heave demand up to +1 g), then the climb command at 20 s (14 s here) "
         "goes to full thrust, unloads to 0.6 g and pulls into a 45 deg climb at 2.65 g "
         "(fz -26 m/s^2); surge 0.8-1.4 g throughout, the largest sustained surge cue of "
         "the set"),
    Case("jsbsim_c182_rudder_doublet", "c182", "jsbsim/c182_rudder_doublet.xml", True, 1.0,
         16.0, "our script trims at t = 0.5 s; window 1-16 s drops the trim step",
         "Cessna 182 rudder doublet (ours): rudder right 3.0-4.5 s and left 4.5-6.0 s "
         "(2-5 s here), then stick-fixed Dutch roll and roll-off to a 15 deg bank; lateral "
         "-1 to +2 m/s^2, heave demand transient up to 0.3 g"),
    Case("jsbsim_t38_turn_entry", "T38", "jsbsim/t38_turn_entry.xml", True, 1.0, 35.0,
         "our script trims at t = 0.5 s; window 1-35 s drops the trim step",
         "Northrop T-38 turn entry (ours): roll into a 60 deg bank on aileron alone at 3 s "
         "(2 s here; adverse-yaw sideslip, lateral -1.9 m/s^2), a pull that loads the "
         "turn from 1.3 to 1.65 g over 15 s, and a roll-out without rudder at 20 s (lateral "
         "transients up to 2.4 m/s^2)"),
    Case("jsbsim_t38_afterburner", "T38", "jsbsim/t38_afterburner.xml", True, 1.0, 50.0,
         "our script trims at t = 0.5 s; window 1-50 s drops the trim step",
         "Northrop T-38 thrust changes (ours): full afterburner at 5 s, back to the trimmed "
         "throttle at 15 s, idle at 25 s, trimmed again at 35 s (4, 14, 24, 34 s here); "
         "surge steps of +2 and -1.4 m/s^2, and the stick-fixed phugoid they excite "
         "(heave +-0.3 g)"),
    Case("jsbsim_a320_thrust_change", "A320", "jsbsim/a320_thrust_change.xml", True, 1.0,
         60.0, "our script trims at t = 0.5 s; window 1-60 s drops the trim step",
         "Airbus A320 thrust changes (ours): full thrust at 5 s, trimmed throttle at 20 s, "
         "idle at 30 s, trimmed again at 45 s (4, 19, 29, 44 s here; the engines spool up "
         "from idle in about 5 s); small surge steps of +0.8 and -1.5 m/s^2 and a "
         "stick-fixed phugoid (heave +-0.27 g)"),
)


def _root_for(case: Case, workdir: Path) -> Path:
    """JSBSim root with the shipped data, plus our initialisation file for our scripts."""
    import jsbsim

    shipped = Path(jsbsim.get_default_root_dir())
    if not case.own:
        return shipped
    root = workdir / "root"
    (root / "aircraft" / case.aircraft).mkdir(parents=True)
    for sub in ("engine", "systems", "scripts"):
        if (shipped / sub).exists():
            os.symlink(shipped / sub, root / sub)
    for item in (shipped / "aircraft" / case.aircraft).iterdir():
        os.symlink(item, root / "aircraft" / case.aircraft / item.name)
    for init in (HERE / "jsbsim").glob("*_init.xml"):
        shutil.copy(init, root / "aircraft" / case.aircraft / init.name)
    return root


def run_case(case: Case) -> tuple[list[tuple[float, float, float, float]], dict[str, str]]:
    """Run one case; return rows ``(t, fx, fy, fz)`` [s, m/s^2] in the window and metadata."""
    import jsbsim

    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="cuebench-jsbsim-") as tmp:
        os.chdir(tmp)  # shipped scripts write their own output files here
        try:
            root = _root_for(case, Path(tmp))
            fdm = jsbsim.FGFDMExec(str(root))
            fdm.set_debug_level(0)
            script = (HERE / case.script) if case.own else (root / "scripts" / case.script)
            if not fdm.load_script(str(script)):
                raise RuntimeError(f"JSBSim could not load {script}")
            fdm.run_ic()
            dt = fdm.get_delta_t()
            rows = []
            while fdm.run():
                t = fdm.get_sim_time()
                if t > case.t_end_s + 1e-9:
                    break
                if t >= case.t_start_s - 1e-9:
                    rows.append((t - case.t_start_s,
                                 fdm["accelerations/a-pilot-x-ft_sec2"] * FT_TO_M,
                                 fdm["accelerations/a-pilot-y-ft_sec2"] * FT_TO_M,
                                 fdm["accelerations/a-pilot-z-ft_sec2"] * FT_TO_M))
        finally:
            os.chdir(cwd)
    meta = {
        "name": case.name,
        "source": f"JSBSim {jsbsim.__version__}, aircraft {case.aircraft}, script "
                  f"{'datasets/' + case.script if case.own else case.script + ' (shipped)'}",
        "aircraft": case.aircraft,
        "script": ("datasets/" + case.script) if case.own else case.script,
        "jsbsim_version": jsbsim.__version__,
        "sample_time_s": f"{dt:.10g}",
        "window_s": f"{case.t_start_s:g}-{case.t_end_s:g} of the script time, re-zeroed",
        "trim": case.trim,
        **({"ground": case.ground} if case.ground else {}),
        "units": "m/s^2",
        "signals": "accelerations/a-pilot-{x,y,z}-ft_sec2 x 0.3048 (body axes, z down)",
        "description": case.description,
        "generator": "datasets/generate_jsbsim.py",
    }
    return rows, meta


def write_case(case: Case, out_dir: Path) -> Path:
    """Run a case and write its CSV; returns the path."""
    rows, meta = run_case(case)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{case.name}.csv"
    with path.open("w", newline="\n") as fh:
        for key, value in meta.items():
            fh.write(f"# {key}: {value}\n")
        fh.write("t,fx,fy,fz\n")
        for t, fx, fy, fz in rows:
            fh.write(f"{t:.6f},{fx:.6f},{fy:.6f},{fz:.6f}\n")
    return path


_EVENT_NAMES = {"t_rot": "rotation", "t_liftoff": "lift-off", "t_level": "level-off",
                "t_flare": "flare", "t_td": "touchdown", "t_rec": "recovery"}


def _f5(x: float) -> str:
    """Five decimals, without a negative zero."""
    text = f"{x:.5f}"
    return "0.00000" if text == "-0.00000" else text


def _v2_header(flight: v2.Flight, meta: dict[str, object]) -> dict[str, str]:
    """The provenance header of one v2 flight."""
    params = ", ".join(f"{k} = {val:g}" for k, val in flight.params) or "the class defaults"
    events = meta["events"]
    assert isinstance(events, dict)
    ev = ", ".join(f"{_EVENT_NAMES.get(k, k)} at {float(val):.2f} s"
                   for k, val in events.items() if k.startswith("t_")) or "none"
    if "sink_td_fps" in events:
        ev += f" (sink rate {float(events['sink_td_fps']):.1f} ft/s)"
    ac = v2.AIRCRAFT[flight.aircraft]
    ground = ""
    if flight.klass == "takeoff":
        ground = ("ground roll until lift-off: fx, fy and fz include the gear reaction; real "
                  "for a ground roll; airborne after lift-off")
    elif flight.klass == "landing":
        ground = ("from touchdown on: fz includes the gear reaction (the landing impact), "
                  "real for a touchdown and roll-out")
    out = {
        "name": flight.name,
        "source": f"JSBSim {meta['jsbsim_version']}, aircraft {flight.aircraft}, script "
                  f"datasets/jsbsim_flights.py (class {flight.klass}, seed {flight.seed})",
        "aircraft": flight.aircraft,
        "script": f"datasets/jsbsim_flights.py: {flight.klass} ({params})",
        "seed": str(flight.seed),
        "class": flight.klass,
        "split": flight.split,
        "jsbsim_version": str(meta["jsbsim_version"]),
        "sample_time_s": f"{float(meta['sample_time_s']):.10g}",  # type: ignore[arg-type]
        "window_s": f"from {v2.SETTLE_S:g} s after the trim to the end of the manoeuvre, "
                    "re-zeroed",
        "trim": f"JSBSim trim (do_simple_trim {2 if flight.klass == 'takeoff' else 1}) at "
                f"t = 0, then {v2.SETTLE_S:g} s flown at trim before the record starts (the "
                f"initialisation transient); the manoeuvre, turbulence or event starts at "
                f"{v2.EVENT_S:g} s of the record",
        **({"ground": ground} if ground else {}),
        "units": "m/s^2",
        "signals": "accelerations/a-pilot-{x,y,z}-ft_sec2 x 0.3048 (body axes, z down)",
        "measured": f"load factor {float(meta['nz_min']):.2f}..{float(meta['nz_max']):.2f} g, "  # type: ignore[arg-type]
                    f"bank up to {float(meta['phi_max']):.1f} deg, angle of attack up to "  # type: ignore[arg-type]
                    f"{float(meta['alpha_max']):.1f} deg, airspeed "  # type: ignore[arg-type]
                    f"{float(meta['v_min']):.0f}..{float(meta['v_max']):.0f} kt; events: {ev}",  # type: ignore[arg-type]
        "description": f"{ac.label} ({ac.group}), {v2.CLASSES[flight.klass]}; {params}",
        "generator": "datasets/generate_jsbsim.py --corpus v2",
    }
    return out


def write_flight(flight: v2.Flight, out_dir: Path) -> Path:
    """Fly one v2 flight and write ``<out_dir>/v2/<name>.csv.gz``; returns the path."""
    rows, meta = v2.fly(flight)
    header = _v2_header(flight, meta)
    lines = [f"# {key}: {value}\n" for key, value in header.items()]
    lines.append("t,fx,fy,fz\n")
    lines.extend(f"{t:.6f},{_f5(fx)},{_f5(fy)},{_f5(fz)}\n" for t, fx, fy, fz in rows)
    (out_dir / "v2").mkdir(parents=True, exist_ok=True)
    path = out_dir / "v2" / f"{flight.name}.csv.gz"
    with path.open("wb") as raw, gzip.GzipFile(filename="", mode="wb", fileobj=raw,
                                                mtime=0, compresslevel=9) as fh:
        fh.write("".join(lines).encode("utf-8"))
    return path


def write_v2_manifest(path: Path) -> None:
    """Write the manifest of the v2 corpus (``flights_v2.toml``)."""
    import jsbsim

    lines = [
        "# The v2 flight corpus of cueing-bench (SPEC 12.6), written by",
        "# `python datasets/generate_jsbsim.py --corpus v2`; do not edit by hand.",
        "#",
        "# Split rule: by aircraft, so that the test half holds only aircraft the train half",
        "# never shows. Test aircraft: " + ", ".join(sorted(v2.TEST_AIRCRAFT)) + ".",
        "# They were chosen so that every class has flights in both halves and both halves mix",
        "# light aircraft, trainers, fighters and airliners; with whole aircraft per half the",
        "# classes balance only approximately (2-4 test flights of 6-8 per class).",
        "",
    ]
    for f in v2.FLIGHTS:
        ac = v2.AIRCRAFT[f.aircraft]
        lines += [
            f"[datasets.{f.name}]",
            'kind = "trajectory"',
            f'file = "trajectories/v2/{f.name}.csv.gz"',
            f'class = "{f.klass}"',
            'suites = ["v2"]',
            f'split = "{f.split}"',
            f'aircraft = "{f.aircraft}"',
            f"seed = {f.seed}",
            f'purpose = "{f.klass.replace("_", " ")}, {ac.label} ({ac.group})."',
            f'source = "JSBSim {jsbsim.__version__}, aircraft {f.aircraft}, '
            f'datasets/jsbsim_flights.py (seed {f.seed})"',
            "",
        ]
    path.write_text("\n".join(lines), encoding="utf-8")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "trajectories")
    parser.add_argument("--corpus", choices=("v1", "v2", "all"), default="all",
                        help="v1: the hand-made flights; v2: the flight corpus (default all)")
    parser.add_argument("--only", default=None, help="comma-separated case names")
    args = parser.parse_args()
    wanted = set(args.only.split(",")) if args.only else None
    if args.corpus in ("v1", "all"):
        for case in CASES:
            if wanted and case.name not in wanted:
                continue
            path = write_case(case, args.out)
            print(f"wrote {path}")
    if args.corpus in ("v2", "all"):
        for flight in v2.FLIGHTS:
            if wanted and flight.name not in wanted:
                continue
            print(f"wrote {write_flight(flight, args.out)}", flush=True)
        if wanted is None:
            manifest = args.out.parent / "flights_v2.toml" if args.out == HERE / "trajectories" \
                else args.out / "flights_v2.toml"
            write_v2_manifest(manifest)
            print(f"wrote {manifest}")


if __name__ == "__main__":
    main()
