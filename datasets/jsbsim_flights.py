"""The v2 flight corpus of cueing-bench (SPEC 12.6): JSBSim flights flown by a scripted
pilot through JSBSim's Python API (run by ``datasets/generate_jsbsim.py --corpus v2``).

Each flight is one :class:`Flight`: an aircraft of the ``jsbsim`` package, a manoeuvre
class, the parameters of the manoeuvre and a seed. The aircraft is initialised and
trimmed by JSBSim (``simulation/do_simple_trim``: 1 in the air, 2 on the ground), flown
for :data:`SETTLE_S` seconds with the controls at trim so that the trim's initialisation
transient has passed, and recorded from then on (SPEC 12.1: recording starts after the
initialisation transient and before the manoeuvre, turbulence or event, which start at
:data:`EVENT_S` seconds of the record). The pilot is a set of proportional-derivative
loops on attitude (elevator on pitch attitude, aileron on bank, rudder on heading on the
ground) whose set points each class schedules; the gains are the same for every
aircraft, in normalised control units per radian. What a flight actually did (peak load
factor, bank, speeds, touchdown) is measured from the run and written into its header.

The seed feeds JSBSim's random generator (``simulation/randomseed``), which only the
turbulence models draw from; every flight has its own (class, aircraft, seed).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

FT_TO_M = 0.3048
KT_TO_FPS = 1.6878099
#: Seconds flown at trim before the record starts (the initialisation transient).
SETTLE_S = 2.0
#: Seconds of the record before the manoeuvre, turbulence or event starts.
EVENT_S = 3.0
_R2D = 180.0 / math.pi


@dataclass(frozen=True)
class Aircraft:
    """An aircraft of the ``jsbsim`` package with the speeds its flights use."""

    model: str
    label: str
    cruise_kts: float
    cruise_ft: float
    approach_kts: float
    rotate_kts: float
    engines: int
    group: str  # light, trainer, fighter, airliner, business
    landing_flap: float = 0.0  # flap command on the approach (normalised)


AIRCRAFT: dict[str, Aircraft] = {a.model: a for a in (
    Aircraft("c172x", "Cessna 172", 100, 4000, 70, 55, 1, "light"),
    Aircraft("c172p", "Cessna 172P", 100, 4000, 75, 55, 1, "light"),
    Aircraft("c182", "Cessna 182", 110, 5000, 100, 60, 1, "light"),
    Aircraft("T37", "Cessna T-37", 200, 8000, 90, 80, 2, "trainer"),
    Aircraft("t6texan2", "Beechcraft T-6 Texan II", 180, 8000, 90, 85, 1, "trainer"),
    Aircraft("T38", "Northrop T-38", 350, 15000, 160, 155, 2, "trainer"),
    Aircraft("f16", "General Dynamics F-16", 350, 10000, 140, 150, 1, "fighter"),
    Aircraft("f15", "McDonnell Douglas F-15", 400, 15000, 140, 150, 2, "fighter"),
    Aircraft("737", "Boeing 737", 280, 20000, 160, 145, 2, "airliner", 0.5),
    Aircraft("A320", "Airbus A320", 280, 20000, 180, 145, 2, "airliner"),
    Aircraft("B747", "Boeing 747", 300, 25000, 140, 165, 4, "airliner", 0.5),
    Aircraft("787-8", "Boeing 787-8", 300, 25000, 160, 155, 2, "airliner", 0.5),
    Aircraft("MD11", "McDonnell Douglas MD-11", 300, 25000, 140, 165, 3, "airliner", 0.5),
    Aircraft("global5000", "Bombardier Global 5000", 300, 25000, 140, 130, 2, "business", 0.5),
)}


@dataclass(frozen=True)
class Flight:
    """One flight of the corpus: aircraft, manoeuvre class, parameters, seed."""

    klass: str
    aircraft: str
    seed: int
    params: tuple[tuple[str, float], ...] = ()
    duration_s: float = 40.0

    @property
    def name(self) -> str:
        """Dataset name: ``v2_<class>_<aircraft>_s<seed>``."""
        return f"v2_{self.klass}_{self.aircraft.lower().replace('-', '')}_s{self.seed}"

    @property
    def split(self) -> str:
        """``train`` or ``test`` (by aircraft, :data:`TEST_AIRCRAFT`)."""
        return "test" if self.aircraft in TEST_AIRCRAFT else "train"

    def p(self, key: str, default: float) -> float:
        """A manoeuvre parameter (its default when the flight does not set it)."""
        return dict(self.params).get(key, default)


class Pilot:
    """Attitude loops on a running JSBSim model (normalised commands, set points in rad)."""

    def __init__(self, fdm: Any) -> None:
        self.fdm = fdm
        self.theta_cmd: float | None = None  # pitch attitude hold
        self.phi_cmd: float | None = 0.0  # bank hold
        self.h_ref_ft: float | None = None  # altitude hold (outer loop on pitch)
        self.psi_ref: float | None = None  # heading hold with the rudder (ground)
        self.theta_trim = fdm["attitude/theta-rad"]
        self.elev_limit = 1.0

    def apply(self) -> None:
        f = self.fdm
        theta_cmd = self.theta_cmd
        if self.h_ref_ft is not None:
            dh = self.h_ref_ft - f["position/h-sl-ft"]
            hdot = f["velocities/h-dot-fps"]
            phi = f["attitude/phi-rad"]
            # the level-turn pull: 1/cos(phi) - 1 of extra lift, as a pitch bias
            bias = 0.05 * (1.0 / max(math.cos(phi), 0.3) - 1.0)
            theta_cmd = self.theta_trim + bias + max(-0.1, min(0.1, 0.002 * dh - 0.003 * hdot))
        if theta_cmd is not None:
            e = theta_cmd - f["attitude/theta-rad"]
            cmd = -(2.5 * e - 1.2 * f["velocities/q-rad_sec"])
            lim = self.elev_limit
            f["fcs/elevator-cmd-norm"] = max(-lim, min(lim, cmd))
        if self.phi_cmd is not None:
            e = self.phi_cmd - f["attitude/phi-rad"]
            cmd = 1.5 * e - 0.6 * f["velocities/p-rad_sec"]
            f["fcs/aileron-cmd-norm"] = max(-1.0, min(1.0, cmd))
        if self.psi_ref is not None:
            e = math.remainder(f["attitude/psi-rad"] - self.psi_ref, 2 * math.pi)
            cmd = 3.0 * e + 1.0 * f["velocities/r-rad_sec"]
            f["fcs/rudder-cmd-norm"] = max(-1.0, min(1.0, cmd))


def _throttle(fdm: Any, value: float, engines: int) -> None:
    for i in range(engines):
        fdm[f"fcs/throttle-cmd-norm[{i}]"] = value


def _ramp(t: float, t0: float, t1: float, a: float, b: float) -> float:
    if t <= t0:
        return a
    if t >= t1:
        return b
    return a + (b - a) * (t - t0) / (t1 - t0)


# --------------------------------------------------------------------- the classes
# Each schedule is called every JSBSim step with (t of the record [s], fdm, pilot, state)
# and returns False to stop the flight early (it has ended: at rest, or an abort).
Schedule = Callable[[float, Any, Pilot, dict[str, Any]], bool]


def _takeoff(f: Flight, ac: Aircraft) -> Schedule:
    rot_deg = f.p("rotate_deg", 10.0)

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        if t >= EVENT_S and not st.get("roll"):
            st["roll"] = True
            _throttle(fdm, 1.0, ac.engines)
            fdm["fcs/left-brake-cmd-norm"] = fdm["fcs/right-brake-cmd-norm"] = 0.0
            fdm["fcs/center-brake-cmd-norm"] = 0.0
        if st.get("roll") and fdm["velocities/vc-kts"] >= ac.rotate_kts and "t_rot" not in st:
            st["t_rot"] = t
        if "t_rot" in st:
            pilot.theta_cmd = _ramp(t, st["t_rot"], st["t_rot"] + 3.0, pilot.theta_trim,
                                    rot_deg / _R2D)
        if fdm["position/h-agl-ft"] > st["agl0"] + 3.0 and "t_liftoff" not in st:
            st["t_liftoff"] = t
        if "t_liftoff" in st:
            pilot.psi_ref = None
            fdm["fcs/rudder-cmd-norm"] = 0.0
            fdm["gear/gear-cmd-norm"] = 1.0
            return t < st["t_liftoff"] + f.p("climb_s", 15.0)
        return True
    return sched


def _climb_leveloff(f: Flight, ac: Aircraft) -> Schedule:
    pitch = f.p("pitch_deg", 8.0) / _R2D
    dh = f.p("climb_ft", 500.0)

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        if t < EVENT_S:
            return True
        if "h0" not in st:
            st["h0"] = fdm["position/h-sl-ft"]
            _throttle(fdm, 1.0, ac.engines)
            pilot.h_ref_ft = None
        h = fdm["position/h-sl-ft"]
        hdot = fdm["velocities/h-dot-fps"]
        v_mps = fdm["velocities/vt-fps"] * FT_TO_M
        if "t_level" not in st:
            # pitch changes at about 0.25 g of load factor change (a gentle pull)
            st.setdefault("ramp_s", max(3.0, v_mps * pitch / (0.25 * 9.81)))
            pilot.theta_cmd = _ramp(t, EVENT_S, EVENT_S + st["ramp_s"], pilot.theta_trim,
                                    pilot.theta_trim + pitch)
            # the pilot starts the level-off a 4-s lead before the target altitude
            if h + 0.5 * st["ramp_s"] * max(hdot, 0.0) >= st["h0"] + dh or t > 100.0:
                st["t_level"] = t
                st["theta_climb"] = fdm["attitude/theta-rad"]
                _throttle(fdm, st["throttle0"], ac.engines)
        else:
            tl = st["t_level"]
            if t < tl + st["ramp_s"]:
                pilot.theta_cmd = _ramp(t, tl, tl + st["ramp_s"], st["theta_climb"],
                                        pilot.theta_trim)
            else:
                if pilot.h_ref_ft is None:
                    pilot.h_ref_ft = h
                    pilot.theta_cmd = None
            return t < tl + f.p("level_s", 20.0)
        return True
    return sched


def _turn(f: Flight, ac: Aircraft) -> Schedule:
    bank = f.p("bank_deg", 45.0) / _R2D
    hold = f.p("hold_s", 20.0)
    roll_s = bank / (f.p("roll_rate_dps", 15.0) / _R2D)

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        t1 = EVENT_S + roll_s
        t2 = t1 + hold
        if t < t2:
            pilot.phi_cmd = _ramp(t, EVENT_S, t1, 0.0, bank)
        else:
            pilot.phi_cmd = _ramp(t, t2, t2 + roll_s, bank, 0.0)
        return t < t2 + roll_s + 8.0
    return sched


def _pullup_pushover(f: Flight, ac: Aircraft) -> Schedule:
    up = f.p("pitch_up_deg", 12.0) / _R2D
    down = f.p("pitch_down_deg", -6.0) / _R2D
    period = f.p("period_s", 4.0)

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        th0 = pilot.theta_trim
        pilot.h_ref_ft = None
        a, b, c = EVENT_S, EVENT_S + period, EVENT_S + 2.5 * period
        if t < b:
            pilot.theta_cmd = _ramp(t, a, a + 0.5 * period, th0, th0 + up)
        elif t < c:
            pilot.theta_cmd = _ramp(t, b, b + 0.75 * period, th0 + up, th0 + down)
        else:
            pilot.theta_cmd = _ramp(t, c, c + 0.5 * period, th0 + down, th0)
        return t < c + 15.0
    return sched


def _roll_reversal(f: Flight, ac: Aircraft) -> Schedule:
    bank = f.p("bank_deg", 45.0) / _R2D
    rate = f.p("roll_rate_dps", 20.0) / _R2D
    hold = f.p("hold_s", 4.0)

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        r = bank / rate
        t1 = EVENT_S + r
        t2 = t1 + hold
        t3 = t2 + 2 * r
        t4 = t3 + hold
        if t < t2:
            pilot.phi_cmd = _ramp(t, EVENT_S, t1, 0.0, bank)
        elif t < t4:
            pilot.phi_cmd = _ramp(t, t2, t3, bank, -bank)
        else:
            pilot.phi_cmd = _ramp(t, t4, t4 + r, -bank, 0.0)
        return t < t4 + r + 8.0
    return sched


def _landing(f: Flight, ac: Aircraft) -> Schedule:
    flare_ft = f.p("flare_ft", 40.0)
    tau_s = f.p("flare_tau_s", 3.0)

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        agl = fdm["position/h-agl-ft"] - st["agl_gear"]
        wow = sum(fdm[f"gear/unit[{i}]/WOW"] for i in range(3))
        if "t_td" not in st and wow > 0:
            st["t_td"] = t
            st["sink_td_fps"] = -fdm["velocities/h-dot-fps"]
            pilot.phi_cmd = 0.0
            pilot.psi_ref = fdm["attitude/psi-rad"]
            _throttle(fdm, 0.0, ac.engines)
        if "t_td" in st:
            if t > st["t_td"] + 1.5:
                pilot.theta_cmd = None
                fdm["fcs/elevator-cmd-norm"] = 0.0
                fdm["fcs/left-brake-cmd-norm"] = fdm["fcs/right-brake-cmd-norm"] = 0.5
            return t < st["t_td"] + 8.0
        if "t_flare" not in st and agl <= flare_ft:
            st["t_flare"] = t
        if "t_flare" in st:
            # an exponential flare: the sink rate follows -agl / tau - 1 ft/s
            hdot_cmd = -max(agl, 0.0) / tau_s - 1.0
            err = hdot_cmd - fdm["velocities/h-dot-fps"]
            pitch = f.p("flare_gain", 0.02) * err
            pilot.theta_cmd = pilot.theta_trim + max(-0.05, min(0.25, pitch))
            if agl < 10.0:
                _throttle(fdm, 0.0, ac.engines)
        return t < 150.0
    return sched


def _turbulence(f: Flight, ac: Aircraft) -> Schedule:
    kind = int(f.p("turb_type", 3))
    wind = f.p("wind20_kts", 30.0)
    sev = int(f.p("severity", 3))

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        if t >= EVENT_S and not st.get("on"):
            st["on"] = True
            fdm["atmosphere/turb-type"] = kind
            fdm["atmosphere/turbulence/milspec/windspeed_at_20ft_fps"] = wind * KT_TO_FPS
            fdm["atmosphere/turbulence/milspec/severity"] = sev
        return t < f.duration_s
    return sched


def _engine_failure(f: Flight, ac: Aircraft) -> Schedule:
    engine = int(f.p("engine", 0))

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        if t >= EVENT_S and not st.get("failed"):
            st["failed"] = True
            fdm[f"propulsion/engine[{engine}]/set-running"] = 0
            fdm[f"fcs/throttle-cmd-norm[{engine}]"] = 0.0
            if ac.engines == 1:  # a glide: hold the trimmed attitude less 3 deg
                pilot.h_ref_ft = None
                pilot.theta_cmd = pilot.theta_trim - 3.0 / _R2D
        return t < f.duration_s
    return sched


def _stall(f: Flight, ac: Aircraft) -> Schedule:
    rate = f.p("pitch_rate_dps", 1.5) / _R2D
    top = f.p("pitch_max_deg", 25.0) / _R2D

    def sched(t: float, fdm: Any, pilot: Pilot, st: dict[str, Any]) -> bool:
        if t < EVENT_S:
            return True
        th0 = pilot.theta_trim
        pilot.h_ref_ft = None
        if "idle" not in st:
            st["idle"] = True
            _throttle(fdm, 0.0, ac.engines)
        stalled = (fdm["velocities/vc-kts"] < st["vs_kts"] or fdm["aero/alpha-deg"]
                   > st["alpha_max_deg"])
        if "t_rec" not in st:
            pilot.theta_cmd = min(th0 + rate * (t - EVENT_S), top)
            if stalled or t > EVENT_S + 40.0:
                st["t_rec"] = t
                st["theta_rec"] = fdm["attitude/theta-rad"]
                st["v_rec_kts"] = fdm["velocities/vc-kts"]
            return True
        tr = st["t_rec"]
        nose_down = th0 - 8.0 / _R2D
        if t < tr + 4.0:
            pilot.theta_cmd = _ramp(t, tr, tr + 1.5, st["theta_rec"], nose_down)
        else:
            pilot.theta_cmd = _ramp(t, tr + 4.0, tr + 8.0, nose_down, th0)
        if t >= tr + 0.5:
            _throttle(fdm, 1.0, ac.engines)
        return t < tr + 18.0
    return sched


SCHEDULES: dict[str, Callable[[Flight, Aircraft], Schedule]] = {
    "takeoff": _takeoff, "climb_leveloff": _climb_leveloff, "turn": _turn,
    "pullup_pushover": _pullup_pushover, "roll_reversal": _roll_reversal,
    "landing": _landing, "turbulence": _turbulence, "engine_failure": _engine_failure,
    "stall_recovery": _stall,
}


def fly(flight: Flight) -> tuple[list[tuple[float, float, float, float]], dict[str, Any]]:
    """Fly one flight; rows ``(t, fx, fy, fz)`` [s, m/s^2] from the record start, and what
    it measured."""
    import jsbsim

    ac = AIRCRAFT[flight.aircraft]
    cwd = os.getcwd()
    with tempfile.TemporaryDirectory(prefix="cuebench-jsbsim-") as tmp:
        os.chdir(tmp)
        try:
            fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
            fdm.set_debug_level(0)
            fdm["simulation/randomseed"] = flight.seed
            if not fdm.load_model(ac.model):
                raise RuntimeError(f"JSBSim could not load {ac.model}")
            ground = flight.klass == "takeoff"
            fdm["ic/psi-true-deg"] = 90.0
            fdm["ic/terrain-elevation-ft"] = 0.0
            if ground:
                fdm["ic/h-agl-ft"] = 0.0
                fdm["ic/vc-kts"] = 0.0
            elif flight.klass == "landing":
                fdm["ic/h-agl-ft"] = flight.p("start_agl_ft", 250.0)
                fdm["ic/vc-kts"] = ac.approach_kts
                fdm["ic/gamma-deg"] = -flight.p("glide_deg", 3.0)
            else:
                fdm["ic/h-sl-ft"] = flight.p("alt_ft", ac.cruise_ft)
                fdm["ic/vc-kts"] = flight.p("kts", ac.cruise_kts)
                fdm["ic/gamma-deg"] = 0.0
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1
            if flight.klass == "landing":
                fdm["gear/gear-cmd-norm"] = 1.0
                fdm["fcs/flap-cmd-norm"] = ac.landing_flap
            fdm["simulation/do_simple_trim"] = 2 if ground else 1
            pilot = Pilot(fdm)
            st: dict[str, Any] = {"throttle0": fdm["fcs/throttle-cmd-norm[0]"],
                                  "agl0": fdm["position/h-agl-ft"]}
            if ground:
                pilot.psi_ref = fdm["attitude/psi-rad"]
                pilot.theta_cmd = None
                fdm["fcs/left-brake-cmd-norm"] = fdm["fcs/right-brake-cmd-norm"] = 1.0
            else:
                pilot.h_ref_ft = fdm["position/h-sl-ft"] if flight.klass != "landing" else None
                pilot.theta_cmd = pilot.theta_trim if flight.klass == "landing" else None
            st["vs_kts"] = flight.p("stall_kts", 0.0)
            st["alpha_max_deg"] = flight.p("stall_alpha_deg", 15.0)
            sched = SCHEDULES[flight.klass](flight, ac)
            dt = fdm.get_delta_t()
            n_settle = round(SETTLE_S / dt)
            for _ in range(n_settle):
                pilot.apply()
                fdm.run()
            # the landing's heights are over the gear: the CG height at rest on the ground
            st["agl_gear"] = _gear_height_ft(ac.model) if flight.klass == "landing" else 0.0
            t0 = fdm.get_sim_time()
            rows: list[tuple[float, float, float, float]] = []
            peak: dict[str, float] = {"nz_max": -9.0, "nz_min": 9.0, "phi_max": 0.0,
                                      "alpha_max": -90.0, "v_min": 1e9, "v_max": 0.0}
            while True:
                t = fdm.get_sim_time() - t0
                if t > 180.0 or not sched(t, fdm, pilot, st):
                    break
                pilot.apply()
                if not fdm.run():
                    break
                fz = fdm["accelerations/a-pilot-z-ft_sec2"] * FT_TO_M
                rows.append((fdm.get_sim_time() - t0,
                             fdm["accelerations/a-pilot-x-ft_sec2"] * FT_TO_M,
                             fdm["accelerations/a-pilot-y-ft_sec2"] * FT_TO_M, fz))
                nz = -fz / 9.80665
                peak["nz_max"] = max(peak["nz_max"], nz)
                peak["nz_min"] = min(peak["nz_min"], nz)
                peak["phi_max"] = max(peak["phi_max"], abs(fdm["attitude/phi-deg"]))
                peak["alpha_max"] = max(peak["alpha_max"], fdm["aero/alpha-deg"])
                peak["v_min"] = min(peak["v_min"], fdm["velocities/vc-kts"])
                peak["v_max"] = max(peak["v_max"], fdm["velocities/vc-kts"])
                if not all(map(math.isfinite, rows[-1])):
                    raise RuntimeError(f"{flight.name}: JSBSim diverged at t = {t:.2f} s")
            meta = {"jsbsim_version": jsbsim.__version__, "sample_time_s": dt,
                    "events": {k: v for k, v in st.items() if k.startswith(("t_", "sink_"))},
                    **peak}
        finally:
            os.chdir(cwd)
    return rows, meta


_GEAR_FT: dict[str, float] = {}


def _gear_height_ft(model: str) -> float:
    """Height of the CG above the ground [ft] with the aircraft at rest on its gear (a
    ground trim of the model): the landing's flare height is measured from the gear."""
    import jsbsim

    if model not in _GEAR_FT:
        fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
        fdm.set_debug_level(0)
        fdm.load_model(model)
        fdm["ic/terrain-elevation-ft"] = 0.0
        fdm["ic/h-agl-ft"] = 0.0
        fdm["ic/vc-kts"] = 0.0
        fdm.run_ic()
        fdm["simulation/do_simple_trim"] = 2
        _GEAR_FT[model] = float(fdm["position/h-agl-ft"])
    return _GEAR_FT[model]


