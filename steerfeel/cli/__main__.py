"""``python -m steerfeel.cli``: the ``steerfeel`` command."""

import sys

from steerfeel.cli import main

if __name__ == "__main__":
    sys.exit(main())
