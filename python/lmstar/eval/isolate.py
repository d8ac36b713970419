"""One instance in its own process: start it, poll it, kill it at the hard limit, and turn a
death into a row. The local runner keeps many of these in flight; on a Ray cluster every task
runs one with :func:`run_isolated`, so both give the same isolation (time limit + grace, the
memory cap of ``RLIMIT_AS``, crashes as rows).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import tempfile
import time
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import Any, Dict, Optional, Tuple

from .worker import SolveFn, child_main

__all__ = ["Worker", "context", "run_isolated", "start_worker"]


def context() -> Any:
    """The start method of the workers: ``forkserver`` (a clean server process forks them, so
    threads and libraries of the caller never leak in), ``spawn`` where there is none."""
    return mp.get_context("forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn")


@dataclass
class Worker:
    """A started worker process and how to hear from it."""

    proc: Any
    conn: Any
    stderr: Path
    started: float

    def poll(self, time_limit: float, grace_s: float, memory_limit: Optional[int]) -> Optional[Dict[str, Any]]:
        """The measured row once the worker is done (or was killed, or died); ``None`` while
        it is still running within ``time_limit + grace_s``."""
        measured: Optional[Dict[str, Any]] = None
        alive = self.proc.is_alive()  # before the poll: a worker sends, then exits
        if self.conn.poll():
            try:
                measured = self.conn.recv()
            except (EOFError, OSError):
                measured = None
        hard_limit = time_limit + grace_s
        if measured is None and alive:
            if time.monotonic() - self.started <= hard_limit:
                return None
            self.proc.kill()
            measured = {"status": "timeout", "message": f"the worker was killed after {hard_limit:g} s "
                        f"(time limit {time_limit:g} s + grace {grace_s:g} s)"}
        self.proc.join()
        if measured is None:
            measured = self.death_row(memory_limit)
        self.close()
        return measured

    def death_row(self, memory_limit: Optional[int]) -> Dict[str, Any]:
        """The row of a worker that died without sending one (``crashed`` or ``memory``)."""
        code = self.proc.exitcode
        tail = ""
        try:
            tail = self.stderr.read_text(encoding="utf-8", errors="replace").strip()[-400:]
        except OSError:
            pass
        how = f"signal {signal.Signals(-code).name}" if code is not None and code < 0 else f"exit code {code}"
        message = f"the worker died ({how}) without a result" + (f"; stderr: {' '.join(tail.split())}" if tail else "")
        out_of_memory = "memory allocation of" in tail or "MemoryError" in tail or "Cannot allocate memory" in tail
        status = "memory" if out_of_memory else "crashed"
        if memory_limit is not None and not out_of_memory and code in (-signal.SIGABRT, -signal.SIGSEGV):
            message += f" (possibly out of memory under the {memory_limit / (1 << 30):g} GiB cap)"
        return {"status": status, "message": message}

    def kill(self) -> None:
        self.proc.kill()
        self.proc.join()
        self.close()

    def close(self) -> None:
        self.conn.close()
        try:
            self.stderr.unlink()
        except OSError:
            pass


def start_worker(ctx: Any, task: Dict[str, Any], work_dir: Path, memory_limit: Optional[int],
                 solve_fn: Optional[SolveFn]) -> Worker:
    """Starts one worker process on ``task`` (see :func:`lmstar.eval.worker.measure`)."""
    receive, send = ctx.Pipe(duplex=False)
    stderr = work_dir / f"worker-{os.getpid()}-{time.monotonic_ns()}.stderr"
    proc = ctx.Process(target=child_main, args=(task, send, str(stderr), memory_limit, solve_fn), daemon=True)
    proc.start()
    send.close()
    return Worker(proc, receive, stderr, time.monotonic())


def run_isolated(task: Dict[str, Any], time_limit: float, grace_s: float, memory_limit: Optional[int],
                 solve_fn: Optional[SolveFn] = None) -> Tuple[Dict[str, Any], float]:
    """Runs one task in its own process to the end; returns ``(measured row, wall seconds)``.
    (What a Ray task of ``lmstar eval --ray`` does.)"""
    with tempfile.TemporaryDirectory(prefix="lmstar-eval-") as tmp:
        w = start_worker(context(), task, Path(tmp), memory_limit, solve_fn)
        try:
            while True:
                wait([w.conn, w.proc.sentinel], timeout=0.25)
                measured = w.poll(time_limit, grace_s, memory_limit)
                if measured is not None:
                    return measured, time.monotonic() - w.started
        except BaseException:
            w.kill()
            raise
