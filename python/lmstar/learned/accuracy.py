"""``lmstar accuracy DATA_DIR``: how often a policy picks the expert's action on held-out maps.

On the samples of an expert data set (the 30 % / 30 % rule of :mod:`lmstar.dataset.samples`; by default
on the held-out maps of the trainer's split by map, ``--split all`` for every map), the top-1
agreement with the expert's next action of

- **model**: the exported model (default: the shipped one), its best *legal* action (a move
  into a blocked cell or off the map is never taken, as in the search). A model over the
  agent-centred ``(B, 8, 11, 11)`` observation runs in the core's runtime
  (:class:`lmstar._lmstar.NativeModel`), a paper-observation model ``(B, 10, 32, 32)`` in ONNX
  Runtime (:class:`lmstar.learned.onnx.OnnxModel`, one thread);
- **model_shortest**: the model's best shortest move (what LM*'s ``tie-break`` mode lets it
  choose, and its default ``bounded`` mode at eps 1);
- with ``base_prior`` > 0 (``--base-prior``), both read the model's log-probabilities plus
  ``base_prior`` on ``avoid``'s action (``avoid`` is LM*'s base policy; the search itself takes
  no such prior: docs/experiments/avoid-expert measured it there);
- **phi**: the individual optimal policy ``phi_i``; **avoid**: the collision-aware ``avoid``
  policy (a shortest move no other agent occupies or heads for);

against the expert's action, or with ``label="lookahead"`` (``--label lookahead``) against the
look-ahead training target of a model trained with ``data.label = "lookahead"`` (a shortest
move clear of the other agents' expert paths for ``horizon`` steps, see
:meth:`lmstar._lmstar.SampleBuilder.lookahead_targets`),

on all samples and on the *interacting* ones (another agent within ``radius`` Manhattan steps,
2 by default: the agents LM* asks its model about), with counts, per obstacle probability ``p``
of the maps, and the standard error of the paired differences model - phi and model - avoid on
the interacting samples. ``expert_shortest`` is how often the expert's move (or the target) was
a shortest move.

The paired standard error: with ``d_b = [model right on b] - [other right on b]`` over the ``n``
interacting samples, ``se = sd(d) / sqrt(n)`` (``sd`` with ``n - 1``); the samples of one
instance are not independent, so read it as a lower bound on the uncertainty.

No torch is imported (the command runs with ONNX models only).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from .. import _lmstar
from .._lmstar import InvalidInputError, LmstarIOError, NativeModel
from ..dataset.samples import DEFAULT_RADIUS, LABELS, ExpertSamples, SolvedInstance, read_solved, split_instances
from .onnx import OnnxModel, log_probabilities

__all__ = ["accuracy", "format_accuracy", "legal_actions", "load_any_model", "POLICIES", "SPLITS"]

#: The policies compared, in report order.
POLICIES = ("model", "model_shortest", "phi", "avoid")
#: ``--split`` values: the held-out maps, the training maps, every map.
SPLITS = ("test", "train", "all")
_CHUNK = 4096
# Window centre of the local observation and the (d_row, d_col) of the five actions.
_CENTRE = 5
_DELTAS = ((0, 0), (-1, 0), (1, 0), (0, -1), (0, 1))

AnyModel = Union[NativeModel, OnnxModel]


def check_base_prior(value: Any) -> float:
    """``value`` as a float if it is a finite number >= 0 (not a bool), else :class:`InvalidInputError`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (np.isfinite(value) and value >= 0):
        raise InvalidInputError(f"base_prior must be a finite number >= 0, got {value!r}")
    return float(value)


