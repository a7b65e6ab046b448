"""``python -m formation_dfd.cli``: the ``formation-dfd`` command without its console script."""

import sys

from formation_dfd.cli import main

# Guarded: a tool that imports every module (the site's autosummary) must not run the command.
if __name__ == "__main__":
    sys.exit(main())
