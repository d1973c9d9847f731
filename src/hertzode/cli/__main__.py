"""``python -m hertzode.cli``: the same as the ``hertzode`` command."""

import sys

from .main import main

sys.exit(main())
