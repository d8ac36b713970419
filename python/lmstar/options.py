"""``lmstar.PolicyOptions``: every policy and search rule of :func:`lmstar.solve`, in one table.

Each field of :class:`PolicyOptions` carries its spec (:class:`OptionSpec`: type, default,
bounds or choices, the policies and planners it applies to, a help paragraph). Everything else
is derived from that one table:

- the checks: :func:`check_value` (type and bounds) and :func:`check_applies` (which option
  needs which planner, policy, base policy or race), used by :func:`lmstar.solve`, the
  command line and eval configs alike;
- the flags of ``lmstar solve`` (:func:`add_cli_arguments`, :func:`cli_options`);
- the planner-row keys of eval configs and the words of their labels (:func:`config_keys`);
- the row fields an eval writes (:func:`row_fields`);
- the option reference of docs/usage.md (:func:`docs_section`, written by
  ``python -m lmstar.options --write-docs docs/usage.md``).

Adding a field to :class:`PolicyOptions` (with :func:`option`) adds all of these. The
machinery of the table (:class:`OptionSpec`, :func:`option`, :func:`check_value`) is
:mod:`lmstar._option_table`'s.
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Tuple, Union

from ._lmstar import InvalidInputError
from ._option_table import (DEFAULT_RACE, EVERY_POLICY, MAX_AVOID_HORIZON, MSTAR, NATIVE_POLICIES,
                            POLICY_MODES, UNSET, OptionSpec, check_value, default_race, option, option_specs)

__all__ = ["DEFAULT_RACE", "EVERY_POLICY", "MAX_AVOID_HORIZON", "MSTAR", "NATIVE_POLICIES", "OPTIONS",
           "OptionSpec", "POLICY_MODES", "PolicyOptions", "add_cli_arguments", "check_applies", "check_value",
           "cli_options", "config_keys", "default_race", "docs_section", "option", "option_specs", "render_docs",
           "row_fields", "write_docs"]


@dataclass(frozen=True)
class PolicyOptions:
    """The policy and search rules of :func:`lmstar.solve` (``options=``), checked on creation.

    Every field's default leaves the rule to the policy (the defaults each field names);
    docs/usage.md, "Policy options", lists them with the planners and policies they apply to.
    ``lmstar.solve`` rejects an option given for a planner or policy it does not apply to.
    """

    policy_mode: Optional[str] = option(
        None, choices=POLICY_MODES, policies=("model", "callable"), planners=MSTAR + ("lacam",), label="policy",
        default_text="bounded for the model in the M* family, tie-break for the model in lacam, free for a "
                     "callable",
        help="What the external policy (the model or a callable) may choose: tie-break re-ranks the shortest "
             "moves only (the eps bound stays); free takes any legal move (the paper's LM*; where two agents' "
             "best-scored moves meet, the later one takes its next-best move that meets none); bounded takes "
             "any legal move while the eps bound leaves room (the bound stays; at eps 1 it leaves none, and "
             "the search runs its base policy). In lacam the policy orders PIBT's candidates: free by its "
             "scores (the distance breaks their ties), tie-break by the distance (its scores break the ties); "
             "bounded has no bound to keep there and is refused.")
    gate_radius: Optional[int] = option(
        None, minimum=0, policies=("model", "callable"), planners=MSTAR + ("lacam",), label="gate", metavar="R",
        default_text="2 for the model, 0 (no gate) for a callable",
        help="Ask the external policy only about agents with another agent within this many steps; 0 asks "
             "about every agent.")
    phi_prior: Optional[float] = option(
        None, minimum=0.0, policies=("model",), planners=MSTAR + ("lacam",), label="phi", metavar="P",
        default_text="2 for a model run in Python, 0 for the native evaluator",
        help="The log-probability bonus the learned model's scores give the optimal policy's action "
             "(0: the model's top action, as in the paper's LM*).")
    base_policy: Optional[str] = option(
        None, choices=NATIVE_POLICIES, policies=("model", "callable"), planners=MSTAR + ("lacam",),
        label="others", default_text="avoid for the model in the M* family, optimal otherwise",
        help="The native policy whose move the agents the external policy is not asked about take; it also "
             "serves the completeness fallback (in lacam: the order of stuck agents; optimal or paths there).")
    fallback_slack: Optional[float] = option(
        None, minimum=0.0, allow_inf=True, policies=("model", "callable"), planners=MSTAR, label="slack",
        metavar="S", default_text="for the model 20 in bounded mode, inf in free and tie-break mode; 1 for a "
                                  "callable (its own fallback_slack attribute overrides it)",
        help="Where the external policy leaves every shortest path (free and bounded mode), the node is also "
             "expanded with the base policy once its f + S is the best open f (inf: only when the open list "
             "is empty; bounded mode caps the key at eps * (g + h)). The search stays complete either way; "
             "a policy that leads nowhere stalls it with an infinite slack.")
    avoid_horizon: Optional[int] = option(
        None, minimum=1, maximum=MAX_AVOID_HORIZON, policies=("avoid", "model", "callable"),
        planners=MSTAR + ("lacam",), base="avoid", label="horizon", metavar="STEPS", default_text="5",
        help="How many steps avoid looks ahead (1: the next step only). Every value keeps M*'s guarantees.")
    race: Optional[int] = option(
        None, minimum=0, neutral=0, policies=("avoid", "paths", "model", "callable"), planners=MSTAR,
        label="race", metavar="K", default_text="1 for the model, no race otherwise",
        help="Race the plain planner against the policy search, K expansions of the policy search to one of "
             "the plain one, taking turns (deterministic, one core), and return the first solution "
             "(race_winner says which). The run expands at most K + 1 times what the plain planner alone "
             "needs; the node, expansion and memory limits are split K : 1. 0: no race.")
    race_parallel: bool = option(
        False, policies=("avoid", "paths", "model", "callable"), planners=MSTAR, needs_race=True,
        label="parallel",
        help="Run a race's two searches at once on two cores instead of by turns on one: the same winner, "
             "solution and work counts, in the wall time of the slower side.")
    learn_heuristic: bool = option(
        True, planners=MSTAR, label="learn",
        help="At inflation 1, the recursive variants' sub-planners raise the heuristic of the nodes a "
             "sub-query expanded to what that query proved (still admissible); it changes the expanded and "
             "generated counts, never the cost. False turns it off.")
    def __post_init__(self) -> None:
        for spec in option_specs(type(self)):
            object.__setattr__(self, spec.name, check_value(spec, getattr(self, spec.name)))

    def given(self) -> Dict[str, Any]:
        """The options set to something other than their default."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) != f.default}