def load_any_model(path: "str | Path | None" = None) -> Tuple[AnyModel, str]:
    """``(model, observation)`` for an exported model file (None: the shipped model): a
    :class:`NativeModel` for an agent-centred model (``"local"``), else an :class:`OnnxModel`
    (``"paper"``, or ``"local"`` when only ONNX Runtime can run it)."""
    from .policy import model_file

    path = model_file(path)
    try:
        return NativeModel(str(path)), "local"
    except InvalidInputError:
        pass  # not an agent-centred model the core can run: try ONNX Runtime
    onnx = OnnxModel(path, threads=1)
    return onnx, onnx.observation


def _fraction(num: float, den: float) -> Optional[float]:
    return float(num) / float(den) if den else None


def _paired(a: npt.NDArray[np.bool_], b: npt.NDArray[np.bool_]) -> Dict[str, Any]:
    """Mean and standard error of ``a - b`` (paired 0/1 outcomes)."""
    n = int(len(a))
    a_only, b_only = int((a & ~b).sum()), int((~a & b).sum())
    out: Dict[str, Any] = {"n": n, "diff": None, "se": None, "model_only": a_only, "other_only": b_only}
    if n:
        mean = (a_only - b_only) / n
        out["diff"] = mean
        if n > 1:
            var = ((a_only + b_only) / n - mean * mean) * n / (n - 1)
            out["se"] = math.sqrt(max(var, 0.0) / n)
    return out


class _Counts:
    """Correct counts per policy on all and on interacting samples."""

    def __init__(self) -> None:
        self.samples = 0
        self.interacting = 0
        self.correct: Dict[str, List[int]] = {k: [0, 0] for k in (*POLICIES, "expert_shortest")}

    def add(self, hits: Dict[str, npt.NDArray[np.bool_]], interacting: npt.NDArray[np.bool_]) -> None:
        self.samples += int(len(interacting))
        self.interacting += int(interacting.sum())
        for k, h in hits.items():
            self.correct[k][0] += int(h.sum())
            self.correct[k][1] += int((h & interacting).sum())

    def to_dict(self) -> Dict[str, Any]:
        out: Dict[str, Any] = {"samples": self.samples, "interacting": self.interacting}
        for k, (c_all, c_int) in self.correct.items():
            out[k] = {"all": _fraction(c_all, self.samples), "interacting": _fraction(c_int, self.interacting),
                      "correct_all": c_all, "correct_interacting": c_int}
        return out


def _instances(data_dir: Path, split: str, test_fraction: float, seed: int) -> List[SolvedInstance]:
    if split not in SPLITS:
        raise InvalidInputError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
    if not Path(data_dir).is_dir():
        raise LmstarIOError(f"{data_dir}: no such data-set folder")
    if split in ("test", "train"):
        train, test = split_instances(Path(data_dir), test_fraction=test_fraction, seed=seed)
        return test if split == "test" else train
    instances = read_solved(Path(data_dir))
    if not instances:
        raise InvalidInputError(f"{data_dir}: no solved instance")
    return instances


