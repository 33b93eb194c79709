"""``python -m uavnav`` runs the command line."""

import sys

from uavnav.cli import main

sys.exit(main())
