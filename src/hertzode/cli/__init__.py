"""The command line: ``hertzode run | compare | verify | paper | plot | sweep | lammps``.

Wiring only, no physics: :mod:`.parser` builds the argument parser (standard library
only), :mod:`.commands` holds one function per subcommand, :mod:`.summaries` formats
what they print, and :func:`.main.main` parses, dispatches and sets the exit status.
"""

from .main import main

__all__ = ["main"]
