"""``python -m flexcosim`` runs the ``flexcosim`` command line."""

import sys

from .cli import main

sys.exit(main())
