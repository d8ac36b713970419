"""The machinery of the options table (:mod:`lmstar.options`): the constants the rules name,
:class:`OptionSpec` (one option's row), :func:`option` (a :class:`lmstar.PolicyOptions` field
with its row), :func:`option_specs` (a dataclass's table) and :func:`check_value` (a value
against its row)."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from typing import Any, Dict, Optional, Tuple, Union

import numpy as np

from . import _lmstar
from ._lmstar import InvalidInputError

__all__ = ["DEFAULT_RACE", "EVERY_POLICY", "MAX_AVOID_HORIZON", "MSTAR", "NATIVE_POLICIES",
           "OptionSpec", "POLICY_MODES", "UNSET", "check_value", "default_race", "option", "option_specs"]

#: The planners of the M* family (``lacam`` is LaCAM*).
MSTAR: Tuple[str, ...] = ("mstar", "rmstar", "odmstar", "odrmstar")

#: The native policies: they choose only shortest moves, so M*'s guarantees stay.
NATIVE_POLICIES: Tuple[str, ...] = ("optimal", "avoid", "paths")

#: The policy kinds an option may apply to (``callable``: a Python callable as the policy).
EVERY_POLICY: Tuple[str, ...] = ("optimal", "avoid", "paths", "model", "callable")

#: What an external policy (the model, a callable) may choose: ``tie-break`` re-ranks the
#: shortest moves only (M*'s cost bound stays), ``free`` any legal move (the paper's LM*),
#: ``bounded`` any legal move while the cost bound leaves room (the bound stays; at eps 1 it
#: leaves none, and the external policy is not asked; docs/architecture.md, "Individual
#: policies").
POLICY_MODES: Tuple[str, ...] = ("tie-break", "free", "bounded")

#: The largest look-ahead ``avoid_horizon`` accepts (the core's).
MAX_AVOID_HORIZON: int = _lmstar.MAX_AVOID_HORIZON

#: LM*'s search races the plain planner by default, this many policy expansions to one plain
#: one (``race``; ``0`` turns it off): it caps the heavy tail of the model's tie choices at about
#: twice the plain planner's work (docs/results.md, "The race"). Also
#: :data:`lmstar.learned.policy.DEFAULT_RACE`.
DEFAULT_RACE = 1


def default_race(policy: object) -> int:
    """The race ``policy`` runs with where ``race`` is not given: :data:`DEFAULT_RACE` for
    ``"model"``, ``0`` (no race) for every other policy."""
    return DEFAULT_RACE if policy == "model" else 0


UNSET: Any = object()


@dataclass(frozen=True)
class OptionSpec:
    """One option of :class:`PolicyOptions`: the table row everything else derives from."""

    name: str
    #: ``int``, ``float``, ``str`` or ``bool`` (``None`` is always allowed where the default is
    #: ``None``).
    type: Any
    default: Any
    #: What the default means (``None`` often stands for the policy's own default).
    default_text: str
    help: str
    policies: Tuple[str, ...] = EVERY_POLICY
    planners: Tuple[str, ...] = MSTAR + ("lacam",)
    choices: Tuple[Any, ...] = ()
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    #: Whether ``inf`` is allowed (floats).
    allow_inf: bool = False
    #: The base policy it needs (``avoid``'s rules): the one the uncoupled agents take.
    base: Optional[str] = None
    #: It needs a race (``race >= 1``, given or the policy's default).
    needs_race: bool = False
    #: A value that means "off" and is accepted wherever the option is not otherwise allowed.
    neutral: Any = UNSET
    #: Its word in an eval row's label (``[word=value]``).
    label: str = ""
    metavar: str = ""

    @property
    def flag(self) -> str:
        """The ``lmstar solve`` flag."""
        return "--" + self.name.replace("_", "-")

    def kind_text(self) -> str:
        """The value's kind and bounds in words (``an integer 1..32``, ``one of paths, phi``)."""
        if self.choices:
            return "one of " + ", ".join(map(str, self.choices))
        item = self.type
        noun = {int: "an integer", float: "a finite number", bool: "True or False", str: "a string"}[item]
        if item is float and self.allow_inf:
            noun = "a number"
        if self.minimum is not None and self.maximum is not None:
            noun += f" {self.minimum:g}..{self.maximum:g}"
        elif self.minimum is not None:
            noun += f" >= {self.minimum:g}"
        if item is float and self.allow_inf:
            noun += " (inf included)"
        return noun

    def applies_text(self) -> str:
        """Which planners and policies it applies to, in words."""
        policies = "every policy" if self.policies == EVERY_POLICY else "policy " + " or ".join(
            "a callable" if p == "callable" else repr(p) for p in self.policies)
        planners = "every planner" if self.planners == MSTAR + ("lacam",) else (
            "the M* family" if self.planners == MSTAR else ", ".join(self.planners))
        extra = ""
        if self.base is not None:
            extra += f", where the base policy is {self.base!r}"
        if self.needs_race:
            extra += ", with a race"
        return f"{planners}; {policies}{extra}"


