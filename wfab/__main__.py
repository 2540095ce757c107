"""``python -m wfab`` runs the command line."""

import sys

from wfab.cli import main

sys.exit(main())
