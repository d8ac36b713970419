"""``lmstar solve`` and ``demo``: planning on one instance (``gen``, ``validate`` and ``maps`` are
:mod:`lmstar.cli.files`'s).

Every map and scenario argument is a path or, where no file is there, the name of a file shipped
with lmstar (``lmstar maps`` lists them): ``-m room-32-32-4.map`` works from any directory.

Running out of time, nodes, expansions or memory is a result (exit 0, status reported). The policy
flags come from the one options table, :mod:`lmstar.options`. MovingAI files use
``x = col, y = row``; everything printed here is ``(row, col)`` except the ``result.txt`` file,
which keeps the LaCAM ``(x,y)`` convention that mapf-visualizer reads.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any, Dict, List, Optional, Tuple

from .. import _lmstar
from ..limits import DEFAULT_MEMORY_LIMIT
from ..options import PolicyOptions, add_cli_arguments, check_applies, cli_options, option_specs
from ..planner import (LACAM, LMSTAR, MSTAR_PLANNERS, PLANNERS, POLICIES, SolveResult, resolve_planner, solve,
                       write_result)
from ..shipped import data_path, find_map
from .common import (MEMORY_LIMIT_HELP, UsageError, format_bytes, inflation, input_file, memory_size, positive_float,
                     positive_int, seed)

__all__ = ["register"]

_PLANNER_CHOICES = PLANNERS + (LMSTAR,)
_DEMO_MAP = "random-32-32-20.map"
_DEMO_SCEN = "random-32-32-20-random-1.scen"


def _add_search_options(p: argparse.ArgumentParser, eps: float = 1.0) -> None:
    p.add_argument("--planner", default="odrmstar", choices=_PLANNER_CHOICES, metavar="NAME",
                   help="mstar, rmstar, odmstar or odrmstar, the M* family (default: odrmstar); lacam, LaCAM*, "
                        "for hundreds of agents (a first answer fast, then better ones while -t lasts with --anytime; "
                        "--policy optimal or paths); lmstar is LM*(ODrM*), what 'lmstar demo' runs: odrmstar with "
                        "--policy model (LM* in M* is --planner mstar --policy model)")
    p.add_argument("-e", "--eps", "--inflation", dest="eps", type=inflation, default=eps, metavar="EPS",
                   help=f"heuristic inflation eps >= 1; 1 is optimal in sum of loss (default: {eps})")
    p.add_argument("-t", "--time-limit", dest="time_limit", type=positive_float, default=60.0, metavar="SECONDS",
                   help="wall-clock limit; running out is a 'timeout' result (default: 60)")
    p.add_argument("--node-limit", type=positive_int, default=None, metavar="N",
                   help="limit on generated nodes, each counted once; running out is a 'node_limit' result "
                        "(default: none)")
    _add_work_limits(p)
    p.add_argument("--anytime", action="store_true",
                   help="anytime: searches at decreasing eps (10, 3, 2, 1.5, 1.2, 1.1, 1.05, down to -e) until "
                        "-t / --node-limit / --expansion-limit or a proven optimum; prints the best solution, "
                        "every improvement and the proven bound. The schedule stops at -e: with -e above 1 it "
                        "never goes below it, and with -e 10 or more it is a single round (one search at -e); "
                        "leave -e at 1 for the whole schedule. With --planner lacam: refine the first solution "
                        "until -t or a proven optimum (one search, no schedule)")
    p.add_argument("--seed", type=seed, default=0, metavar="S",
                   help="for --planner lacam: the seed of PIBT's tie-break among equally close agents and moves "
                        "(the same seed gives the same solution) (default: 0)")
    p.add_argument("--policy", default=None, choices=POLICIES,
                   help="individual policy of the uncoupled agents: optimal (BFS, default), avoid (a "
                        "shortest move that no other agent occupies, heads for or can reach while coupled, looking "
                        "5 steps ahead, and otherwise follows paths' choice; keeps every guarantee), paths (each "
                        "agent's shortest path chosen before the search to meet the others' least; keeps every "
                        "guarantee) or model (LM*: the learned model, asked about agents near another)")
    p.add_argument("--model", default=None, metavar="MODEL.onnx",
                   help="an exported model for --policy model, or the file name of a model shipped with lmstar, e.g. "
                        "lmstar-local-avoid-mean3.onnx (docs/model-card.md) (default: the shipped "
                        "lmstar-local-32.onnx)")
    add_cli_arguments(p)


def _add_work_limits(p: argparse.ArgumentParser) -> None:
    """--expansion-limit and --memory-limit (``solve``, ``demo``)."""
    p.add_argument("--expansion-limit", type=positive_int, default=None, metavar="N",
                   help="limit on expansions, re-expansions included (the work; --node-limit bounds distinct "
                        "nodes); running out is an 'expansion_limit' result (default: none)")
    p.add_argument("--memory-limit", type=memory_size, default=DEFAULT_MEMORY_LIMIT, metavar="SIZE",
                   help=MEMORY_LIMIT_HELP)


def register(sub: Any) -> None:
    """Adds ``solve`` and ``demo`` to the ``lmstar`` parser."""
    p = sub.add_parser("solve", help="solve the first K agents of a MovingAI scenario",
                       description="Solve the first K agents of a MovingAI scenario and print the result.")
    p.add_argument("-m", "--map", default=None, metavar="MAP.map",
                   help="MovingAI map file, or the name of a shipped map (lmstar maps), e.g. room-32-32-4.map "
                        "(default: the map the scenario names, relative to the scenario's folder, else the "
                        "shipped map of that name)")
    p.add_argument("-i", "--scen", required=True, metavar="SCEN.scen",
                   help="MovingAI scenario file, or the name of a shipped scenario, e.g. room-32-32-4-random-1.scen")
    p.add_argument("-N", "--agents", required=True, type=positive_int, metavar="K",
                   help="number of agents: the first K lines of the scenario")
    p.add_argument("--no-map-check", dest="check_map", action="store_false",
                   help="load the scenario even if the map it names is not -m's file name (same size needed)")
    _add_search_options(p)
    p.add_argument("-o", "--output", default=None, metavar="result.txt",
                   help="write the LaCAM-style result.txt that mapf-visualizer reads")
    p.add_argument("--json", action="store_true", help="print one JSON object (paths as [row, col] pairs)")
    p.add_argument("--svg", default=None, metavar="OUT.svg",
                   help="animate the solution with the M* layer: the agents M* coupled at each step ringed in red, "
                        "the cells where it found conflicts crossed (see also 'lmstar viz')")
    p.add_argument("--gif", default=None, metavar="OUT.gif", help="the same animation as a GIF")
    p.set_defaults(run=_cmd_solve)

    p = sub.add_parser("demo", help=f"solve the shipped {_DEMO_MAP[:-4]} benchmark with ODrM* and LM*",
                       description=f"Solve the first N agents of the shipped {_DEMO_SCEN} on {_DEMO_MAP} "
                                   "with ODrM* and with LM* (the shipped model), and print them side by side.")
    p.add_argument("-N", "--agents", type=positive_int, default=20, metavar="N", help="number of agents (default: 20)")
    p.add_argument("-e", "--eps", "--inflation", dest="eps", type=inflation, default=1.1, metavar="EPS",
                   help="heuristic inflation eps >= 1 (default: 1.1)")
    p.add_argument("-t", "--time-limit", dest="time_limit", type=positive_float, default=60.0, metavar="SECONDS",
                   help="wall-clock limit per planner (default: 60)")
    p.add_argument("--node-limit", type=positive_int, default=None, metavar="N", help="limit on generated nodes")
    _add_work_limits(p)
    p.add_argument("--lm-planner", default="odrmstar", choices=MSTAR_PLANNERS,
                   help="the M* variant LM* runs in (default: odrmstar)")
    p.add_argument("--model", default=None, metavar="MODEL.onnx",
                   help="an exported model, or the name of a shipped one (default: the shipped default model)")
    p.set_defaults(run=_cmd_demo)

def _check_policy(args: argparse.Namespace) -> Tuple[str, str]:
    """The planner and policy the flags name (``--planner lmstar`` resolved); rejects a policy
    option the run does not take (the rules of :func:`lmstar.options.check_applies`)."""
    planner, policy = resolve_planner(args.planner, args.policy)
    if args.model is not None and policy != "model":
        raise UsageError("--model is used with --policy model or --planner lmstar")
    base = policy if policy in ("avoid", "paths") else "optimal"
    if policy == "model":
        base = args.base_policy or "avoid"
    why = check_applies(cli_options(args), planner=planner, policy=policy, base=base)
    if why is not None:
        flag = next(s.flag for s in option_specs(PolicyOptions) if s.name == why[0])
        raise UsageError(f"{flag} {why[1]}")
    return planner, policy


def _notes(args: argparse.Namespace, policy: str) -> List[str]:
    """One line per option given that has no effect at the settings chosen (printed to stderr as
    ``lmstar: note: ...``; the run goes on)."""
    notes: List[str] = []
    if policy == "model" and args.planner != LACAM:
        from ..learned.policy import DEFAULT_MODE

        mode = args.policy_mode or DEFAULT_MODE
        if mode == "bounded" and args.eps == 1.0 and not args.anytime:
            notes.append("the model is not asked at eps 1 in bounded mode (the bound leaves it no room: the search "
                         "runs its base policy); use -e 1.1 or --policy-mode tie-break")
        if mode == "tie-break" and args.fallback_slack is not None:
            notes.append("--fallback-slack has no effect in tie-break mode (the model re-ranks shortest moves only, "
                         "so no node leaves a shortest path); it applies to free and bounded mode")
    if args.seed != 0 and args.planner != LACAM:
        notes.append("--seed has no effect on the M* family (its searches are deterministic without one); it seeds "
                     "--planner lacam")
    if args.anytime and args.eps > 1.0 and args.planner != LACAM:
        from ..anytime import schedule_for

        rounds = schedule_for(args.eps)
        if len(rounds) == 1:
            notes.append(f"--anytime at eps {args.eps:g} is a single round (the schedule is cut at -e, and no "
                         "inflation of it is larger), the same search as without --anytime; leave -e at 1 for the "
                         "schedule 10, 3, ..., 1")
        else:
            notes.append(f"--anytime runs eps {', '.join(f'{e:g}' for e in rounds)} and stops there (the schedule is "
                         "cut at -e); leave -e at 1 to go on to a proven optimum")
    return notes


def _run_solve(args: argparse.Namespace, map_path: str, scen_path: str) -> Tuple[SolveResult, Any, Any, Any]:
    planner, policy = _check_policy(args)
    notes = _notes(args, policy)  # printed once the run has started without an error
    grid, starts, goals = _lmstar.load_instance(map_path, scen_path, args.agents,
                                                check_map=args.check_map)
    result = solve(grid, starts, goals, planner=planner, inflation=args.eps, time_limit=args.time_limit,
                   node_limit=args.node_limit, expansion_limit=args.expansion_limit,
                   memory_limit=args.memory_limit, policy=policy, model=args.model, anytime=args.anytime,
                   seed=args.seed, options=PolicyOptions(**cli_options(args)))
    for note in notes:
        print(f"lmstar: note: {note}", file=sys.stderr)
    return result, grid, starts, goals


_PLANNER_NAMES = {"mstar": "M*", "rmstar": "rM*", "odmstar": "ODM*", "odrmstar": "ODrM*", "lacam": "LaCAM*"}


def _planner_label(result: SolveResult) -> str:
    name = _PLANNER_NAMES.get(result.planner, result.planner)
    if result.policy == "model":
        return "LM*" if result.planner == "mstar" else f"LM* ({name})"
    if result.policy in ("avoid", "paths"):
        return f"{name} + {result.policy}"
    return name


def _model_name(model: Optional[str]) -> str:
    """The file of ``--model`` as the output names it: a shipped model by its file name, another
    file by the path given."""
    from ..learned.policy import default_model_path, model_file

    path = model_file(model)
    return path.name if path.parent == default_model_path().parent else str(path)


def _print_table(result: SolveResult, map_path: str, scen_path: str, n: int, model: Optional[str] = None) -> None:
    def fmt(v: Optional[int]) -> str:
        return "-" if v is None else str(v)

    rows = [
        ("map", os.path.basename(map_path)),
        ("scenario", f"{os.path.basename(scen_path)} (first {n} agent{'s' if n != 1 else ''})"),
        ("planner", f"{_planner_label(result)} ({_mode(result)})"),
        ("status", result.status),
        ("sum of costs", fmt(result.soc)),
        ("sum of loss", fmt(result.sum_of_loss)),
        ("makespan", fmt(result.makespan)),
        ("soc lower bound", str(result.soc_lb)),
        ("proven bound", _bound(result.proven_bound)),
        ("runtime", _seconds(result.runtime_s)),
        ("expanded", str(result.expanded)),
        ("generated", str(result.generated)),
        ("max collision set", str(result.max_collision_set)),
        ("conflicts", str(result.conflicts)),
        ("memory", format_bytes(result.memory_bytes)),
    ]
    lacam = result.planner == LACAM
    if lacam:  # no collision sets: expanded / generated count configurations
        rows = [(k, v) for k, v in rows if k not in ("max collision set", "conflicts")]
    if result.policy == "model":
        rows.append(("model", _model_name(model)))
        rows.append(("policy", f"{result.policy_mode}, gate radius {result.gate_radius or 'none'}, "
                               f"others {result.base_policy}"))
        rows.append(("model time", f"{_seconds(result.model_time_s)} ({result.predictions} predictions)"))
        rows.append(("policy queries", f"{result.policy_queries} "
                                       f"({_share_without_inference(result)} without inference)"))
        rows.append(("policy overrides", f"{result.policy_overrides} (answers the search replaced: a move into a wall, "
                                         "or off every shortest path in tie-break mode)"))
    if result.race_winner is not None:
        side = "policy search" if result.race_winner == "policy" else "plain planner"
        rows.append(("race won by", f"{result.race_winner} (the {side} returned the solution; the work counts are "
                                    "both searches')"))
    for i, (t, cost, bound) in enumerate(result.improvements):
        rows.append(("improvements" if i == 0 else "", f"{_seconds(t)}: sum of loss {cost}, bound {bound:.4g}"))
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"  {key:<{width}}  {value}")
    if lacam:
        print("  (expanded: configurations LaCAM* asked PIBT to extend, revisits included; generated: distinct "
              "configurations)")
    elif result.expanded > result.generated:
        print("  (expanded > generated: nodes are expanded again when their collision set grows and in later "
              "sub-planner queries; generated counts each node once)")
    if result.status in ("timeout", "node_limit", "expansion_limit"):
        hint = "--planner lacam for hundreds of agents" if lacam else "a larger inflation such as -e 1.1, fewer agents"
        print(f"  (not solved within the limit: try {hint}, or a larger -t)" if not lacam else
              "  (not solved within the limit: try a larger -t or --node-limit)")
    elif result.status == "memory_limit":
        print("  (the search graph reached --memory-limit: try a larger inflation such as -e 1.1, fewer agents, "
              "or a larger --memory-limit)")


def _mode(result: SolveResult) -> str:
    """How the planner ran, for the table: its inflation, anytime, LaCAM*'s seed."""
    if result.planner == LACAM:
        return ("anytime, " if result.anytime else "first solution, ") + f"seed {result.seed}"
    return f"{'anytime, best at ' if result.anytime else ''}eps {result.inflation:g}"


