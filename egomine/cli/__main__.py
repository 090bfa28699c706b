"""``python -m egomine.cli``: the ``egomine`` command (what the engine's own child runs call)."""

import sys

from egomine.cli import main

sys.exit(main())
