"""`python -m orchestrator` is the `quadcosim` command."""

import sys

from orchestrator.cli import main

sys.exit(main())
