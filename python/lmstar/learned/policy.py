"""LM*'s individual policy: the learned model (docs/architecture.md, "LM*").

Two kinds of exported model are accepted. A model over the agent-centred ``(B, 8, 11, 11)``
observation (the ``local`` preset, the shipped default) runs **inside the core**: observations,
gate, cache and inference (tract) are Rust, with no Python call per query; any map size.
A model over the paper's whole-map ``(B, 10, 32, 32)`` observation (maps up to 32 x 32) runs
through :class:`ModelPolicy` below: ONNX Runtime called from the search's policy hook.

The search asks the policy for the next move of the agents that need one (those outside the
collision set) in one batch per expanded joint configuration. :class:`ModelPolicy` builds their
observations of that configuration in Rust (in recursive variants the configuration is the
sub-planner's: its agents are the only "other agents"), runs the model on the batch, and
returns the logits as scores; the search takes the highest-scoring legal action, so a predicted
move into a blocked cell or off the map becomes the best legal one. The heuristic stays
``sum_i dist_i``, and the search's completeness fallback (the optimal policy where the model's
moves lead nowhere new) keeps LM* complete. Predictions are cached per (configuration, agent),
so a re-expanded configuration or a smaller set of agents asking again costs no inference.

**The optimal-policy prior.** The scores are the model's log-probabilities plus ``phi_prior``
for the action of the individual optimal policy ``phi_i``: the model overrides ``phi_i`` only
where it is ``exp(phi_prior)`` times more confident in another action. ``phi_prior = 0`` is the
paper's LM* (the model's top action). A model that falls short of ``phi_i``'s accuracy on
ordinary moves makes the search pay for every needless wait or detour (each one raises ``f``),
so the default is a prior measured to help (see docs/results.md).

**Gate and mode.** The search asks the model only about agents that have another agent within
``gate_radius`` steps (:data:`DEFAULT_GATE_RADIUS`); every other agent takes the ``avoid``
policy's move. In ``tie-break`` mode the model only re-ranks an agent's shortest moves, so it
is asked only where there is more than one and M*'s cost bound stays; in ``free`` mode it may
wait or detour, and the search's completeness fallback (the base policy where the model leaves
every shortest path, after ``fallback_slack``; infinite by default, as in the paper's LM*)
keeps LM* complete; in ``bounded`` mode (:data:`DEFAULT_MODE`) it may wait or detour too, and
the fallback, queued at ``min(f + fallback_slack, eps * (g + h))`` (slack 20 by default),
keeps the cost bound (docs/architecture.md, "Individual policies"). The rules live in the core
(lmstar-core's ``policy`` module, docs/architecture.md).

**The race.** By default (:data:`DEFAULT_RACE`) :func:`lmstar.solve` races the model's search
against the plain planner (``phi_i``), one expansion each by turns, and returns whichever solves
first: a tie choice of the model that leads the search astray then costs at most about twice
the plain planner's work. ``race=0`` runs the model's search alone.

No torch is imported here. Coordinates are ``(row, col)``.
"""

from __future__ import annotations

import os
import time
from importlib import resources
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

from .._lmstar import InvalidInputError, NativeModel, ObservationBuilder
from .onnx import OnnxModel, log_probabilities
from ..planner import DEFAULT_RACE

__all__ = ["ModelPolicy", "default_model_path", "load_model", "load_policy_model", "model_file", "shipped_models",
           "DEFAULT_MODEL", "DEFAULT_PHI_PRIOR", "DEFAULT_MODE", "DEFAULT_GATE_RADIUS", "DEFAULT_NATIVE_PHI_PRIOR",
           "DEFAULT_RACE"]