#: The table: one :class:`OptionSpec` per field of :class:`PolicyOptions`.
OPTIONS: Tuple[OptionSpec, ...] = option_specs(PolicyOptions)


def check_applies(given: Mapping[str, Any], *, planner: str, policy: str, base: str,
                  specs: Sequence[OptionSpec] = OPTIONS) -> Optional[Tuple[str, str]]:
    """The first option in ``given`` (name -> value) that does not apply to this run, as
    ``(name, why)`` (``why`` reads after the option's name: ``"applies to ..."``), or ``None``.

    ``policy`` is the policy kind (``optimal``, ``avoid``, ``paths``, ``model`` or
    ``callable``), ``base`` the base policy the uncoupled agents take."""
    race = given.get("race")
    racing = (default_race(policy) if race is None else race) >= 1
    for spec in specs:
        if spec.name not in given or given[spec.name] == spec.default:
            continue
        if spec.neutral is not UNSET and given[spec.name] == spec.neutral:
            continue
        if planner not in spec.planners:
            where = "the M* family (" + ", ".join(MSTAR) + ")" if spec.planners == MSTAR else ", ".join(spec.planners)
            return spec.name, f"applies to {where}, not planner {planner!r}"
        if policy not in spec.policies:
            return spec.name, f"applies to {spec.applies_text().split('; ', 1)[1]}, not {policy!r}"
        if spec.base is not None and base != spec.base:
            return spec.name, (f"applies where the base policy is {spec.base!r} (policy {spec.base!r}, or the model "
                               f"or a callable with base_policy {spec.base!r}), not {policy!r} with base {base!r}")
        if spec.needs_race and not racing:
            return spec.name, "needs a race: race >= 1 (the model races by default; race 0 is none)"
    return None


# ---------------------------------------------------------------------------------------------
# The command line.