def accuracy(data_dir: "str | Path", model: "str | Path | None" = None, *, split: str = "test",
             max_samples: int = 0, seed: int = 0, test_fraction: float = 0.1,
             radius: int = DEFAULT_RADIUS, base_prior: float = 0.0, label: str = "expert",
             horizon: int = 3) -> Dict[str, Any]:
    """The report of the module docstring as a JSON-ready dict. ``seed`` is the data seed of
    the split by map and of the sample draw (the trainer's ``data.seed``); ``max_samples`` > 0
    evaluates a random subset of that many samples (drawn with ``seed``); ``base_prior`` is
    added to the model's log-probability of ``avoid``'s action; ``label`` (one of
    :data:`lmstar.dataset.samples.LABELS`) and ``horizon`` choose what is agreed with, as the
    trainer's ``data.label`` and ``data.horizon`` do."""
    if max_samples < 0:
        raise InvalidInputError(f"max_samples must be >= 0, got {max_samples}")
    if label not in LABELS:
        raise InvalidInputError(f"label must be one of {', '.join(LABELS)}, got {label!r}")
    base_prior = check_base_prior(base_prior)
    net, observation = load_any_model(model)
    instances = _instances(Path(data_dir), split, test_fraction, seed)
    source = ExpertSamples(instances, seed, observation="local", interacting_only=False, radius=radius,
                           label=label, horizon=horizon)
    indices = np.arange(len(source), dtype=np.int64)
    if max_samples and max_samples < len(source):
        rng = np.random.default_rng([seed, 0x5EB5E7])
        indices = np.sort(rng.choice(len(source), size=max_samples, replace=False))
    paper: Any = None
    if observation == "paper":
        paper = _lmstar.SampleBuilder(64)
        for inst in instances:
            paper.add(inst.grid, inst.goals, inst.paths)
    p_of = np.array([inst.p for inst in instances], dtype=np.float64)
    totals = _Counts()
    by_p: Dict[str, _Counts] = {}
    model_hit: List[npt.NDArray[np.bool_]] = []
    phi_hit: List[npt.NDArray[np.bool_]] = []
    avoid_hit: List[npt.NDArray[np.bool_]] = []
    for start in range(0, len(indices), _CHUNK):
        idx = indices[start:start + _CHUNK]
        local, expert, optimal, avoid, shortest, interacting = source.local_batch(idx)
        if label != "expert":
            expert = source.targets(idx)
        rows = source.samples[idx]
        obs = local if paper is None else paper.fill(*(np.ascontiguousarray(rows[:, k]) for k in range(3)))[0]
        logits = np.asarray(net.predict_logits(obs), dtype=np.float64)
        if logits.shape != (len(idx), 5):
            raise InvalidInputError(f"the model returned logits of shape {logits.shape}, expected ({len(idx)}, 5)")
        if base_prior:
            logits = log_probabilities(logits)
            logits[np.arange(len(idx)), avoid] += base_prior
        legal = legal_actions(local)
        chosen = np.where(legal, logits, -np.inf).argmax(axis=1)
        chosen_short = np.where(shortest, logits, -np.inf).argmax(axis=1)
        hits = {"model": chosen == expert, "model_shortest": chosen_short == expert, "phi": optimal == expert,
                "avoid": avoid == expert, "expert_shortest": shortest[np.arange(len(idx)), expert]}
        totals.add(hits, interacting)
        keys = np.array([f"{p:.1f}" for p in p_of[rows[:, 0]]])
        for key in np.unique(keys):
            sel = keys == key
            by_p.setdefault(str(key), _Counts()).add({k: h[sel] for k, h in hits.items()}, interacting[sel])
        model_hit.append(hits["model"][interacting])
        phi_hit.append(hits["phi"][interacting])
        avoid_hit.append(hits["avoid"][interacting])
    m, ph, av = (np.concatenate(h) if h else np.zeros(0, bool) for h in (model_hit, phi_hit, avoid_hit))
    maps = sorted({inst.map_index for inst in instances})
    report: Dict[str, Any] = {
        "data": str(data_dir), "split": split, "test_fraction": test_fraction, "seed": seed, "radius": radius,
        "base_prior": float(base_prior), "label": label, "horizon": source.horizon,
        "maps": len(maps), "instances": len(instances), "candidates": len(source),
        "model_path": str(getattr(net, "path", "")), "model_observation": observation,
        "model_runtime": _runtime_of(net),
        "model_preset": net.preset if isinstance(net, OnnxModel) else _preset_of(Path(str(net.path))),
    }
    report.update(totals.to_dict())
    report["paired"] = {"model-phi": _paired(m, ph), "model-avoid": _paired(m, av)}
    report["by_p"] = {k: by_p[k].to_dict() for k in sorted(by_p)}
    return report


