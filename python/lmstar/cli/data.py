"""``lmstar data``: ``generate`` (the expert data set), ``stats`` and ``testsets``."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Dict, List, Tuple

from .._lmstar import InvalidInputError

__all__ = ["register", "load_generate_config"]

_EXTRA_KEYS = {"out": str, "workers": int, "ray": str}


def _agents_range(text: str) -> Tuple[int, int]:
    try:
        lo, _, hi = text.partition(":")
        pair = (int(lo), int(hi or lo))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI (e.g. 2:50), got {text!r}") from None
    if not 1 <= pair[0] <= pair[1]:
        raise argparse.ArgumentTypeError(f"expected 1 <= LO <= HI, got {text!r}")
    return pair


def _map_size(text: str) -> Tuple[int, int]:
    """``HxW`` (or ``N`` for N x N) as ``(height, width)``."""
    h, sep, w = text.lower().partition("x")
    try:
        size = (int(h), int(w if sep else h))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HxW (e.g. 64x64) or N, got {text!r}") from None
    if not all(1 <= v <= 4096 for v in size):
        raise argparse.ArgumentTypeError(f"map sides must be 1..4096, got {text!r}")
    return size


def _memory_or_zero(text: str) -> int:
    """A --memory-limit SIZE in bytes, 0 for none."""
    from .common import memory_size

    value = memory_size(text)
    return 0 if value is None else value


def load_generate_config(path: Path) -> Tuple[Any, Dict[str, Any]]:
    """``(GenerateConfig, extras)`` from a TOML file: keys of ``GenerateConfig`` plus ``out``,
    ``workers`` and ``ray``, at the top level or under ``[generate]``; ``agents = "LO:HI"``
    sets ``agents_min`` and ``agents_max``."""
    from .._config import check_value, config_error, read_table, read_toml
    from ..dataset.generate import GenerateConfig

    data = read_toml(path)
    table = data.get("generate", data)
    if not isinstance(table, dict):
        raise InvalidInputError(f"{path}: [generate] must be a table")
    values = read_table(GenerateConfig, table, str(path), skip=("agents", "maps_from", *_EXTRA_KEYS))
    extras = {k: check_value(table[k], t, k, str(path)) for k, t in _EXTRA_KEYS.items() if k in table}
    if "agents" in table:
        value = check_value(table["agents"], str, "agents", str(path))
        try:
            values["agents_min"], values["agents_max"] = _agents_range(value)
        except argparse.ArgumentTypeError as e:
            raise config_error(str(path), "agents", str(e)) from None
    if "maps_from" in table:
        from ..dataset.generate import resolve_map_files

        listed = check_value(table["maps_from"], List[str], "maps_from", str(path))
        values["maps_from"] = resolve_map_files([str(Path(path).parent / v) for v in listed])
    cfg = GenerateConfig(**values)
    try:
        cfg.validate()
    except InvalidInputError as e:
        raise InvalidInputError(f"{path}: {e}") from None
    return cfg, extras


def _cmd_generate(args: argparse.Namespace) -> int:
    from ..dataset.generate import GenerateConfig, generate

    cfg, extras = load_generate_config(Path(args.config)) if args.config else (GenerateConfig(), {})
    overrides: Dict[str, Any] = {}
    for key in ("maps", "seed", "time_limit", "node_limit", "expansion_limit", "memory_limit", "planner", "inflation",
                "expert_policy", "maps_per_shard", "map_kind"):
        value = getattr(args, key)
        if value is not None:
            overrides[key] = value
    if args.agents is not None:
        overrides["agents_min"], overrides["agents_max"] = args.agents
    if args.map_size is not None:
        overrides["map_height"], overrides["map_width"] = args.map_size
    if args.no_time_limit:
        overrides["time_limit"] = None
    if args.maps_from:
        from ..dataset.generate import resolve_map_files

        overrides["maps_from"] = resolve_map_files(args.maps_from)
    cfg = replace(cfg, **overrides)
    out = args.out or extras.get("out")
    if not out:
        raise InvalidInputError("give the output folder with --out DIR (or 'out' in the config)")
    if not args.quiet and cfg.time_limit is not None:
        import os

        runs = cfg.maps * (cfg.agents_max - cfg.agents_min + 1)
        procs = args.workers or extras.get("workers") or os.cpu_count() or 1
        worst_h = runs * cfg.time_limit / 3600.0 / (1 if args.ray or extras.get("ray") else procs)
        print(f"lmstar data generate: {cfg.maps} maps x N = {cfg.agents_min}..{cfg.agents_max}: up to {runs} "
              f"instances of at most {cfg.time_limit:g} s each (worst case "
              + (f"{worst_h:.1f} h" if worst_h >= 1 else f"{worst_h * 60:.1f} min")
              + ("" if args.ray or extras.get("ray") else f" on {procs} processes")
              + "; most end far sooner, a failure at N skips the larger N of its map); -t sets the limit",
              file=sys.stderr)
    manifest = generate(cfg, Path(out), workers=args.workers or extras.get("workers"),
                        ray_address=args.ray or extras.get("ray"), progress=not args.quiet)
    t = manifest["totals"]
    print(f"{out}: {manifest['shards_done']}/{manifest['shards_total']} shards; {t['generated']} instances "
          f"generated, {t['solved']} solved, {t['unsolved']} unsolved, {t['skipped']} skipped")
    return 0


def _cmd_stats(args: argparse.Namespace) -> int:
    from ..dataset.stats import dataset_stats, format_stats, plot_solved_by_n

    s = dataset_stats(Path(args.dir), seed=args.seed)
    if args.plot:
        plot_solved_by_n(s, Path(args.plot))
    if args.json:
        json.dump(s, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(format_stats(s))
        if args.plot:
            print(f"figure          {args.plot}")
    return 0


def _cmd_testsets(args: argparse.Namespace) -> int:
    from ..dataset.testsets import write_testsets

    which = tuple(args.sets.split(","))
    s = write_testsets(Path(args.out), seed=args.seed, maps=args.maps, agents=args.agents, which=which,
                       progress=not args.quiet)
    for kind in which:
        sizes = s[kind].values()
        print(f"{args.out}/{kind}: {len(sizes)} maps, {min(sizes)}..{max(sizes)} agents per scenario")
    return 0


def register(sub: Any) -> None:
    """Adds ``lmstar data ...`` to the command line."""
    from .common import Parser, inflation, positive_float, positive_int, seed

    data = sub.add_parser("data", help="expert data: generate, stats, testsets",
                          description="The expert data set (docs/data.md) and the test sets "
                                      "(docs/architecture.md, 'Evaluation').")
    dsub = data.add_subparsers(dest="data_command", metavar="COMMAND", required=True, parser_class=Parser)

    p = dsub.add_parser("generate", help="generate and solve training instances (resumable)",
                        description="Generate training maps (random 32x32 by default; rooms or mazes of any size with "
                                    "--map-kind / --map-size; or your own, --maps-from) and instances and solve "
                                    "them with the expert (ODrM*, eps 1.1). Writes Parquet shards and manifest.json "
                                    "to DIR; rerunning in DIR resumes where it stopped.")
    p.add_argument("--config", default=None, metavar="FILE.toml", help="settings (flags override them)")
    p.add_argument("--out", default=None, metavar="DIR", help="data-set folder")
    p.add_argument("--maps", type=positive_int, default=None, metavar="M", help="number of maps (default: 10)")
    p.add_argument("--agents", type=_agents_range, default=None, metavar="LO:HI",
                   help="agents per instance, one instance per N (default: 2:50)")
    p.add_argument("--seed", type=seed, default=None, metavar="S", help="data-set seed (default: 0)")
    p.add_argument("-t", "--time-limit", dest="time_limit", type=positive_float, default=None, metavar="SECONDS",
                   help="expert time limit per instance (default: 300)")
    p.add_argument("--no-time-limit", action="store_true",
                   help="no time limit (needs --node-limit or --expansion-limit)")
    p.add_argument("--node-limit", type=positive_int, default=None, metavar="N",
                   help="expert node limit per instance; with no time limit the data set is reproducible bit for bit")
    p.add_argument("--expansion-limit", type=positive_int, default=None, metavar="N",
                   help="expert expansion limit per instance (re-expansions included; reproducible like "
                        "--node-limit)")
    p.add_argument("--memory-limit", type=_memory_or_zero, default=None, metavar="SIZE",
                   help="expert memory limit per search: bytes or K/M/G/T (base 1024), e.g. 8G, or none "
                        "(default: lmstar.solve's, half the physical memory)")
    p.add_argument("--planner", default=None, choices=("mstar", "rmstar", "odmstar", "odrmstar"),
                   help="expert planner (default: odrmstar)")
    p.add_argument("-e", "--eps", dest="inflation", type=inflation, default=None, metavar="EPS",
                   help="expert inflation (default: 1.1)")
    p.add_argument("--expert-policy", default=None, choices=("optimal", "avoid"),
                   help="the expert's policy for its uncoupled agents: optimal (phi_i, the paper's expert) or "
                        "avoid (collision-aware, the same costs and bound) (default: optimal)")
    p.add_argument("--maps-per-shard", type=positive_int, default=None, metavar="K",
                   help="maps per Parquet shard (default: 10)")
    p.add_argument("--map-kind", default=None, choices=("random", "room", "maze"),
                   help="generated maps: random (each cell blocked with p drawn from 0..0.5, the paper's), room "
                        "(square rooms of 3-7 cells, one-cell doors) or maze (corridors 1-4 cells wide) "
                        "(default: random)")
    p.add_argument("--map-size", type=_map_size, default=None, metavar="HxW",
                   help="size of the generated maps, e.g. 64x64 or 64 (default: 32x32)")
    p.add_argument("--maps-from", nargs="+", default=None, metavar="DIR_OR_FILE",
                   help="use these MovingAI .map files (or every .map under these folders; any size) "
                        "instead of generated maps: map m is file m mod count; --maps sets how many")
    p.add_argument("--workers", type=positive_int, default=None, metavar="K",
                   help="local processes (default: all cores)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run on a Ray cluster (ADDRESS as for ray.init, or 'local' for a local Ray)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_generate)

    p = dsub.add_parser("stats", help="summarise a data set",
                        description="Instances, solve rates, samples, the action histogram and the N / p "
                                    "distributions of a data set.")
    p.add_argument("dir", metavar="DIR", help="data-set folder")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", default=None, metavar="FIG.png", help="write the solved-instances-against-N figure")
    p.add_argument("--seed", type=seed, default=0, metavar="S", help="sampling seed (default: 0)")
    p.set_defaults(run=_cmd_stats)

    p = dsub.add_parser("testsets", help="write the seen and unseen test sets",
                        description="Write the seen (training maps, new instances) and unseen (new 20 %% maps) "
                                    "test sets as .map/.scen folders DIR/seen and DIR/unseen.")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--seed", type=seed, default=0, metavar="S", help="the training data set's seed (default: 0)")
    p.add_argument("--maps", type=positive_int, default=100, metavar="M", help="maps per test set (default: 100)")
    p.add_argument("--agents", type=positive_int, default=60, metavar="N", help="scenario entries (default: 60)")
    p.add_argument("--sets", default="seen,unseen", metavar="LIST", help="which sets (default: seen,unseen)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_testsets)