#: The model shipped inside the package (see docs/model-card.md).
DEFAULT_MODEL = "lmstar-local-32.onnx"
#: The default optimal-policy prior (log-probability bonus of phi_i's action) of a
#: paper-observation model (:class:`ModelPolicy`).
DEFAULT_PHI_PRIOR = 2.0
#: The default prior of an agent-centred model run in the core: 0, the model's top allowed
#: move (a prior on phi_i's move would undo the ``avoid`` base policy exactly where the model
#: is asked; measured, docs/benchmarks.md).
DEFAULT_NATIVE_PHI_PRIOR = 0.0
#: What the model may choose by default: waits and detours while the eps bound leaves room,
#: which keeps M*'s guarantees (see the module docstring; measured against ``tie-break`` and
#: ``free`` in docs/results.md, "Bounded mode").
DEFAULT_MODE = "bounded"
#: The model is asked about agents with another agent within this many steps (measured).
DEFAULT_GATE_RADIUS = 2

ModelLike = Union[None, str, Path, OnnxModel, NativeModel]
_MODELS: Dict[Tuple[str, Optional[int]], OnnxModel] = {}
_NATIVE: Dict[str, NativeModel] = {}


def _models_dir() -> Path:
    return Path(str(resources.files("lmstar") / "models"))


def default_model_path() -> Path:
    """The path of the shipped model file."""
    return _models_dir() / DEFAULT_MODEL


def shipped_models() -> List[str]:
    """The file names of the models shipped in the package (the default, ``DEFAULT_MODEL``, and
    the opt-in ones of docs/model-card.md: ``lmstar-local-avoid-mean3.onnx`` and
    ``lmstar-cpu-tiny.onnx``), sorted. Each can be passed by name as ``model=``. Models that won
    nowhere measured are not shipped; their files lie beside the experiment pages that measured
    them (docs/model-card.md, "Archived models")."""
    folder = _models_dir()
    return sorted(p.name for p in folder.glob("*.onnx")) if folder.is_dir() else []


def model_threads() -> int:
    """ONNX Runtime threads for LM*'s model: ``LMSTAR_MODEL_THREADS`` (default 1, the right
    choice when several searches run in parallel; 2 or more speeds up a single search's
    batches on an otherwise idle machine, see docs/benchmarks.md)."""
    text = os.environ.get("LMSTAR_MODEL_THREADS", "1")
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise InvalidInputError(f"LMSTAR_MODEL_THREADS must be a positive integer, got {text!r}")
    return value


def model_file(model: "str | Path | None") -> Path:
    """The file of ``model``: None is the shipped default; a path to an existing file is that
    file; a bare file name that is no file here but names a shipped model
    (:func:`shipped_models`, e.g. ``"lmstar-local-avoid-mean3.onnx"``) is the shipped file. A
    file that does not exist is an :class:`InvalidInputError` that lists the shipped names."""
    if model is None:
        path = default_model_path()
        if not path.is_file():
            raise InvalidInputError(f"the shipped model {path} is missing from this installation; "
                                    "pass model='path/to/model.onnx'")
        return path
    path = Path(model)
    if path.is_file():
        return path
    shipped = _models_dir() / path.name
    if path.name == os.fspath(model) and shipped.suffix == ".onnx" and shipped.is_file():
        return shipped
    names = ", ".join(shipped_models()) or "none in this installation"
    raise InvalidInputError(f"{path}: no such model file (the shipped models, usable by name: {names})")


def load_policy_model(model: ModelLike = None) -> Union[NativeModel, OnnxModel]:
    """The model LM* runs: a :class:`lmstar._lmstar.NativeModel` (run in the core) for a model
    over the agent-centred observation, else an :class:`OnnxModel` for a paper-observation
    model (see the module docstring). Loaded models are kept per process."""
    if isinstance(model, (NativeModel, OnnxModel)):
        return model
    path = model_file(model)
    key = str(path.resolve())
    if key in _NATIVE:
        return _NATIVE[key]
    if key not in {k for k, _ in _MODELS}:
        try:
            _NATIVE[key] = NativeModel(str(path))
            return _NATIVE[key]
        except InvalidInputError:
            pass  # not an agent-centred model: try the paper observation below
    return load_model(path)


