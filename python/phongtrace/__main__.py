"""``python -m phongtrace``: the same command line as ``phongtrace``."""

import sys

from .cli import main

sys.exit(main())
