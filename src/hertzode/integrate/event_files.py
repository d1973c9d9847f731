"""Event tables kept in files, for chains whose events do not fit in memory.

The "clusters" backend logs its events in chunks whose order is not time order (each
cluster runs ahead on its own).  :class:`EventSpill` takes the chunks as they come,
sorts them in runs of :data:`EventSpill.RUN_EVENTS` events and appends each run to four
column files; :meth:`EventSpill.sorted_table` merges the runs, window of time after
window of time, into an :class:`EventTable`: the time-sorted table in four more column
files, read back in slices.  Memory stays bounded by a run, a window and one sample
time in :data:`EventSpill.SAMPLE_STRIDE` events, whatever the number of events.

The order is that of a stable sort by time, then contact, of every chunk in the order
it came (:func:`numpy.lexsort`): the table held in memory and the one kept in files are
the same bit for bit.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

__all__ = ["COLUMNS", "EventSpill", "EventTable"]

#: The event table's columns and their dtypes in the files (those of the archive).
COLUMNS = {
    "time": np.dtype("<f8"),
    "contact": np.dtype("<i4"),
    "kind": np.dtype("<i1"),
    "force": np.dtype("<f8"),
}


def _append(path: Path, at: int, values: np.ndarray) -> None:
    """Write ``values`` to ``path`` from element ``at`` and cut the file there (a write
    cut short before is overwritten)."""
    with open(path, "r+b") as f:
        f.seek(at * values.dtype.itemsize)
        values.tofile(f)
        f.truncate()


def _read(path: Path, dtype: np.dtype, lo: int, hi: int) -> np.ndarray:
    """Elements ``lo`` to ``hi`` of a column file (read, not mapped)."""
    if hi <= lo:
        return np.empty(0, dtype=dtype)
    return np.fromfile(path, dtype=dtype, count=hi - lo, offset=lo * dtype.itemsize)


class EventTable:
    """A time-sorted event table in four column files (:data:`COLUMNS`) in ``folder``.

    Parameters
    ----------
    folder : Path
        Holds ``time.f8``, ``contact.i4``, ``kind.i1`` and ``force.f8``.
    size : int
        Events in the table.
    root : Path, optional
        The folder :meth:`close` removes (default: ``folder``).

    Attributes
    ----------
    size : int
        Events in the table.
    """

    SLICE = 1 << 20  #: events read at a time by :meth:`slices`

    def __init__(self, folder: Path, size: int, root: Path | None = None) -> None:
        self.folder = Path(folder)
        self.size = int(size)
        self.root = self.folder if root is None else Path(root)

    def path(self, name: str) -> Path:
        """The file of column ``name`` (a key of :data:`COLUMNS`)."""
        return self.folder / f"{name}.{COLUMNS[name].kind}{COLUMNS[name].itemsize}"

    def read(self, name: str, lo: int = 0, hi: int | None = None) -> np.ndarray:
        """Events ``lo`` to ``hi`` (default: the end) of column ``name``, shape
        (hi - lo,), its :data:`COLUMNS` dtype (time s, contact index, kind, force N)."""
        hi = self.size if hi is None else min(int(hi), self.size)
        return _read(self.path(name), COLUMNS[name], max(0, int(lo)), hi)

    def slices(self, size: int | None = None) -> Iterator[tuple[int, int]]:
        """``(lo, hi)`` of consecutive slices of at most ``size`` events (default
        :data:`SLICE`) covering the table."""
        size = self.SLICE if size is None else int(size)
        for lo in range(0, self.size, size):
            yield lo, min(lo + size, self.size)

    def memmaps(self) -> tuple[np.ndarray, ...]:
        """The four columns as read-only memory maps (empty arrays for an empty table):
        times (s), contacts, kinds, forces (N), shape (size,) each.  Pages read stay
        resident while mapped: :meth:`read` in slices keeps memory bounded."""
        if self.size == 0:
            return tuple(np.empty(0, dtype=d) for d in COLUMNS.values())
        return tuple(
            np.memmap(self.path(name), dtype=d, mode="r", shape=(self.size,))
            for name, d in COLUMNS.items()
        )

    def close(self) -> None:
        """Remove the files (the folder :attr:`root` with everything in it)."""
        shutil.rmtree(self.root, ignore_errors=True)


class EventSpill:
    """Events appended in chunks, kept in files in a temporary folder of ``parent``.

    Parameters
    ----------
    parent : str or Path, optional
        Where the temporary folder goes (default: :func:`tempfile.gettempdir`).

    Attributes
    ----------
    folder : Path
        The temporary folder.  :meth:`close` removes it with everything in it, unless
        :meth:`sorted_table` gave its table, which then owns it (its
        :meth:`EventTable.close` removes it).
    table : EventTable or None
        The table :meth:`sorted_table` gave.
    """

    RUN_EVENTS = 1 << 20  #: events held in memory before they are sorted and written
    WINDOW_EVENTS = 1 << 20  #: events merged at a time by :meth:`sorted_table`, about
    SAMPLE_STRIDE = 1024  #: one time kept in memory per this many events of a run

    def __init__(self, parent: str | Path | None = None) -> None:
        self.folder = Path(tempfile.mkdtemp(prefix=".hertzode-events-", dir=parent))
        self.runs_folder = self.folder / "runs"
        self.runs_folder.mkdir()
        self._runs = EventTable(self.runs_folder, 0)
        for name in COLUMNS:
            self._runs.path(name).touch()
        self._buffer: list[tuple[np.ndarray, ...]] = []
        self._buffered = 0
        # each run written: where it ends in the run files, and its times every
        # SAMPLE_STRIDE events
        self._written: list[tuple[int, np.ndarray]] = []
        self.table: EventTable | None = None

    @property
    def _bounds(self) -> list[int]:
        """Where each run starts in the run files, and the end of the last."""
        return [0] + [end for end, _ in self._written]

    def _end(self) -> int:
        """Where the last run written ends in the run files."""
        return self._written[-1][0] if self._written else 0

    @property
    def _samples(self) -> list[np.ndarray]:
        return [samples for _, samples in self._written]

    def __len__(self) -> int:
        """Events taken so far."""
        return self._end() + self._buffered

    def append(self, t, contact, kind, force) -> None:
        """One chunk of events: times (s), contacts, kinds, forces (N), shape (k,) each
        (copied); :meth:`take`, then :meth:`write_full`."""
        self.take(t, contact, kind, force)
        self.write_full()

    def take(self, t, contact, kind, force) -> None:
        """:meth:`append` without writing: the chunk is buffered (copied) only, so that
        the caller can count it taken before a run is written (which an interrupt may
        cut short)."""
        chunk = (
            np.array(t, dtype=COLUMNS["time"]),
            np.array(contact, dtype=COLUMNS["contact"]),
            np.array(kind, dtype=COLUMNS["kind"]),
            np.array(force, dtype=COLUMNS["force"]),
        )
        if chunk[0].size == 0:
            return
        self._buffer.append(chunk)
        self._buffered += chunk[0].size

    def write_full(self) -> None:
        """Write the buffered chunks as a run if they hold :data:`RUN_EVENTS` or more."""
        if self._buffered >= self.RUN_EVENTS:
            self._write_run()

    @property
    def spilled(self) -> bool:
        """Whether a run was written (else every event is still in memory)."""
        return bool(self._written)

    def memory_table(self, t_limit: float) -> tuple[np.ndarray, ...]:
        """Before any run was written (:attr:`spilled` False): the events up to
        ``t_limit`` (s, included), sorted as :meth:`sorted_table` sorts them, in memory:
        times (s), contacts, kinds, forces (N), shape (n_events,) each."""
        if self.spilled:
            raise RuntimeError("`memory_table` after runs were written: use `sorted_table`")
        chunks = self._buffer or [tuple(np.empty(0, dtype=d) for d in COLUMNS.values())]
        t, c, k, f = (np.concatenate(x) for x in zip(*chunks, strict=True))
        keep = t <= t_limit
        t, c, k, f = t[keep], c[keep], k[keep], f[keep]
        order = np.lexsort((c, t))
        return t[order], c[order], k[order], f[order]

    def _write_run(self) -> None:
        """Sort the buffered chunks (stably: by time, then contact) and write them as one
        run; the buffer is let go only once every column is written."""
        if not self._buffered:
            return
        t, c, k, f = (np.concatenate(x) for x in zip(*self._buffer, strict=True))
        order = np.lexsort((c, t))
        at = self._end()
        for name, col in zip(COLUMNS, (t, c, k, f), strict=True):
            _append(self._runs.path(name), at, col[order])
        samples = t[order][:: self.SAMPLE_STRIDE].copy()
        # the run counts once its files are whole: one append, which an interrupt
        # cannot split
        self._written.append((at + t.size, samples))
        self._runs.size = self._end()
        self._buffer, self._buffered = [], 0

    def _position(self, bounds: list, samples: list, r: int, value: float, side: str) -> int:
        """Where ``value`` goes in run ``r``'s times (:func:`numpy.searchsorted` with
        ``side``), found from the run's ``samples`` and one block of its file; ``bounds``
        are where the runs start, and the end."""
        lo, hi = bounds[r], bounds[r + 1]
        j = int(np.searchsorted(samples[r], value, side=side))
        if j == 0:
            return lo
        a = lo + (j - 1) * self.SAMPLE_STRIDE
        b = min(lo + j * self.SAMPLE_STRIDE, hi)
        block = self._runs.read("time", a, b)
        return a + int(np.searchsorted(block, value, side=side))

    def sorted_table(self, t_limit: float) -> EventTable:
        """The events up to ``t_limit`` (s, included), sorted by time, then contact (ties
        in the order they came), in files: an :class:`EventTable` in :attr:`folder`,
        which it then owns.  Called once: the runs' files are removed after."""
        if self.table is not None:
            raise RuntimeError("`sorted_table` was called already: the runs are merged")
        self._write_run()
        bounds, samples = self._bounds, self._samples
        runs = len(bounds) - 1
        self._runs.size = bounds[-1]
        out = EventTable(self.folder / "table", 0, root=self.folder)
        out.folder.mkdir()
        for name in COLUMNS:
            out.path(name).touch()
        # window boundaries: every WINDOW_EVENTS-th time of the runs' samples, so that a
        # window holds at most about WINDOW_EVENTS + runs * SAMPLE_STRIDE events
        every = np.sort(np.concatenate(samples)) if runs else np.empty(0)
        step = max(1, self.WINDOW_EVENTS // self.SAMPLE_STRIDE)
        cuts = np.unique(every[step::step])
        cuts = cuts[cuts <= t_limit]
        starts = bounds[:-1]
        for cut in [*cuts.tolist(), None]:
            value, side = (t_limit, "right") if cut is None else (cut, "left")
            ends = [self._position(bounds, samples, r, value, side) for r in range(runs)]
            parts = [
                tuple(self._runs.read(name, a, b) for name in COLUMNS)
                for a, b in zip(starts, ends, strict=True)
                if b > a
            ]
            starts = ends
            if not parts:
                continue
            t, c, k, f = (np.concatenate(x) for x in zip(*parts, strict=True))
            order = np.lexsort((c, t))
            for name, col in zip(COLUMNS, (t, c, k, f), strict=True):
                _append(out.path(name), out.size, col[order])
            out.size += t.size
        shutil.rmtree(self.runs_folder, ignore_errors=True)
        self.table = out
        return out

    def close(self) -> None:
        """Remove the folder and every file in it, unless :attr:`table` owns it."""
        self._buffer, self._buffered = [], 0
        if self.table is None:
            shutil.rmtree(self.folder, ignore_errors=True)
