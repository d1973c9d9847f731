"""Fixtures shared by the command-line tests, and the suite's own probe cache."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from case_factory import MONO

# The direct backend's probe verdicts (hertzode.integrate.cvode.probe_cache) go to a
# folder of this test run's own, set before hertzode is imported: the suite probes
# afresh once, and the processes it starts share that folder's verdicts.
os.environ["HERTZODE_CACHE_DIR"] = tempfile.mkdtemp(prefix="hertzode-test-cache-")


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
