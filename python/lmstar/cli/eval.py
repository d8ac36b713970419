"""The ``eval``, ``report`` and ``viz`` commands of the ``lmstar`` command line.

- ``lmstar eval --config configs/eval/quick.toml [--out DIR] [--workers K] [--resume]`` runs a
  sweep and appends one row per instance to ``DIR/results.jsonl``;
- ``lmstar report RESULTS.jsonl -o DIR`` writes ``DIR/report.md`` with its figures;
- ``lmstar viz RESULT.txt -o out.svg`` animates a ``result.txt`` solution on its map.

Bad input raises :class:`lmstar.InvalidInputError`, which the command line turns into one
``lmstar: error: ...`` line and exit status 2. ``eval`` exits 1 when a solution fails validation
or a row failed to run (error, crashed).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from .._lmstar import InvalidInputError
from .common import number

__all__ = ["register"]


def _step_time(text: str) -> float:
    value = number(text)
    if not 0.01 <= value <= 60:
        raise argparse.ArgumentTypeError(f"must be in [0.01, 60] seconds, got {text}")
    return value


def register(sub: Any) -> None:
    """Adds the ``eval``, ``report`` and ``viz`` sub-commands to the ``lmstar`` parser."""
    from .common import positive_int as _workers
    p = sub.add_parser("eval", help="run an evaluation sweep (test sets x planners x eps x N)",
                       description="Run every instance of an evaluation config, each in its own worker "
                                   "process, appending one row per instance to DIR/results.jsonl. Exits 1 when "
                                   "a row failed to run (error, crashed) or a solution failed validation.")
    p.add_argument("--config", required=True, metavar="CONFIG.toml", help="evaluation config (configs/eval/)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: results/eval/<config name>)")
    p.add_argument("--workers", type=_workers, default=None, metavar="K",
                   help="parallel worker processes (default: the config's, else the number of CPUs)")
    p.add_argument("--resume", action="store_true",
                   help="continue the sweep in DIR: rows already in results.jsonl are not run again; "
                        "a config that changed since (DIR/configs.json) is refused with the differences")
    p.add_argument("--force-append", action="store_true",
                   help="with --resume: add the rows of a changed config to the same results.jsonl "
                        "(the report then lists every config)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run the instances as Ray tasks on the cluster at ADDRESS (HOST:PORT, or 'local' for "
                        "a Ray instance of this process); same limits and rows as a local run")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_eval)

    p = sub.add_parser("report", help="write report.md and figures from a results.jsonl",
                       description="Summarise an evaluation: success rates, runtimes, the paper's Tables "
                                   "I-III, SoC / lower bound, and a conflict-location figure.")
    p.add_argument("results", metavar="RESULTS.jsonl", help="the results of 'lmstar eval'")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="output folder for report.md and PNGs")
    p.add_argument("--pair", nargs=2, action="append", default=None, metavar=("A", "B"),
                   help="compare planner B against planner A (labels; repeatable; default: the config's "
                        "pairs (configs.json beside the results), else every planner against mstar and "
                        "each avoid / LM* variant against its base planner)")
    p.add_argument("--conflict-instance", default=None, metavar="TESTSET/MAP/SCEN/N/EPS",
                   help="the instance of the conflict figure (default: chosen from the data)")
    p.add_argument("--command", default=None, metavar="TEXT",
                   help="the command that regenerates the results, for the report header (default: "
                        "the eval and report commands, from the rows)")
    p.add_argument("--note", default=None, metavar="TEXT", help="a line for the report header")
    p.set_defaults(run=_cmd_report)

    p = sub.add_parser("viz", help="animate a result.txt solution as an SVG",
                       description="Write an animated SVG (one key frame per time step) of the solution in "
                                   "a result.txt on its map.")
    p.add_argument("result", metavar="RESULT.txt", help="the result file ('lmstar solve -o')")
    p.add_argument("-o", "--out", required=True, metavar="out.svg", help="the SVG to write")
    p.add_argument("-m", "--map", default=None, metavar="MAP",
                   help="the map (default: the result's map_file, relative to the result file)")
    p.add_argument("--step-time", type=_step_time, default=0.4, metavar="SECONDS",
                   help="seconds per time step (default: 0.4)")
    p.add_argument("--gif", default=None, metavar="out.gif", help="also write a GIF (matplotlib)")
    p.add_argument("--trails", action="store_true", help="draw each agent's whole path as a faint trail")
    p.set_defaults(run=_cmd_viz)


def _cmd_eval(args: argparse.Namespace) -> int:
    from ..eval import load_config, run_sweep

    config = load_config(args.config)
    out = Path(args.out) if args.out is not None else Path("results") / "eval" / config.name
    summary = run_sweep(config, out, workers=args.workers, resume=args.resume, progress=not args.no_progress,
                        force_append=args.force_append, ray_address=args.ray)
    counts = ", ".join(f"{n} {s}" for s, n in sorted(summary.written.items())) or "nothing new"
    print(f"lmstar eval {config.name}: {counts}; {summary.already_done} already done; "
          f"{summary.wall_s:.1f} s; rows in {summary.results}")
    print(f"  next: lmstar report {summary.results} -o {out}")
    for msg in summary.invalid:
        print(f"lmstar: {msg}", file=sys.stderr)
    failed = {s: n for s, n in summary.written.items() if s in ("error", "crashed", "invalid")}
    if failed:
        what = ", ".join(f"{n} {s}" for s, n in sorted(failed.items()))
        print(f"lmstar: {sum(failed.values())} row(s) failed to run ({what}); their messages are in "
              f"{summary.results} and report.md shows them apart", file=sys.stderr)
        return 1
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ..eval.report import write_report

    pairs = [tuple(p) for p in args.pair] if args.pair else None
    path = write_report(Path(args.results), Path(args.out), pairs=pairs, conflict_instance=args.conflict_instance,
                        command=args.command, note=args.note)
    print(f"wrote {path}")
    return 0


def _cmd_viz(args: argparse.Namespace) -> int:
    from .. import _lmstar
    from .common import result_map
    from ..viz import write_gif, write_svg

    res = _lmstar.read_result(args.result)
    map_path = result_map(args.result, res, args.map)
    grid = _lmstar.read_map(map_path)
    if not res["paths"]:
        raise InvalidInputError(f"{args.result} holds no solution to animate")
    title = f"{Path(args.result).name} on {Path(map_path).name}"
    starts = [(int(r), int(c)) for r, c in res["starts"]]
    goals = [(int(r), int(c)) for r, c in res["goals"]]
    frames = write_svg(args.out, grid, starts, goals, res["paths"], step_time=args.step_time,
                       title=title, trails=args.trails)
    print(f"wrote {args.out} ({len(res['paths'])} agents, {frames} frames)")
    if args.gif is not None:
        write_gif(args.gif, grid, goals, res["paths"], step_time=args.step_time, title=Path(map_path).stem,
                  trails=args.trails)
        print(f"wrote {args.gif}")
    return 0
