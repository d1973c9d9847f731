"""Fixtures shared by the command-line tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from case_factory import MONO


@pytest.fixture
def keep_numpy_errstate():
    """``main()`` calls ``np.seterr(all="ignore")`` for the whole process: undo it."""
    old = np.geterr()
    yield
    np.seterr(**old)


@pytest.fixture
def small_case(tmp_path) -> Path:
    """mono-steel.toml with 200 samples (a run takes well under a second)."""
    p = tmp_path / "mono.toml"
    p.write_text(MONO.read_text().replace("samples = 2000", "samples = 200"), encoding="utf-8")
    return p
