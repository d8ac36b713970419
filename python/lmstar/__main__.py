"""``python -m lmstar``: the same as the ``lmstar`` command."""

import sys

from .cli import main

sys.exit(main())
