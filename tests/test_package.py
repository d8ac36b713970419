"""The package's rooms: every module outside ``lmstar.train`` imports without torch, and the
command line's entry point is where pyproject.toml says it is."""

from __future__ import annotations

import pkgutil
import subprocess
import sys

import lmstar


def _modules() -> list:
    return sorted(m.name for m in pkgutil.walk_packages(lmstar.__path__, "lmstar."))


def test_the_package_has_its_rooms() -> None:
    names = set(_modules())
    for room in ("lmstar.learned", "lmstar.dataset", "lmstar.train", "lmstar.eval", "lmstar.cli"):
        assert room in names, room
    assert {"lmstar.planner", "lmstar.shipped", "lmstar.viz", "lmstar._config"} <= names
    # Planning code never lives beside training code.
    assert not any(n.startswith("lmstar.train.") and n.split(".")[-1] in ("policy", "onnx") for n in names)


def test_every_module_but_train_imports_with_torch_blocked() -> None:
    # (``lmstar.__main__`` runs the command line when imported.)
    modules = [n for n in _modules()
               if n not in ("lmstar.train", "lmstar.__main__") and not n.startswith("lmstar.train.")]
    assert len(modules) > 20
    code = (
        "import sys, importlib\n"
        "for m in ('torch', 'safetensors', 'onnx'): sys.modules[m] = None  # importing them raises\n"
        f"for name in {modules!r}: importlib.import_module(name)\n"
        "import lmstar.cli; lmstar.cli.build_parser()\n"
        "assert 'torch' not in [k for k, v in sys.modules.items() if v is not None]\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_the_training_package_needs_torch_only_below_its_init() -> None:
    code = (
        "import sys\n"
        "sys.modules['torch'] = None\n"
        "import lmstar.train, lmstar.train.config\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr
