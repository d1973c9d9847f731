"""Time and memory of a long event table kept in files, without integrating anything.

    python benchmarks/event_files.py [--events 30000000] [--folder DIR]

Hands ``--events`` made-up events to an
:class:`~hertzode.integrate.event_files.EventSpill` in the "clusters" backend's chunks
(8 N rows for N = 10,000 grains, times out of order across chunks as clusters run
ahead, many equal times), sorts them out of memory, builds the result Dataset from them
(:func:`hertzode.io.dataset.build_dataset`, its event variables read lazily) and writes
the archive (:func:`hertzode.io.archive.write_archive`, in slices).  Prints the time of
each stage, the bytes on disk and the process's peak resident memory (``ru_maxrss``)
after each stage, and checks the archive's event times are sorted and complete.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import netCDF4
import numpy as np

from hertzode.integrate.event_files import EventSpill
from hertzode.integrate.run import RawRun
from hertzode.io.archive import write_archive
from hertzode.io.dataset import build_dataset
from hertzode.model import build_system
from hertzode.model.params import STEEL, Case, Chain, InitialState, Wall

CHUNK = 8 * 10_000  #: the compiled buffer's rows for a 10,000-grain chain


def peak_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--events", type=int, default=30_000_000)
    parser.add_argument("--folder", type=Path, default=None)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(dir=args.folder))
    case = Case(chain=Chain.mono(5, 5e-3, STEEL), wall=Wall(material=STEEL),
                initial=InitialState(velocity=0.1))  # fmt: skip
    system = build_system(case)
    print(f"start: peak {peak_mib():.0f} MiB")
    rng = np.random.default_rng(0)
    spill = EventSpill(folder)
    t0 = time.perf_counter()
    done = 0
    while done < args.events:
        k = min(CHUNK // 2, args.events - done)
        # each chunk a stretch of time, with clusters up to 2 % of the run behind
        base = done / args.events
        t = np.round(base + rng.random(k) * 1e-3 - rng.random(k) * 2e-2, 9)
        spill.append(t, rng.integers(0, 10_000, k), rng.integers(1, 4, k), rng.random(k))
        done += k
    t1 = time.perf_counter()
    print(f"append {args.events} events: {t1 - t0:.1f} s, peak {peak_mib():.0f} MiB")
    table = spill.sorted_table(np.inf)
    t2 = time.perf_counter()
    disk = sum(p.stat().st_size for p in table.folder.iterdir())
    print(f"sorted in files: {t2 - t1:.1f} s, {disk / 2**20:.0f} MiB on disk, "
          f"peak {peak_mib():.0f} MiB")  # fmt: skip
    et, ec, ek, ef = table.memmaps()
    raw = RawRun(
        t=np.empty(0), y=np.empty((0, system.n_state)), event_time=et, event_contact=ec,
        event_kind=ek, event_force=ef, event_y=None, t_end=1.0,
        y_end=np.zeros(system.n_state), collision_ended=True, event_files=table,
    )  # fmt: skip
    ds = build_dataset(system, raw, method="reference")
    t3 = time.perf_counter()
    print(f"Dataset: {t3 - t2:.1f} s, peak {peak_mib():.0f} MiB")
    out = folder / "events.nc"
    write_archive(ds, out)
    t4 = time.perf_counter()
    print(f"archive: {t4 - t3:.1f} s, {out.stat().st_size / 2**20:.0f} MiB, "
          f"peak {peak_mib():.0f} MiB")  # fmt: skip
    with netCDF4.Dataset(out) as nc:
        n = nc.dimensions["event"].size
        assert n == args.events
        last = -np.inf
        for lo in range(0, n, 1 << 22):
            t = nc["event_time"][lo : lo + (1 << 22)]
            assert t[0] >= last and np.all(np.diff(t) >= 0)
            last = t[-1]
    print(f"checked: {n} events in time order; peak {peak_mib():.0f} MiB")
    table.close()
    out.unlink()
    folder.rmdir()


if __name__ == "__main__":
    main()
