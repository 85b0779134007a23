"""``python -m articulation.cli``: the ``articulation`` command."""

import sys

from articulation.cli import main

if __name__ == "__main__":
    sys.exit(main())