def _bound(bound: Optional[float]) -> str:
    """A proven suboptimality bound as a sentence fragment."""
    if bound is None:
        return "-"
    if bound <= 1.0:
        return "1 (proven optimal)"
    return f"{bound:.4g} (sum of loss <= {bound:.4g} x optimum)" if bound != float("inf") else "none proven"


def _seconds(t: float) -> str:
    """A duration as people read it: milliseconds below one second, seconds above."""
    return f"{t * 1000:.3g} ms" if t < 1.0 else f"{t:.3f} s"


def _model_share(result: SolveResult) -> str:
    """The model's time as a share of the search's runtime (the demo's "model share")."""
    return f"{100.0 * result.model_time_s / result.runtime_s:.1f} %" if result.runtime_s > 0 else "-"


def _share_without_inference(result: SolveResult) -> str:
    """The share of the policy's queries answered without running the model (gate or cache)."""
    if not result.policy_queries:
        return "-"
    return f"{100.0 * (1.0 - result.predictions / result.policy_queries):.1f} %"


def _cmd_solve(args: argparse.Namespace) -> int:
    args.scen = input_file(args.scen, "scenario")
    args.map = input_file(args.map, "map") if args.map is not None else _scenario_map(args.scen)
    result, grid, starts, goals = _run_solve(args, args.map, args.scen)
    if args.output is not None:
        write_result(args.output, os.path.basename(args.map), grid, starts, goals, result)
    drawn: List[str] = []
    animate = args.svg is not None or args.gif is not None
    if animate and result.solved:
        from ..viz import write_gif, write_svg

        layer: Dict[str, Any] = dict(title=os.path.basename(args.map), coupled=result.coupled,
                                     conflicts=result.conflict_cells)
        if args.svg is not None:
            write_svg(args.svg, grid, starts, goals, result.paths, **layer)
            drawn.append(args.svg)
        if args.gif is not None:
            write_gif(args.gif, grid, goals, result.paths, **layer)
            drawn.append(args.gif)
    if args.json:
        d: Dict[str, Any] = {"map_file": os.path.basename(args.map), "scen_file": os.path.basename(args.scen),
                             "agents": args.agents}
        d.update(result.to_dict())
        if result.policy == "model":
            d["model"] = _model_name(args.model)
        print(json.dumps(d))
    else:
        _print_table(result, args.map, args.scen, args.agents, args.model)
        for path in ([args.output] if args.output is not None else []) + drawn:
            print(f"  wrote {path}")
    if animate and not result.solved:
        print(f"lmstar: no solution ({result.status}), so nothing to animate", file=sys.stderr)
    return 0


