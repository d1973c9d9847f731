"""The command line: ``hertzode run | verlet | compare | ...`` (wiring only, no physics)."""

from .main import main

__all__ = ["main"]
