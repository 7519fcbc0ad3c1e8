"""``python -m froxwarp`` runs the command line (same as the ``froxwarp`` command)."""

import sys

from .cli import main

sys.exit(main())
