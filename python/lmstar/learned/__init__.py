"""The learned individual policy of LM*, without torch.

- :mod:`lmstar.learned.policy`: the policy that ``lmstar.solve(policy="model")`` builds: an
  agent-centred model runs inside the Rust core (:class:`lmstar._lmstar.NativeModel`), a
  whole-map (paper) model through :class:`ModelPolicy` and ONNX Runtime; the defaults of the gate,
  the mode and the prior.
- :mod:`lmstar.learned.onnx`: :class:`OnnxModel`, an exported model read with ONNX Runtime.
- :mod:`lmstar.learned.accuracy`: agreement of a model, ``phi_i`` and ``avoid`` with the expert.

Training and export (the only torch users) live in :mod:`lmstar.train`.
"""
