"""``python -m exopareto.cli`` = the ``solver`` command."""

import sys

from . import main

sys.exit(main())
