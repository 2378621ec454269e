#!/usr/bin/env python3
"""Generate the JSBSim trajectories of cueing-bench (body-axis specific force at the pilot).

Runs JSBSim scripts (three shipped with the ``jsbsim`` package, one of ours in
``datasets/jsbsim/``) through the Python API in a temporary directory (shipped scripts may
write output files into the current directory), records
``accelerations/a-pilot-{x,y,z}-ft_sec2`` (specific force at the pilot in body axes; level
flight reads z = -32.17 ft/s^2, i.e. SPEC section 1's ``f``) at every JSBSim step,
converts to m/s^2 and writes ``datasets/trajectories/<name>.csv`` with a provenance header.

Start-up transients are handled honestly: each case keeps only a stated window, which
starts after the script's trim (and, for the helicopter, after lift-off: on the ground
the pilot's specific force is the gear reaction); the window is written into the header.

Usage::

    python datasets/generate_jsbsim.py            # regenerate all into datasets/trajectories
    python datasets/generate_jsbsim.py --out DIR  # elsewhere (the test compares with ours)
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

FT_TO_M = 0.3048
HERE = Path(__file__).resolve().parent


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "trajectories")
    parser.add_argument("--only", default=None, help="comma-separated case names")
    args = parser.parse_args()
    wanted = set(args.only.split(",")) if args.only else None
    for case in CASES:
        if wanted and case.name not in wanted:
            continue
        path = write_case(case, args.out)
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