def _parser(spec: OptionSpec) -> Callable[[str], Any]:
    """The argparse ``type`` of a valued option: text -> checked value."""
    def parse(text: str) -> Any:
        try:
            return check_value(spec, _word(spec, text))
        except (ValueError, InvalidInputError):
            raise argparse.ArgumentTypeError(f"must be {spec.kind_text()}, got {text}") from None
    parse.__name__ = spec.name
    return parse


def _word(spec: OptionSpec, text: str) -> Any:
    item = spec.type
    return int(text) if item is int else float(text) if item is float else text


def cli_help(spec: OptionSpec) -> str:
    """The ``lmstar solve --help`` text of an option (argparse's ``%`` escaped)."""
    text = f"{spec.help} For {spec.applies_text()}. (default: {spec.default_text})"
    return text.replace("%", "%%")


def add_cli_arguments(p: argparse.ArgumentParser, specs: Sequence[OptionSpec] = OPTIONS) -> None:
    """Adds one flag per option to ``p`` (``dest`` the option's name, default ``None``: not given)."""
    group = p.add_argument_group("policy options", "the rules of lmstar.PolicyOptions (docs/usage.md)")
    for spec in specs:
        if spec.type is bool:
            group.add_argument(spec.flag, dest=spec.name, default=None, action=argparse.BooleanOptionalAction,
                               help=cli_help(spec))
        else:
            group.add_argument(spec.flag, dest=spec.name, default=None, type=_parser(spec),
                               metavar=spec.metavar or ("{" + ",".join(spec.choices) + "}" if spec.choices else None),
                               help=cli_help(spec))


def cli_options(args: argparse.Namespace, specs: Sequence[OptionSpec] = OPTIONS) -> Dict[str, Any]:
    """The options the flags gave (name -> value; the flags left out are absent)."""
    return {s.name: getattr(args, s.name) for s in specs if getattr(args, s.name, None) is not None}


# ---------------------------------------------------------------------------------------------
# Eval configs and rows.


def config_keys(specs: Sequence[OptionSpec] = OPTIONS) -> Dict[str, OptionSpec]:
    """The planner-row keys of an eval config, one per option (key -> spec)."""
    return {s.name: s for s in specs}


def row_fields(specs: Sequence[OptionSpec] = OPTIONS) -> Tuple[str, ...]:
    """The row fields an eval writes for the options (the rules each run ran under)."""
    return tuple(s.name for s in specs)


# ---------------------------------------------------------------------------------------------
# docs/usage.md.

BEGIN = "<!-- options:begin (generated by `python -m lmstar.options --write-docs docs/usage.md`) -->"
END = "<!-- options:end -->"


def docs_section(specs: Sequence[OptionSpec] = OPTIONS) -> str:
    """The option reference of docs/usage.md (Markdown, between :data:`BEGIN` and :data:`END`)."""
    lines = [BEGIN, "",
             "| option | flag of `lmstar solve` | value | default | applies to |",
             "|---|---|---|---|---|"]
    for s in specs:
        lines.append(f"| `{s.name}` | `{s.flag}` | {s.kind_text()} | {s.default_text} | {s.applies_text()} |")
    lines.append("")
    for s in specs:
        lines += [f"**`{s.name}`** (`{s.flag}`, eval key `{s.name}`, label `[{s.label or s.name}=...]`). "
                  f"{s.help}", ""]
    lines.append(END)
    return "\n".join(lines)


def render_docs(text: str, specs: Sequence[OptionSpec] = OPTIONS) -> str:
    """``text`` (docs/usage.md) with the generated section replaced (or appended where missing)."""
    section = docs_section(specs)
    start, end = text.find("<!-- options:begin"), text.find(END)
    if start < 0 or end < 0:
        return text.rstrip("\n") + "\n\n## Policy options\n\n" + section + "\n"
    return text[:start] + section + text[end + len(END):]


def write_docs(path: Union[str, Path]) -> bool:
    """Rewrites the generated section of ``path``; returns whether it changed."""
    p = Path(path)
    old = p.read_text(encoding="utf-8")
    new = render_docs(old)
    if new != old:
        p.write_text(new, encoding="utf-8")
    return new != old


def main(argv: Optional[Sequence[str]] = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m lmstar.options", description=__doc__.splitlines()[0])
    ap.add_argument("--write-docs", metavar="USAGE.md", required=True, help="rewrite the generated section")
    args = ap.parse_args(argv)
    print(f"{args.write_docs}: {'updated' if write_docs(args.write_docs) else 'current'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