def load_model(model: ModelLike = None, threads: Optional[int] = None) -> OnnxModel:
    """An :class:`OnnxModel` for ``model`` (a path, an OnnxModel, or None for the shipped
    model) with ``threads`` ONNX Runtime threads (None: :func:`model_threads`). Sessions are
    kept per process, so repeated solves do not reload the file."""
    if isinstance(model, OnnxModel):
        return model
    if isinstance(model, NativeModel):
        raise InvalidInputError(f"{model.path} is an agent-centred model: it runs in the core, not in ONNX Runtime")
    if threads is None:
        threads = model_threads()
    path = model_file(model)
    key = (str(path.resolve()), threads)
    if key not in _MODELS:
        _MODELS[key] = OnnxModel(path, threads=threads)
    return _MODELS[key]


class ModelPolicy:
    """The learned individual policy of one instance, as an ``lmstar.solve`` policy callable.

    Through ``lmstar.solve(..., policy="model", model=...)`` it runs with the learned policy's
    fallback slack (infinite in free mode, 20 in bounded mode); passed as ``policy=`` itself it
    is a callable like any other, with slack 1 unless ``fallback_slack`` is given here.

    Attributes after a search: ``calls`` (policy queries), ``predicted`` (observations run
    through the model), ``cached`` (answers served from the cache), ``model_s`` (time in ONNX
    Runtime) and ``observe_s`` (time building observations).
    """

    def __init__(self, grid: npt.NDArray[np.bool_], goals: Any, model: Union[None, str, Path, OnnxModel] = None,
                 threads: Optional[int] = None, cache_limit: int = 1_000_000,
                 phi_prior: float = DEFAULT_PHI_PRIOR,
                 fallback_slack: Optional[float] = None) -> None:
        if not (isinstance(phi_prior, (int, float)) and np.isfinite(phi_prior) and phi_prior >= 0):
            raise InvalidInputError(f"phi_prior must be a finite number >= 0, got {phi_prior!r}")
        self.phi_prior = float(phi_prior)
        if fallback_slack is not None:
            if not (isinstance(fallback_slack, (int, float)) and fallback_slack >= 0):
                raise InvalidInputError(f"fallback_slack must be a number >= 0 or None, got {fallback_slack!r}")
            #: Read by the search: overrides its fallback slack (without it: the core's default).
            self.fallback_slack = float(fallback_slack)
        self.model = load_model(model, threads)
        try:
            self.builder = ObservationBuilder(grid, goals)
        except InvalidInputError as e:
            raise InvalidInputError(f"LM* (policy='model'): {e}") from None
        self.cache_limit = cache_limit
        self._cache: Dict[bytes, Dict[int, npt.NDArray[np.float32]]] = {}
        self.calls = self.predicted = self.cached = 0
        self.model_s = self.observe_s = 0.0

    def __call__(self, agents: npt.NDArray[np.int64], positions: npt.NDArray[np.int64],
                 need: npt.NDArray[np.int64]) -> npt.NDArray[np.float32]:
        self.calls += 1
        key = agents.tobytes() + positions.tobytes()
        known = self._cache.get(key)
        if known is None:
            if len(self._cache) >= self.cache_limit:
                self._cache.clear()
            known = self._cache[key] = {}
        missing = [int(j) for j in need if int(j) not in known]
        if missing:
            t0 = time.perf_counter()
            obs = self.builder.build(positions, agents=missing, members=agents)
            t1 = time.perf_counter()
            logits = self.model.predict_logits(obs)
            t2 = time.perf_counter()
            scores = log_probabilities(logits)
            if self.phi_prior:
                phi = self.builder.optimal_actions(positions[missing], members=agents[missing])
                scores[np.arange(len(missing)), phi] += self.phi_prior
            self.model_s += t2 - t1
            self.observe_s += t1 - t0 + time.perf_counter() - t2
            self.predicted += len(missing)
            for j, row in zip(missing, scores):
                known[j] = row
        self.cached += len(need) - len(missing)
        return np.stack([known[int(j)] for j in need]) if len(need) else np.zeros((0, 5), np.float32)

    def stats(self) -> Dict[str, Any]:
        """The counters above as a dict."""
        return {"calls": self.calls, "predicted": self.predicted, "cached": self.cached,
                "model_s": self.model_s, "observe_s": self.observe_s}
