"""Training and export: the only part of lmstar that imports torch.

- :mod:`lmstar.train.model`: the networks and their presets (``ModelConfig``).
- :mod:`lmstar.train.config`: the TOML training config.
- :mod:`lmstar.train.data`: batches from expert data, evaluation.
- :mod:`lmstar.train.loop`: ``lmstar train`` (single process or torchrun).
- :mod:`lmstar.train.metrics`: ``metrics.jsonl`` and the training curves.
- :mod:`lmstar.train.checkpoint`: safetensors checkpoints.
- :mod:`lmstar.train.export`: ONNX export, checked against torch.

This package's ``__init__`` imports nothing, so that reading a config needs no torch.
"""
