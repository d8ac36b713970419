"""Peer solvers on the same plots: run a user's MAPF binary on one instance and judge its answer
with lmstar's own validator.

A peer is a planner entry of an eval config with a ``name`` and a shell ``command`` template
(see :class:`lmstar.eval.config.PlannerSpec`); the worker fills in the instance, runs it in its
own process group under the sweep's time limit, reads the LaCAM-format ``result.txt`` it wrote
to ``{out}``, checks that its starts and goals are the instance's, validates the paths and
computes the costs itself (SoC, sum of loss, makespan, soc_lb), never trusting the file's.

Status: ``solved`` (a valid solution), ``invalid`` (the validator rejects it, or it answers
another instance), ``timeout`` (killed at the limit, or a result that says ``solved=0``),
``error`` (a non-zero exit, or no readable result). ``runtime_s`` is the file's ``comp_time``
(ms) when it has one, else the wall time; ``first_solution_s`` is the file's
``comp_time_initial_solution`` (ms; LaCAM3 writes it: the time to its first solution, which it
then improves) where it has one, else ``None``.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any, Dict, Optional, Union

__all__ = ["FIRST_SOLUTION_KEY", "check_command", "first_solution_ms", "run_external"]

#: Seconds a peer may overrun the sweep's time limit before it is killed (start-up, writing).
OVERRUN_S = 2.0


def check_command(command: str) -> None:
    """Raises ``ValueError`` when the command's program is not an executable on this machine."""
    try:
        program = shlex.split(command)[0]
    except (ValueError, IndexError) as e:
        raise ValueError(f"cannot parse the command {command!r}: {e}") from None
    if shutil.which(program) is None and not (os.path.isfile(program) and os.access(program, os.X_OK)):
        raise ValueError(f"{program!r} is not an executable on this machine (PATH or a path)")


def _kill(proc: "subprocess.Popen[str]") -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        proc.kill()


#: The key of a LaCAM3 result.txt that gives the time to its first solution (ms).
FIRST_SOLUTION_KEY = "comp_time_initial_solution"


def first_solution_ms(path: Union[str, Path]) -> Optional[float]:
    """The ``comp_time_initial_solution=`` (ms) of a result file, ``None`` where it has none or
    the value is not a finite number >= 0 (the other keys are :func:`lmstar.read_result`'s)."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            for line in f:
                key, sep, value = line.partition("=")
                if sep and key.strip() == FIRST_SOLUTION_KEY:
                    try:
                        ms = float(value.strip())
                    except ValueError:
                        return None
                    return ms if ms >= 0 and ms != float("inf") else None
                if key.strip() == "solution":
                    break
    except OSError:
        return None
    return None


def run_external(task: Dict[str, Any]) -> Dict[str, Any]:
    """Runs the peer of ``task["solve_kwargs"]["command"]`` on the task's instance; returns the
    status and measurement fields of its row (the caller fills the rest with ``None``)."""
    import lmstar

    grid, starts, goals = lmstar.load_instance(task["map_path"], task["scen_path"], task["agents"])
    limit = task["time_limit"]
    with tempfile.TemporaryDirectory(prefix="lmstar-peer-") as tmp:
        out = Path(tmp) / "result.txt"
        fields = {"map": task["map_path"], "scen": task["scen_path"], "n": task["agents"],
                  "time_limit": f"{limit:g}", "eps": f"{task['eps']:g}", "seed": task.get("seed", 0), "out": str(out)}
        command = task["solve_kwargs"]["command"].format(**{k: shlex.quote(str(v)) for k, v in fields.items()})
        started = time.perf_counter()
        proc = subprocess.Popen(command, shell=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        try:
            _, err = proc.communicate(timeout=None if limit is None else limit + OVERRUN_S)
        except subprocess.TimeoutExpired:
            _kill(proc)
            proc.communicate()
            return {"status": "timeout", "message": f"killed after {limit + OVERRUN_S:g} s", "runtime_s": limit}
        wall = time.perf_counter() - started
        tail = " ".join((err or "").split())[-300:]
        if proc.returncode != 0:
            return {"status": "error",
                    "message": f"exit code {proc.returncode}" + (f"; stderr: {tail}" if tail else ""),
                    "runtime_s": wall}
        if not out.is_file():
            return {"status": "error", "message": f"the command exited 0 but wrote no result file at {out}",
                    "runtime_s": wall}
        try:
            res = lmstar.read_result(str(out))
        except lmstar.LmstarError as e:
            return {"status": "error", "message": f"unreadable result: {e}", "runtime_s": wall}
        first_ms = first_solution_ms(out)
    comp_time_ms = res["comp_time_ms"]  # optional in the file: the wall time where it is missing (or 0)
    runtime = float(comp_time_ms) / 1000.0 if comp_time_ms else wall
    row: Dict[str, Any] = {"runtime_s": runtime, "soc_lb": None,
                           "first_solution_s": None if first_ms is None or not res.get("paths") else first_ms / 1000.0}
    if not res.get("paths"):
        return {**row, "status": "timeout", "message": "the solver reports no solution (solved=0)"}
    problems = []
    if [tuple(c) for c in res["starts"]] != [tuple(c) for c in starts] or \
            [tuple(c) for c in res["goals"]] != [tuple(c) for c in goals]:
        problems.append("its starts / goals are not the instance's first N")
    report = lmstar.validate(grid, starts, goals, res["paths"])
    problems += list(report["violations"])
    if problems:
        return {**row, "status": "invalid", "valid": False, "violations": problems[:20],
                "message": f"the validator rejects the solution: {len(problems)} problem(s), first: {problems[0]}"}
    costs = report["costs"]
    return {**row, "status": "solved", "valid": True, "message": "", "soc": costs["soc"],
            "sum_of_loss": costs["sum_of_loss"], "makespan": costs["makespan"], "soc_lb": costs["soc_lb"]}
