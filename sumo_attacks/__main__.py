"""`python -m sumo_attacks` is the `sumo-attacks` command."""

import sys

from sumo_attacks.cli import main

sys.exit(main())
