"""``python -m formation_dfd.cli``: the ``formation-dfd`` command without its console script."""

import sys

from formation_dfd.cli import main

sys.exit(main())
