"""``python -m redkin``: the redkin program (as ``redkin`` and ``python -m redkin.cli``)."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