#: The manoeuvre classes and what their pilot does (the manifest's ``class``).
CLASSES: dict[str, str] = {
    "takeoff": "take-off and rotation: a ground trim at rest with the brakes on, full "
               "throttle and brake release at 3 s, the ground roll on a rudder heading hold, "
               "rotation to a pitch attitude at the rotation speed, lift-off and climb-out",
    "climb_leveloff": "climb and level-off: full throttle and a pitch-up at about 0.25 g, "
                      "then a level-off with the same pitch rate (started half the pitch "
                      "time before the target altitude) and an altitude hold",
    "turn": "a level turn of 30-60 deg bank: roll-in at a fixed roll rate, the bank held "
            "with the altitude hold pulling the load, roll-out",
    "pullup_pushover": "pull-up and push-over: pitch attitude up, through the trim to below "
                       "it, and back, each at a fixed pitch-attitude ramp",
    "roll_reversal": "roll reversal: roll to one bank, hold, roll through wings level to the "
                     "opposite bank, hold, roll out; the altitude hold pulls",
    "landing": "approach, flare and touchdown: a trimmed 2.5-3 deg approach, an exponential "
               "flare from 25-60 ft (sink rate -h/tau - 1 ft/s), throttle to idle below 10 ft, "
               "touchdown (the landing impact), the roll-out with the brakes",
    "turbulence": "straight and level in JSBSim's MIL-spec turbulence (turb-type 3: Dryden, "
                  "4: Tustin) from 3 s, wind at 20 ft and severity as given, the altitude "
                  "and bank holds flying",
    "engine_failure": "engine failure: one engine stopped at 3 s (set-running = 0), the bank "
                      "hold keeping the wings level without rudder (the asymmetric thrust of "
                      "a twin is flown with sideslip); a single-engine aircraft glides",
    "stall_recovery": "stall and recovery: throttle to idle, the pitch attitude raised 1.5 "
                      "deg/s until the stall speed or an angle of attack of 15 deg, then "
                      "nose down and full throttle, back to the trimmed attitude",
}