def option(default: Any, *, help: str, default_text: str = "", **spec: Any) -> Any:
    """A :class:`PolicyOptions` field: its default and the rest of its :class:`OptionSpec`."""
    return field(default=default, metadata={"lmstar": dict(help=help, default_text=default_text, **spec)})


_TABLES: Dict[type, Tuple[OptionSpec, ...]] = {}


def option_specs(cls: type) -> Tuple[OptionSpec, ...]:
    """The table of a :class:`PolicyOptions`-like dataclass: one :class:`OptionSpec` per field."""
    if cls not in _TABLES:
        _TABLES[cls] = _specs(cls)
    return _TABLES[cls]


def _specs(cls: type) -> Tuple[OptionSpec, ...]:
    hints = typing.get_type_hints(cls)
    specs = []
    for f in dataclasses.fields(cls):
        meta = dict(f.metadata["lmstar"])
        hint = hints[f.name]
        if typing.get_origin(hint) is Union:  # Optional[T]
            hint = next(a for a in typing.get_args(hint) if a is not type(None))
        meta["default_text"] = meta["default_text"] or repr(f.default)
        specs.append(OptionSpec(name=f.name, type=hint, default=f.default, **meta))
    return tuple(specs)


def check_value(spec: OptionSpec, value: Any) -> Any:
    """``value`` checked against ``spec``'s type and bounds, normalised (numpy scalars to Python,
    ints to floats where a float is asked); ``None`` passes where the
    default is ``None``. Raises :class:`lmstar.InvalidInputError` ``"<name> must be ..."``."""
    if value is None and spec.default is None:
        return None
    checked = _scalar(spec, value)
    if checked is UNSET:
        raise InvalidInputError(f"{spec.name} must be {spec.kind_text()}, got {value!r}")
    return checked


def _scalar(spec: OptionSpec, value: Any) -> Any:
    """``value`` as the spec's scalar type within bounds, or ``UNSET``."""
    item = spec.type
    if item is bool:
        return bool(value) if isinstance(value, (bool, np.bool_)) else UNSET
    if item is str:
        return value if isinstance(value, str) and (not spec.choices or value in spec.choices) else UNSET
    if isinstance(value, (bool, np.bool_)):
        return UNSET
    if item is int:
        if not isinstance(value, (int, np.integer)):
            return UNSET
        value = int(value)
    elif item is float:
        if not isinstance(value, (int, float, np.integer, np.floating)):
            return UNSET
        value = float(value)
        if math.isnan(value) or (math.isinf(value) and not (spec.allow_inf and value > 0)):
            return UNSET
    if spec.minimum is not None and value < spec.minimum:
        return UNSET
    if spec.maximum is not None and value > spec.maximum:
        return UNSET
    return value
