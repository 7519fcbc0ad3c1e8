"""``python -m froxwarp.cli`` runs the command line (same as the ``froxwarp`` command)."""

import sys

from . import main

sys.exit(main())
