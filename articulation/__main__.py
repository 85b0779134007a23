"""``python -m articulation``: the ``articulation`` command (:mod:`articulation.cli`)."""

import sys

from articulation.cli import main

if __name__ == "__main__":
    sys.exit(main())
