"""``lmstar.PolicyOptions``: one table, from which the checks, the CLI flags, the eval config
keys, the row fields and docs/usage.md's option reference all come."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import pytest

import lmstar
from lmstar import options as opts
from lmstar.options import (MSTAR, PolicyOptions, add_cli_arguments, check_applies, cli_options, config_keys,
                            docs_section, option, option_specs, render_docs, row_fields)

USAGE = Path(__file__).resolve().parents[1] / "docs" / "usage.md"


@dataclass(frozen=True)
class Extended(PolicyOptions):
    """The table with one more option, as a new field would add it."""

    detour_bonus: Optional[float] = option(
        None, minimum=0.0, policies=("avoid",), planners=MSTAR, base="avoid", label="bonus", metavar="X",
        default_text="0", help="A rule that does not exist: its flag, key, field and entry come from here alone.")


def test_a_new_field_gives_its_flag_config_key_row_field_and_docs_entry():
    specs = option_specs(Extended)
    assert [s.name for s in specs] == [f.name for f in dataclasses.fields(PolicyOptions)] + ["detour_bonus"]
    # The flag of `lmstar solve`, parsed and checked by the spec.
    p = argparse.ArgumentParser()
    add_cli_arguments(p, specs)
    assert "--detour-bonus X" in p.format_help()
    assert cli_options(p.parse_args(["--detour-bonus", "1.5"]), specs) == {"detour_bonus": 1.5}
    assert cli_options(p.parse_args([]), specs) == {}
    with pytest.raises(SystemExit):
        p.parse_args(["--detour-bonus", "-1"])
    # The eval config key, the row field and the docs entry.
    assert config_keys(specs)["detour_bonus"].label == "bonus"
    assert row_fields(specs)[-1] == "detour_bonus"
    section = docs_section(specs)
    assert "| `detour_bonus` | `--detour-bonus` |" in section and "A rule that does not exist" in section
    assert "`detour_bonus`" in render_docs("# Usage\n", specs)
    # The checks: its bounds on creation, which planner and policy it applies to.
    assert Extended(detour_bonus=2).detour_bonus == 2.0
    with pytest.raises(lmstar.InvalidInputError, match="detour_bonus must be a finite number >= 0"):
        Extended(detour_bonus=-1.0)
    assert check_applies({"detour_bonus": 1.0}, planner="mstar", policy="avoid", base="avoid",
                         specs=specs) is None
    name, why = check_applies({"detour_bonus": 1.0}, planner="mstar", policy="paths", base="paths",
                              specs=specs)
    assert name == "detour_bonus" and "'paths'" in why
    name, why = check_applies({"detour_bonus": 1.0}, planner="lacam", policy="avoid", base="avoid",
                              specs=specs)
    assert name == "detour_bonus" and "lacam" in why


def test_the_cli_configs_rows_and_docs_take_their_options_from_the_one_table():
    names = [f.name for f in dataclasses.fields(PolicyOptions)]
    assert [s.name for s in opts.OPTIONS] == names
    from lmstar.cli import build_parser
    from lmstar.eval import RULES
    from lmstar.eval.config import _POLICY_OPTIONS

    assert list(_POLICY_OPTIONS) == names
    assert list(RULES) == names
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    flags = {o for a in sub.choices["solve"]._actions for o in a.option_strings}
    assert {s.flag for s in opts.OPTIONS} <= flags


def test_docs_usage_option_reference_is_current():
    """``python -m lmstar.options --write-docs docs/usage.md`` regenerates it."""
    text = USAGE.read_text(encoding="utf-8")
    assert opts.BEGIN in text and opts.END in text
    assert render_docs(text) == text, "run: python -m lmstar.options --write-docs docs/usage.md"


def test_solve_keeps_few_keywords_and_solve_once_takes_a_search():
    params = inspect.signature(lmstar.solve).parameters
    keywords = [n for n, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY]
    assert len(keywords) <= 12
    # solve's keywords (but on_improvement) are the fields of Search, with the same defaults.
    search = lmstar.planner.Search()
    assert [f.name for f in dataclasses.fields(search)] == [k for k in keywords if k != "on_improvement"]
    for f in dataclasses.fields(search):
        if f.name != "options":
            assert params[f.name].default == getattr(search, f.name), f.name
    assert search.options == PolicyOptions()


def test_options_are_checked_on_creation_and_against_the_run():
    with pytest.raises(lmstar.InvalidInputError, match="gate_radius must be an integer >= 0"):
        PolicyOptions(gate_radius=-1)
    with pytest.raises(lmstar.InvalidInputError, match="policy_mode must be one of"):
        PolicyOptions(policy_mode="loose")
    assert PolicyOptions(race=2).given() == {"race": 2}
    grid = lmstar.random_map(8, 8, 0.0, 1)
    with pytest.raises(lmstar.InvalidInputError, match="policy_mode applies to"):
        lmstar.solve(grid, [(0, 0)], [(7, 7)], policy="avoid", options=PolicyOptions(policy_mode="free"))
    with pytest.raises(lmstar.InvalidInputError, match="options must be an lmstar.PolicyOptions"):
        lmstar.solve(grid, [(0, 0)], [(7, 7)], options={"race": 1})  # type: ignore[arg-type]
    r = lmstar.solve(grid, [(0, 0)], [(7, 7)], policy="avoid", options=PolicyOptions(race=1))
    assert r.solved and r.options is not None and r.options.race == 1
