"""The ``hertzode`` entry point: parse, run the subcommand, turn errors into exit statuses.

Exit status: 0 on success, 2 on bad input (case file, options, an output that cannot or
must not be written: all checked before computing), 1 when a run fails or a file cannot be
written at the end (disk full; nothing is left half-written), 130 when interrupted.
Messages go to stderr; summaries to stdout.

Parsing needs the standard library only (:mod:`hertzode.cli.parser`); the commands and
the errors they raise load the whole library (numba, scikit-sundae, xarray, ...), so
:func:`main` imports them after parsing, the one deferred import of the command line:
``hertzode --help``, ``hertzode COMMAND --help`` and usage errors answer at once.
"""

from __future__ import annotations

import gc
import sys
import warnings
from collections.abc import Sequence

from .parser import build_parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``hertzode`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2

    # The one deferred import (see the module docstring).  Its objects (modules, numba's
    # machine code and registries) live as long as the process: the garbage collector,
    # off while they are made, leaves them out of its later passes (gc.freeze), a tenth
    # of a short run's whole process.
    collecting = gc.isenabled()
    gc.disable()
    try:
        import numpy as np

        from ..integrate.reference import ReferenceSolverError
        from ..integrate.verlet import VerletError
        from ..io.archive import ArchiveError, ArchiveWriteError
        from ..io.cases import CaseError
        from ..model.params import HertzValidityWarning
        from . import commands
    finally:
        gc.freeze()
        if collecting:
            gc.enable()

    np.seterr(all="ignore")
    _show_as_messages(HertzValidityWarning)
    try:
        return commands.COMMANDS[args.command](args)
    except ArchiveWriteError as err:  # checked before computing, failed at the end
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 1
    except (CaseError, ArchiveError, commands.BadInput) as err:
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 2
    except (ReferenceSolverError, VerletError) as err:
        print(f"hertzode: the run failed: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("hertzode: interrupted", file=sys.stderr)
        return 130
    except OSError as err:  # e.g. a folder that could not be created after the checks
        print(f"hertzode: error: {err}", file=sys.stderr)
        return 1


def _show_as_messages(category: type[Warning]) -> None:
    """Print warnings of ``category`` (the case's HertzValidityWarning) as one line each on
    stderr, ``hertzode: warning: ...``, once, whatever filter is in force: they are
    messages to the user, not source locations.  Other warnings keep Python's display."""
    show_other = warnings.showwarning

    def show(message, category_, filename, lineno, file=None, line=None):
        if issubclass(category_, category):
            print(f"hertzode: warning: {message}", file=sys.stderr)
        else:
            show_other(message, category_, filename, lineno, file, line)

    warnings.simplefilter("default", category)
    warnings.showwarning = show
