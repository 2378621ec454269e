"""The suite's studies of record that a run report links (SPEC 12.6).

They are the repository's own measurements (``reports/studies/``, each written by a
script in ``studies/``), not findings of the run being reported: the report lists them
apart, under their own heading, with the command that regenerates each.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["REPOSITORY_URL", "STUDIES_OF_RECORD", "Study", "studies_of_record"]

#: The repository (``[project.urls] Repository``); the paths below are inside it.
REPOSITORY_URL = "https://github.com/cueing-bench/cueing-bench"


@dataclass(frozen=True)
class Study:
    """One study of record: its file in the repository, what it shows, its command."""

    path: str
    shows: str
    command: str


STUDIES_OF_RECORD: tuple[Study, ...] = (
    Study("reports/studies/ablation.md",
          "how much of the MPC's lead over the open-loop filter measured feedback and "
          "constraint handling each make, nominal and under model error",
          "python studies/ablation.py"),
    Study("reports/studies/v2_classes.md",
          "the v2 headline per manoeuvre class: where the MPC beats the best linear "
          "baseline, where it does not, and the pathway behind each loss",
          "python studies/v2_classes.py reports/latest"),
    Study("reports/studies/preload.md",
          "the common neutral of the flight preset at 0, 4 and 8 deg on the same flights",
          "python studies/presets_compare.py --configs flight,flight:preload_deg=0,"
          "flight:preload_deg=8 --datasets v2-flights --algorithms none,classical,lqr,"
          "lqr[open_loop],lqr_aw,mpc_unconstrained,mpc_daqp --out "
          "reports/studies/preload.md"),
    Study("reports/studies/limit_cycles.md",
          "realtime and flight_realtime (1 kHz): no limit cycle of the linear baselines "
          "with their per-preset defaults on any built-in dataset; section 5's weights "
          "with and without",
          "python studies/limit_cycles.py --out reports/studies/limit_cycles.md"),
    Study("reports/studies/tune_realtime.md",
          "the equal-budget tune at 1 kHz behind the per-preset defaults",
          "cuebench tune examples/tune_realtime.toml --jobs 2"),
    Study("reports/studies/host_presets.md",
          "host60 and host50 (a 60 / 50 Hz host with jitter and drops) against a clean "
          "100 Hz, every built-in algorithm",
          "python studies/presets_compare.py --configs flight,host60,host50 --datasets "
          "v2-flights --algorithms all --out reports/studies/host_presets.md"),
    Study("reports/studies/drive_shaping.md",
          "the drive's command shaping on and off at 1 kHz",
          "python studies/presets_compare.py --configs realtime,realtime:drive_shaping="
          "false --datasets v1 --out reports/studies/drive_shaping.md"),
)


def studies_of_record() -> list[str]:
    """One line per study: the file in the repository, what it shows and its command."""
    return [f"{s.path}: {s.shows} (command: {s.command})" for s in STUDIES_OF_RECORD]
