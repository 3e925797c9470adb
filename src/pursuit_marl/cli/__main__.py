"""`python -m pursuit_marl.cli`: the command line, as the `pursuit-marl` program runs it."""

import sys

from . import main

sys.exit(main())
