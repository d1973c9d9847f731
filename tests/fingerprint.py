"""Stored results of the paper's cases and a 200-grain chain, to check that numbers do not
move when the code is reorganised (a test helper and the script that writes the data).

``python tests/fingerprint.py`` writes ``tests/data/fingerprints.npz``: for each case, its
event table (time, contact, kind, force), its final velocities and CVODE's step count,
with the platform they were computed on (:func:`platform_key`).  The test compares a run
of today's code with them: bit for bit where the platform is the same (same numpy,
numba, llvmlite and SUNDIALS library, same CPU, same C library), and within the event
time tolerance of :mod:`event_checks` elsewhere, where floating point may round
differently (another CPU's fused multiply-add, another libm).
"""

from __future__ import annotations

import glob
import hashlib
import json
import platform
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DATA = HERE / "data" / "fingerprints.npz"
FIELDS = ("event_time", "event_contact", "event_kind", "event_force", "final_velocity")


def cases() -> dict:
    """The paper's five cases and a 200-grain steel chain at 0.1 m/s on a steel wall,
    each with only t = 0 sampled, the event states kept, on the direct backend."""
    try:
        from hertzode.io.cases import load_case
        from hertzode.model.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall
    except ImportError:  # the layout before hertzode 0.2
        from hertzode.cases import load_case
        from hertzode.params import STEEL, Case, Chain, InitialState, OutputOptions, Wall

    out = {Path(p).stem: load_case(p) for p in sorted(glob.glob(str(ROOT / "cases/paper/*.toml")))}
    out["mono-200"] = Case(
        chain=Chain.mono(200, 5e-3, STEEL), wall=Wall(material=STEEL), initial=InitialState(0.1)
    )
    keep = OutputOptions(times=(0.0,), event_states=True)
    # the numbers recorded are the direct backend's (what "auto" chose for all of them)
    return {
        name: case.replace(output=keep, reference=replace(case.reference, backend="direct"))
        for name, case in out.items()
    }


def _sundials_digest() -> str:
    """SHA-256 of the SUNDIALS CVODE library scikit-sundae loads (first 16 hex digits)."""
    import sksundae

    try:  # the library the direct backend loads
        from hertzode.integrate.cvode.library import find_library, search_roots

        libs = [Path(find_library("cvode", search_roots(sksundae.__file__)))]
    except ImportError:  # hertzode 0.1, which looked only here
        libs = sorted(
            (Path(sksundae.__file__).parent.parent / "scikit_sundae.libs").glob(
                "libsundials_cvode-*.so*"
            )
        )
    except OSError:
        libs = []
    h = hashlib.sha256()
    for p in libs:
        h.update(p.read_bytes())
    return h.hexdigest()[:16] if libs else "none"


def platform_key() -> dict[str, str]:
    """What decides the bits of a run besides hertzode's code."""
    import llvmlite
    import llvmlite.binding as llvm
    import numba

    return {
        "numpy": np.__version__,
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
        "sundials": _sundials_digest(),
        "cpu": llvm.get_host_cpu_name(),
        "cpu_features": hashlib.sha256(llvm.get_host_cpu_features().flatten().encode()).hexdigest()[
            :16
        ],
        "libc": " ".join(platform.libc_ver()),
        "machine": platform.machine(),
    }


def fingerprint(ds) -> dict[str, np.ndarray]:
    """The arrays of ``FIELDS`` and the step count of one result."""
    out = {v: np.ascontiguousarray(ds[v].values) for v in FIELDS}
    out["count_steps"] = np.array(ds.attrs["count_steps"], dtype=np.int64)
    return out


def load() -> tuple[dict[str, str], dict[str, dict[str, np.ndarray]]]:
    """The stored platform key and fingerprints, by case name."""
    with np.load(DATA) as f:
        key = json.loads(str(f["platform"]))
        names = json.loads(str(f["names"]))
        stored = {n: {v: f[f"{n}/{v}"] for v in (*FIELDS, "count_steps")} for n in names}
    return key, stored


def main() -> None:
    from hertzode import solve_reference

    warnings.simplefilter("ignore")
    arrays: dict[str, np.ndarray] = {}
    names = []
    for name, case in cases().items():
        names.append(name)
        for v, a in fingerprint(solve_reference(case)).items():
            arrays[f"{name}/{v}"] = a
        print(name, arrays[f"{name}/event_time"].size, "events", file=sys.stderr)
    DATA.parent.mkdir(exist_ok=True)
    np.savez_compressed(
        DATA, platform=json.dumps(platform_key()), names=json.dumps(names), **arrays
    )


if __name__ == "__main__":
    main()