#: Aircraft whose flights form the test half (SPEC 12.6 split rule, written in the
#: manifest): every aircraft is in one half only; these five were chosen so that every
#: class has flights in both halves and both halves mix the groups (light, trainer,
#: fighter, airliner).
TEST_AIRCRAFT: frozenset[str] = frozenset({"c172p", "T37", "f15", "A320", "787-8"})

#: Every flight of the corpus: (class, aircraft, seed, parameters). Seeds are unique.
FLIGHTS: tuple[Flight, ...] = tuple(Flight(k, a, seed, params) for k, a, seed, params in [
    # take-off and rotation
    ("takeoff", "c172x", 101, (("rotate_deg", 8.0),)),
    ("takeoff", "c172p", 102, (("rotate_deg", 9.0),)),
    ("takeoff", "T37", 103, (("rotate_deg", 10.0),)),
    ("takeoff", "t6texan2", 104, (("rotate_deg", 10.0),)),
    ("takeoff", "f16", 105, (("rotate_deg", 12.0),)),
    ("takeoff", "737", 106, (("rotate_deg", 10.0),)),
    ("takeoff", "A320", 107, (("rotate_deg", 10.0),)),
    # climb and level-off
    ("climb_leveloff", "c172p", 201, (("pitch_deg", 6.0), ("climb_ft", 300.0))),
    ("climb_leveloff", "c182", 202, (("pitch_deg", 7.0), ("climb_ft", 400.0))),
    ("climb_leveloff", "t6texan2", 203, (("pitch_deg", 10.0), ("climb_ft", 1000.0))),
    ("climb_leveloff", "T38", 204, (("pitch_deg", 12.0), ("climb_ft", 2000.0))),
    ("climb_leveloff", "737", 205, (("pitch_deg", 6.0), ("climb_ft", 1000.0))),
    ("climb_leveloff", "B747", 206, (("pitch_deg", 5.0), ("climb_ft", 1000.0))),
    ("climb_leveloff", "787-8", 207, (("pitch_deg", 5.0), ("climb_ft", 800.0))),
    # turns of 30-60 deg bank
    ("turn", "c172x", 301, (("bank_deg", 30.0),)),
    ("turn", "c182", 302, (("bank_deg", 45.0),)),
    ("turn", "T37", 303, (("bank_deg", 45.0),)),
    ("turn", "T38", 304, (("bank_deg", 60.0),)),
    ("turn", "f16", 305, (("bank_deg", 60.0), ("roll_rate_dps", 45.0))),
    ("turn", "f15", 306, (("bank_deg", 45.0), ("roll_rate_dps", 30.0))),
    ("turn", "737", 307, (("bank_deg", 30.0), ("roll_rate_dps", 5.0))),
    ("turn", "B747", 308, (("bank_deg", 30.0), ("roll_rate_dps", 5.0))),
    # pull-up and push-over
    ("pullup_pushover", "c172p", 401, (("pitch_up_deg", 10.0), ("pitch_down_deg", -5.0))),
    ("pullup_pushover", "T37", 402, (("pitch_up_deg", 12.0), ("pitch_down_deg", -6.0))),
    ("pullup_pushover", "t6texan2", 403, (("pitch_up_deg", 15.0), ("pitch_down_deg", -8.0))),
    ("pullup_pushover", "T38", 404, (("pitch_up_deg", 15.0), ("pitch_down_deg", -8.0))),
    ("pullup_pushover", "f16", 405, (("pitch_up_deg", 20.0), ("pitch_down_deg", -10.0),
                                      ("period_s", 3.0))),
    ("pullup_pushover", "f15", 406, (("pitch_up_deg", 15.0), ("pitch_down_deg", -8.0))),
    ("pullup_pushover", "A320", 407, (("pitch_up_deg", 6.0), ("pitch_down_deg", -3.0),
                                       ("period_s", 6.0))),
    # roll reversals
    ("roll_reversal", "c172x", 501, (("bank_deg", 30.0), ("roll_rate_dps", 15.0))),
    ("roll_reversal", "c182", 502, (("bank_deg", 45.0), ("roll_rate_dps", 15.0))),
    ("roll_reversal", "t6texan2", 503, (("bank_deg", 60.0), ("roll_rate_dps", 40.0))),
    ("roll_reversal", "T37", 504, (("bank_deg", 45.0), ("roll_rate_dps", 30.0))),
    ("roll_reversal", "T38", 505, (("bank_deg", 60.0), ("roll_rate_dps", 60.0))),
    ("roll_reversal", "f16", 506, (("bank_deg", 60.0), ("roll_rate_dps", 90.0))),
    ("roll_reversal", "787-8", 507, (("bank_deg", 25.0), ("roll_rate_dps", 5.0))),
    ("roll_reversal", "global5000", 508, (("bank_deg", 30.0), ("roll_rate_dps", 8.0))),
    # approach, flare and touchdown
    ("landing", "c172x", 601, ()),
    ("landing", "c172p", 602, ()),
    ("landing", "c182", 603, ()),
    ("landing", "T37", 604, ()),
    ("landing", "737", 605, (("flare_ft", 60.0), ("flare_tau_s", 4.0))),
    ("landing", "f16", 606, (("flare_ft", 60.0), ("flare_tau_s", 4.0))),
    ("landing", "c182", 607, (("glide_deg", 2.5),)),
    # flight in turbulence (JSBSim's MIL-spec Dryden = 3 and Tustin = 4 models)
    ("turbulence", "c172x", 701, (("turb_type", 3.0), ("wind20_kts", 25.0), ("severity", 3.0))),
    ("turbulence", "c172x", 702, (("turb_type", 4.0), ("wind20_kts", 30.0), ("severity", 4.0))),
    ("turbulence", "c182", 703, (("turb_type", 3.0), ("wind20_kts", 30.0), ("severity", 3.0))),
    ("turbulence", "T38", 704, (("turb_type", 4.0), ("wind20_kts", 40.0), ("severity", 4.0))),
    ("turbulence", "737", 705, (("turb_type", 3.0), ("wind20_kts", 40.0), ("severity", 4.0))),
    ("turbulence", "737", 706, (("turb_type", 4.0), ("wind20_kts", 45.0), ("severity", 5.0))),
    ("turbulence", "A320", 707, (("turb_type", 3.0), ("wind20_kts", 35.0), ("severity", 4.0))),
    ("turbulence", "787-8", 708, (("turb_type", 4.0), ("wind20_kts", 45.0), ("severity", 4.0))),
    # engine failure
    ("engine_failure", "737", 801, (("engine", 0.0),)),
    ("engine_failure", "A320", 802, (("engine", 1.0),)),
    ("engine_failure", "B747", 803, (("engine", 0.0),)),
    ("engine_failure", "787-8", 804, (("engine", 1.0),)),
    ("engine_failure", "global5000", 805, (("engine", 1.0), ("kts", 250.0), ("alt_ft", 15000.0))),
    ("engine_failure", "global5000", 806, (("engine", 0.0),)),
    ("engine_failure", "c182", 807, (("engine", 0.0),)),
    ("engine_failure", "T37", 808, (("engine", 1.0),)),
    # stall and recovery
    ("stall_recovery", "c172x", 901, (("stall_kts", 50.0),)),
    ("stall_recovery", "c172p", 902, (("stall_kts", 52.0),)),
    ("stall_recovery", "c182", 903, (("stall_kts", 56.0),)),
    ("stall_recovery", "T37", 904, (("stall_kts", 80.0),)),
    ("stall_recovery", "t6texan2", 905, (("stall_kts", 88.0),)),
    ("stall_recovery", "T38", 906, (("stall_kts", 170.0),)),

])
