"""``cuebench check`` in a child process: a check cannot pass what it cannot see.

The CLI runs :func:`~cueing_bench.sim.checker.check_algorithm` in a child Python process
(``python -m cueing_bench.sim.check_child``) and reads its report from a file the child
writes when it is done; before each rule the child notes which rule is running. The
parent turns what the in-process check cannot observe into the failed rule
``host_survives``:

- the child exits before it reports (``os._exit``, ``sys.exit`` or a crash inside the
  plugin): the rule that was running is named with the exit code;
- the child does not report within the time limit plus :data:`STARTUP_GRACE_S` (a hang):
  it is killed, and the running rule is named;
- the plugin leaves non-daemon threads running after the check (a worker process that
  runs it would never exit): the child reports them, and exits without waiting for them.

So the whole ``cuebench check`` ends within ``--time-limit`` + :data:`STARTUP_GRACE_S`
seconds, whatever the plugin does.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import threading
from dataclasses import asdict
from pathlib import Path

from cueing_bench.sim.checker import CheckReport

__all__ = ["HOST_RULE", "STARTUP_GRACE_S", "check_in_child"]

#: The rule the parent fails when the child dies, hangs or leaves threads behind.
HOST_RULE = "host_survives"
#: Seconds the child may take beyond the check's own time limit (start-up, imports).
STARTUP_GRACE_S = 20.0


def _read(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def check_in_child(algorithm: str, time_limit_s: float) -> CheckReport:
    """Run the check of ``algorithm`` (a name or ``module:Class``) in a child process.

    Returns
    -------
    CheckReport
        The child's report, with ``host_survives`` failed when the child died, hung or
        left threads running.
    """
    with tempfile.TemporaryDirectory(prefix="cuebench-check-") as tmp:
        result, status = Path(tmp) / "report.json", Path(tmp) / "running.txt"
        cmd = [sys.executable, "-m", "cueing_bench.sim.check_child", algorithm,
               repr(float(time_limit_s)), str(result), str(status)]
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, start_new_session=True)
        timeout = time_limit_s + STARTUP_GRACE_S if time_limit_s != float("inf") else None
        hung = False
        try:
            code = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            hung = True
            os.killpg(proc.pid, 9)
            code = proc.wait()
        data = _read(result)
        try:
            running = status.read_text(encoding="utf-8").strip()
        except OSError:
            running = ""
    if data is not None and "error" in data:  # a bad name: the parent's one-line error
        from cueing_bench.errors import ConfigError

        raise ConfigError(str(data["error"]))
    report = (CheckReport(**{**data["report"], "algorithm": data["report"].get(
        "algorithm", algorithm)}) if data else CheckReport(algorithm))
    where = f" during rule {running}" if running else " before the first rule"
    if hung:
        report.failures[HOST_RULE] = [
            f"the check did not finish within its time limit of {time_limit_s:g} s (+ "
            f"{STARTUP_GRACE_S:g} s start-up){where}: a hang or a thread that never ends; "
            "the check's process was killed"]
    elif data is None:
        report.failures[HOST_RULE] = [
            f"the check's process ended with exit code {code}{where} without reporting: "
            "the plugin ended its host (os._exit, sys.exit or a crash)"]
    elif data.get("threads"):
        report.failures[HOST_RULE] = [
            f"{len(data['threads'])} non-daemon thread(s) still running after the check "
            f"({', '.join(data['threads'][:3])}): a process that runs the plugin would "
            "never exit"]
    else:
        report.passed.append(HOST_RULE)
    return report


def _child(argv: list[str]) -> None:
    """The child: run the check, note each rule, write the report, exit at once."""
    from cueing_bench.errors import CueingBenchError
    from cueing_bench.sim.checker import check_algorithm

    algorithm, limit, result, status = argv[0], float(argv[1]), Path(argv[2]), Path(argv[3])

    def note(rule: str) -> None:
        status.write_text(rule, encoding="utf-8")

    try:
        report = check_algorithm(algorithm, raise_on_failure=False, time_limit_s=limit,
                                 on_rule=note)
    except CueingBenchError as exc:
        result.write_text(json.dumps({"error": str(exc)}), encoding="utf-8")
        os._exit(2)
    stray = [t.name for t in threading.enumerate()
             if t is not threading.main_thread() and t.is_alive() and not t.daemon]
    note("")
    result.write_text(json.dumps({"report": asdict(report), "threads": stray}, default=str),
                      encoding="utf-8")
    sys.stdout.flush()
    os._exit(0)  # never wait for a plugin's threads


if __name__ == "__main__":
    _child(sys.argv[1:])
