"""`python -m pursuit_marl`: the command line, as the `pursuit-marl` program runs it (where that program is
not on the PATH)."""

import sys

from .cli import main

sys.exit(main())
