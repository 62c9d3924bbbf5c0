"""``python -m redkin.cli``: the redkin program."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