def legal_actions(local_obs: npt.NDArray[np.float32]) -> npt.NDArray[np.bool_]:
    """``(B, 5)``: which actions stay on the map and enter a free cell (wait always does), read
    off channel 0 (blocked or off the map) of the agent-centred observations around the centre."""
    legal: npt.NDArray[np.bool_] = np.stack(
        [local_obs[:, 0, _CENTRE + dr, _CENTRE + dc] == 0 for dr, dc in _DELTAS], axis=1)
    return legal


def _runtime_of(net: Any) -> str:
    """Which runtime answered the model's queries: the core's native MLP evaluator, tract (both
    in the core, for local models), or ONNX Runtime (paper models)."""
    if isinstance(net, NativeModel):
        return f"core (native MLP, {net.kernel})" if net.native else "core (tract)"
    return "onnxruntime"


def _preset_of(path: Path) -> str:
    """The preset recorded in an exported file's metadata ("" when unknown)."""
    try:
        import onnx
    except ImportError:
        return ""
    try:
        proto = onnx.load(str(path), load_external_data=False)
    except Exception:  # metadata is informative only
        return ""
    return next((p.value for p in proto.metadata_props if p.key == "lmstar_preset"), "")


def _pct(v: Optional[float]) -> str:
    return "     -" if v is None else f"{100 * v:6.2f}"


def format_accuracy(r: Dict[str, Any]) -> str:
    """The report as a readable table (percentages)."""
    where = {"test": "held-out maps", "train": "training maps"}.get(r["split"], "all maps")
    lines = [f"lmstar accuracy: {r['data']} ({where}: {r['maps']} maps, {r['instances']} solved instances, "
             f"data seed {r['seed']}"
             + (f", {r['test_fraction']:g} of the maps held out" if r["split"] != "all" else "")
             + ")",
             f"model: {r['model_path']} ({r['model_observation']} observation, {r['model_runtime']}"
             + (f", preset {r['model_preset']}" if r["model_preset"] else "")
             + (f", + {r['base_prior']:g} on avoid's action" if r.get("base_prior") else "") + ")",
             "",
             (f"agreement with the look-ahead target, {r['horizon']} steps (%)" if r.get("label") == "lookahead"
              else "agreement with the expert's action (%)     ")
             + f" all (n = {r['samples']})   interacting "
             f"(n = {r['interacting']}, radius {r['radius']})"]
    names = {"model": "model (best legal action)", "model_shortest": "model, shortest moves only (tie-break)",
             "phi": "phi_i (optimal policy)", "avoid": "avoid", "expert_shortest": "expert's move is a shortest move"}
    for key, label in names.items():
        lines.append(f"  {label:<40} {_pct(r[key]['all'])}          {_pct(r[key]['interacting'])}")
    lines.append("")
    lines.append("paired difference on interacting samples (percentage points, +- 1 standard error):")
    for key, other in (("model-phi", "phi_i"), ("model-avoid", "avoid")):
        d = r["paired"][key]
        if d["diff"] is None:
            lines.append(f"  model - {other}: no interacting samples")
            continue
        se = "-" if d["se"] is None else f"{100 * d['se']:.2f}"
        lines.append(f"  model - {other:<6} {100 * d['diff']:+6.2f} +- {se}   "
                     f"(only the model right: {d['model_only']}, only {other} right: {d['other_only']})")
    lines.append("")
    lines.append("by obstacle probability p (interacting samples, %):")
    lines.append(f"  {'p':>4} {'samples':>8} {'interacting':>11}  {'model':>6} {'tie-brk':>7} {'phi_i':>6} "
                 f"{'avoid':>6} {'exp.short':>9}")
    for p, c in r["by_p"].items():
        lines.append(f"  {p:>4} {c['samples']:>8} {c['interacting']:>11}  {_pct(c['model']['interacting'])} "
                     f" {_pct(c['model_shortest']['interacting'])} {_pct(c['phi']['interacting'])} "
                     f"{_pct(c['avoid']['interacting'])}    {_pct(c['expert_shortest']['interacting'])}")
    return "\n".join(lines)
