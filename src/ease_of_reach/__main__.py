"""``python -m ease_of_reach``: the ``ers`` command line (see :mod:`ease_of_reach.cli`)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
