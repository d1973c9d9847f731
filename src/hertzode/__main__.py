"""``python -m hertzode``: the same as the ``hertzode`` command."""

import sys

from .cli import main

sys.exit(main())
