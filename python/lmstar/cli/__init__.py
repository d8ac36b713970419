"""The ``lmstar`` command line. Each command group has its own module with ``register(sub)``:
:mod:`lmstar.cli.plan` (``solve``, ``demo``), :mod:`lmstar.cli.files` (``gen``, ``validate``,
``maps``), :mod:`lmstar.cli.data` (``data``), :mod:`lmstar.cli.eval` (``eval``, ``report``,
``viz``) and :mod:`lmstar.cli.learn` (``train``, ``export``, ``accuracy``);
:mod:`lmstar.cli.common` holds the argument types.

Bad input (a missing or malformed file, an invalid instance, an argument out of range) exits
with status 2 and one ``lmstar: error: ...`` line on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from typing import Optional, Sequence, Tuple

from .. import _lmstar
from .._lmstar import LmstarError
from .common import Parser, UsageError, fail, os_error_text

__all__ = ["main", "build_parser"]

#: The modules of this package that add commands, in the order ``lmstar --help`` lists them.
_COMMAND_MODULES: Tuple[str, ...] = ("plan", "files", "data", "eval", "learn")


def build_parser() -> argparse.ArgumentParser:
    """The ``lmstar`` argument parser."""
    parser = Parser(
        prog="lmstar",
        description="LM* and the M* family (M*, rM*, ODM*, ODrM*) for multi-agent path finding on grids: "
                    "planning, expert data, training, evaluation.",
        epilog="Cells are printed as (row, col); MovingAI files use x = col, y = row. "
               "Bad input exits 2 with one error line.",
    )
    parser.add_argument("--version", action="version", version=f"lmstar {_lmstar.__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    # Each module adds its sub-parsers with ``set_defaults(run=handler)``; heavy imports (torch)
    # happen inside the handlers, so that ``import lmstar`` and ``lmstar --help`` stay light.
    for name in _COMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Runs the command line; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        status: int = args.run(args)
        return status
    except (LmstarError, UsageError) as e:
        fail(os_error_text(e) if isinstance(e, OSError) else str(e))  # LmstarIOError is an OSError
    except BrokenPipeError:
        # The reader went away (e.g. `lmstar solve --json | head`): not an error of ours.
        sys.stderr.close()
        return 0
    except OSError as e:
        fail(os_error_text(e))
    except KeyboardInterrupt:
        sys.stderr.write("lmstar: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
