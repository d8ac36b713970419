"""The evaluation harness: sweeps of test sets x planners x eps x N (``lmstar eval``).

- :mod:`.config` parses ``configs/eval/*.toml``;
- :mod:`.instances` resolves test sets into instances and chains;
- :mod:`.runner` runs them, one worker process per instance, resumably;
- :mod:`.worker` is what runs inside a worker;
- :mod:`.results` reads and appends the ``results.jsonl`` rows.

The report (``lmstar report``) lives in :mod:`lmstar.eval.report`.
"""

from .config import EvalConfig, PlannerSpec, TestSetSpec, load_config, parse_config
from .instances import Instance, instance_key, sweep_instances
from .results import read_rows
from .rows import KEY_FIELDS, MEASURES, RULES, STATUSES, EvalRow
from .runner import SweepSummary, check_planners, run_sweep

__all__ = [
    "EvalRow",
    "KEY_FIELDS",
    "MEASURES",
    "RULES",
    "STATUSES",
    "EvalConfig",
    "Instance",
    "PlannerSpec",
    "SweepSummary",
    "TestSetSpec",
    "check_planners",
    "instance_key",
    "load_config",
    "parse_config",
    "read_rows",
    "run_sweep",
    "sweep_instances",
]