def _scenario_map(scen_path: str) -> str:
    """The map a scenario names (its first entry's map column), resolved by
    :func:`lmstar.shipped.find_map`: relative to the scenario's folder, then the shipped map of
    that name."""
    entries = _lmstar.read_scen(scen_path)
    column = str(entries[0]["map"]) if entries else ""
    found = find_map(column, scen_path) if column else None
    if found is None:
        raise UsageError(f"{scen_path} names the map {column!r}, which is not next to it nor a shipped map; "
                         "pass the map with -m")
    return str(found)


def _cmd_demo(args: argparse.Namespace) -> int:
    map_path, scen_path = str(data_path(_DEMO_MAP)), str(data_path(_DEMO_SCEN))
    grid, starts, goals = _lmstar.load_instance(map_path, scen_path, args.agents)
    print(f"lmstar demo: the first {args.agents} agents of {_DEMO_SCEN} on the MovingAI map "
          f"{_DEMO_MAP[:-4]} (32x32, 20% blocked), eps {args.eps:g}, limit {args.time_limit:g} s, "
          f"model {_model_name(args.model)}")
    lm_name = _PLANNER_NAMES[args.lm_planner]
    runs = [("ODrM*", dict(planner="odrmstar", policy="optimal")),
            ("ODrM* + avoid", dict(planner="odrmstar", policy="avoid")),
            ("LM*" if args.lm_planner == "mstar" else f"LM* ({lm_name})",
             dict(planner=args.lm_planner, policy="model", model=args.model))]
    t0 = [0.0] * len(runs)
    results = []
    for i, (_, kw) in enumerate(runs):
        start = time.perf_counter()
        results.append(solve(grid, starts, goals, inflation=args.eps, time_limit=args.time_limit,
                             node_limit=args.node_limit, expansion_limit=args.expansion_limit,
                             memory_limit=args.memory_limit, **kw))
        t0[i] = time.perf_counter() - start

    def fmt(v: Any) -> str:
        return "-" if v is None else str(v)

    rows = [("status", [r.status for r in results]),
            ("sum of costs", [fmt(r.soc) for r in results]),
            ("sum of loss", [fmt(r.sum_of_loss) for r in results]),
            ("makespan", [fmt(r.makespan) for r in results]),
            ("soc lower bound", [str(r.soc_lb) for r in results]),
            ("runtime (s)", [f"{r.runtime_s:.3f}" for r in results]),
            ("wall time (s)", [f"{t:.3f}" for t in t0]),
            ("model time (s)", [f"{r.model_time_s:.4f}" if r.policy == "model" else "-" for r in results]),
            ("model share", [_model_share(r) if r.policy == "model" else "-" for r in results]),
            ("policy queries", [str(r.policy_queries) if r.policy == "model" else "-" for r in results]),
            ("without inference", [_share_without_inference(r) if r.policy == "model" else "-" for r in results]),
            ("race won by", [r.race_winner or "-" for r in results]),
            ("expanded", [str(r.expanded) for r in results]),
            ("generated", [str(r.generated) for r in results]),
            ("max collision set", [str(r.max_collision_set) for r in results]),
            ("conflicts", [str(r.conflicts) for r in results])]
    width = max(len(k) for k, _ in rows)
    cols = [max(len(name), *(len(v[i]) for _, v in rows)) for i, (name, _) in enumerate(runs)]
    print(f"  {'':<{width}}  " + "  ".join(f"{name:>{w}}" for (name, _), w in zip(runs, cols)))
    for key, values in rows:
        print(f"  {key:<{width}}  " + "  ".join(f"{v:>{w}}" for v, w in zip(values, cols)))
    for (name, _), r in zip(runs, results):
        if r.solved and not _lmstar.validate(grid, starts, goals, r.paths)["valid"]:
            raise UsageError(f"internal error: the {name} solution failed validation (please report this)")
    print("  all solutions checked by the independent validator" if all(r.solved for r in results)
          else "  (an unsolved run: try a larger -e, fewer agents (-N) or a larger -t)")
    return 0
