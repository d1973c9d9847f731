"""Event tables kept in files (:mod:`hertzode.integrate.event_files`): the "clusters"
backend's long tables sorted out of memory, the same bit for bit as the table held in
memory, their files removed however the run ends, and the memory they need bounded by
the run and window sizes, not by the number of events.

The sizes are made tiny here (a run of 512 events, windows of 512, a sample time every
8 events, the compiled buffer handing over every 784 events or fewer), so that a
200-grain chain (18,569 events) spills 37 runs and merges them in 37 windows.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from case_factory import steel_chain as mono
from hertzode.api import run_to_archive, solve_reference
from hertzode.integrate import clusters_run
from hertzode.integrate.cvode import clusters as _clusters
from hertzode.integrate.event_files import COLUMNS, EventSpill
from hertzode.integrate.run import ReferenceSolverError, RunInterrupted
from hertzode.io.archive import open_archive, read_checksums
from hertzode.io.outputs import HOST
from hertzode.model.params import OutputOptions, ReferenceOptions

EVENT_NAMES = ("event_time", "event_contact", "event_kind", "event_force", "event")
RUN, WINDOW, STRIDE = 512, 512, 8


@pytest.fixture
def tiny(monkeypatch):
    """Tiny run, window and buffer sizes; returns the list of spills made."""
    monkeypatch.setattr(EventSpill, "RUN_EVENTS", RUN)
    monkeypatch.setattr(EventSpill, "WINDOW_EVENTS", WINDOW)
    monkeypatch.setattr(EventSpill, "SAMPLE_STRIDE", STRIDE)
    monkeypatch.setattr(_clusters.ClusterEngine, "EVENT_ROWS", 16)  # 8 N rows
    made = []
    real = EventSpill.__init__

    def init(self, *args, **kwargs):
        real(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(EventSpill, "__init__", init)
    return made


def clusters_case(n=200, **output):
    out = OutputOptions(**output) if output else OutputOptions(times=(0.0,))
    return mono(n).replace(reference=ReferenceOptions(backend="clusters"), output=out)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name != "out.nc")


@pytest.fixture(scope="module")
def in_memory():
    """The 200-grain chain's result with its event table held in memory."""
    return solve_reference(clusters_case())


# ------------------------------------------------------------------ the sort itself
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_spill_sorts_as_lexsort_does_ties_included(tmp_path, monkeypatch, seed):
    """Chunks of random events with many equal times and equal (time, contact) pairs:
    the table sorted in files is the stable lexsort of every chunk in the order it came,
    cut at ``t_limit``, bit for bit, also with window cuts on repeated times."""
    monkeypatch.setattr(EventSpill, "RUN_EVENTS", 100)
    monkeypatch.setattr(EventSpill, "WINDOW_EVENTS", 64)
    monkeypatch.setattr(EventSpill, "SAMPLE_STRIDE", 4)
    rng = np.random.default_rng(seed)
    spill = EventSpill(tmp_path)
    chunks = []
    for _ in range(60):
        k = int(rng.integers(0, 90))
        t = rng.integers(0, 300, k) * 0.25  # repeated times
        chunk = (t, rng.integers(0, 5, k), rng.integers(1, 4, k), rng.normal(size=k))
        chunks.append(chunk)
        spill.append(*chunk)
    assert spill.spilled and len(spill) == sum(c[0].size for c in chunks)
    t, c, k, f = (np.concatenate(x) for x in zip(*chunks, strict=True))
    t_limit = 60.0
    keep = t <= t_limit
    t, c, k, f = t[keep], c[keep], k[keep], f[keep]
    order = np.lexsort((c, t))
    table = spill.sorted_table(t_limit)
    assert table.size == t.size
    for name, expected in zip(COLUMNS, (t, c, k, f), strict=True):
        got = table.read(name)
        assert got.dtype == COLUMNS[name]
        assert got.tobytes() == expected[order].astype(COLUMNS[name]).tobytes(), name
    slices = list(table.slices(1000))
    assert slices[0][0] == 0 and slices[-1][1] == table.size
    np.testing.assert_array_equal(table.memmaps()[0], t[order])
    spill.close()
    assert (tmp_path / table.root.name).exists()  # the table owns its folder
    table.close()
    assert list(tmp_path.iterdir()) == []


def test_a_run_written_in_part_is_written_again_whole(tmp_path, monkeypatch):
    """A KeyboardInterrupt while a run's columns are written (here after the first two):
    the run is not counted, its events stay buffered, and the next write puts it whole
    where it began: the sorted table is still every event, once."""
    from hertzode.integrate import event_files

    monkeypatch.setattr(EventSpill, "RUN_EVENTS", 50)
    monkeypatch.setattr(EventSpill, "SAMPLE_STRIDE", 4)
    rng = np.random.default_rng(3)
    spill = EventSpill(tmp_path)
    chunks = [(rng.random(30), rng.integers(0, 5, 30), np.ones(30), rng.random(30))
              for _ in range(8)]  # fmt: skip
    real, writes = event_files._append, []

    def interrupted_once(path, at, values):
        writes.append(path)
        if len(writes) == 7:  # the second run's third column
            raise KeyboardInterrupt
        real(path, at, values)

    monkeypatch.setattr(event_files, "_append", interrupted_once)
    for chunk in chunks[:4]:
        try:
            spill.append(*chunk)
        except KeyboardInterrupt:
            pass
    assert len(spill) == 120 and len(spill._written) == 1
    for chunk in chunks[4:]:
        spill.append(*chunk)
    table = spill.sorted_table(np.inf)
    t, c = (np.concatenate([ch[i] for ch in chunks]) for i in (0, 1))
    order = np.lexsort((c, t))
    assert table.read("time").tobytes() == t[order].tobytes()
    assert table.read("contact").tobytes() == c[order].astype("<i4").tobytes()
    table.close()


def test_spill_closed_before_sorting_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(EventSpill, "RUN_EVENTS", 10)
    spill = EventSpill(tmp_path)
    spill.append(np.arange(50.0), np.zeros(50), np.ones(50), np.zeros(50))
    assert spill.spilled and any(spill.folder.rglob("time.f8"))
    spill.close()
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ a whole run
def test_spilled_table_equals_the_one_in_memory(in_memory, tiny, tmp_path):
    """run_to_archive with the table spilled in 37 runs: the returned Dataset and the
    archive hold the in-memory table bit for bit; the Dataset reads it lazily from the
    archive; nothing is left beside the output."""
    p = tmp_path / "out.nc"
    ds = run_to_archive(clusters_case(), p)
    assert len(tiny) == 1 and tiny[0].table is not None
    assert ds.sizes["event"] == in_memory.sizes["event"] > 30 * RUN
    assert "event" not in ds.indexes  # read from the file, never whole
    on_file = open_archive(p)
    for name in EVENT_NAMES:
        a = in_memory[name].values
        for got in (ds[name].values, on_file[name].values):
            assert got.dtype == a.dtype and got.tobytes() == a.tobytes(), name
    np.testing.assert_array_equal(
        ds["event_time"][100:110].values, in_memory["event_time"].values[100:110]
    )
    for key in ("largest_wall_force", "largest_wall_force_time", "count_events"):
        assert ds.attrs[key] == in_memory.attrs[key], key
    assert all(stored == recomputed for stored, recomputed in read_checksums(p).values())
    assert leftovers(tmp_path) == []


def test_two_passes_spill_and_leave_nothing(tiny, tmp_path):
    """``samples = n`` without an end time: both passes spill; the first pass's files go
    once its end is known, the second's once the archive is written."""
    ds = run_to_archive(clusters_case(samples=5), tmp_path / "out.nc")
    assert ds.attrs["passes"] == 2 and len(tiny) == 2
    assert all(not s.folder.exists() for s in tiny)
    assert leftovers(tmp_path) == []


def test_interrupted_run_keeps_its_events_and_leaves_no_files(
    in_memory, tiny, tmp_path, monkeypatch
):
    """Ctrl-C after the table spilled: the partial archive holds the events up to its
    end, the first of the whole run's, and the event files are gone."""
    real = _clusters.ClusterEngine.advance
    calls = []

    def interrupting(self, t_sample):
        calls.append(t_sample)
        if self.spill is not None and self.spill.spilled and len(calls) > 200:
            raise KeyboardInterrupt
        return real(self, t_sample)

    monkeypatch.setattr(_clusters.ClusterEngine, "advance", interrupting)
    p = tmp_path / "out.nc"
    with pytest.raises(RunInterrupted) as info:
        run_to_archive(clusters_case(), p)
    assert info.value.path == p
    part = open_archive(p)
    assert part.attrs["complete"] == 0
    n = part.sizes["event"]
    assert RUN < n < in_memory.sizes["event"]
    assert (part["event_time"].values <= part.attrs["end_time"]).all()
    assert info.value.result["event_time"].values.tobytes() == part["event_time"].values.tobytes()
    assert leftovers(tmp_path) == []
    assert all(not s.folder.exists() for s in tiny)


def test_failed_run_leaves_no_files(tiny, tmp_path):
    """A run that fails (here: past max_events) after its table spilled: no output and
    no event files."""
    case = clusters_case()
    case = case.replace(reference=ReferenceOptions(backend="clusters", max_events=5 * RUN))
    with pytest.raises(ReferenceSolverError, match="max_events"):
        run_to_archive(case, tmp_path / "out.nc")
    assert tiny and tiny[0].spilled
    assert list(tmp_path.iterdir()) == []


def test_interrupt_while_sorting_leaves_no_files(tiny, tmp_path, monkeypatch):
    """A KeyboardInterrupt in the out-of-memory sort itself (after the run): nothing
    left, not even the spill's runs."""

    def interrupted(self, t_limit):
        raise KeyboardInterrupt

    monkeypatch.setattr(EventSpill, "sorted_table", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_to_archive(clusters_case(), tmp_path / "out.nc")
    assert list(tmp_path.iterdir()) == []


def test_a_killed_runs_event_folder_is_removed_by_the_next_write(tmp_path):
    gone = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    stale = tmp_path / f".out.nc.{HOST}-{int(gone.stdout)}-0123abcd.events"
    (stale / "x").mkdir(parents=True)
    mine = tmp_path / f".out.nc.{HOST}-{os.getpid()}-0123abcd.events"
    mine.mkdir()
    run_to_archive(clusters_case(n=5), tmp_path / "out.nc")
    assert not stale.exists() and mine.exists()


# ------------------------------------------------------------------ memory
def test_python_side_memory_does_not_hold_the_table(in_memory, tiny, tmp_path, monkeypatch):
    """The Python-side allocations (tracemalloc: numpy's buffers included) while the
    table is taken, sorted, turned into a Dataset and written, above what the run held
    when it ended, stay below a third of the table itself at 21 bytes an event (measured
    78 KiB against 381 KiB); the same run with the table in memory needs more than the
    table (measured 8.6 MiB), so the bound does tell the two apart.  During the run the
    spill's buffer never holds more than a run and one handover of the compiled
    buffer."""
    table_bytes = in_memory.sizes["event"] * 21
    at_result = {}
    real_result = clusters_run.ClusterRun.result

    def result(self, *args):
        at_result["traced"] = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        return real_result(self, *args)

    monkeypatch.setattr(clusters_run.ClusterRun, "result", result)
    held = []
    real_take = EventSpill.take

    def take(self, *chunk):
        real_take(self, *chunk)
        held.append(self._buffered)

    monkeypatch.setattr(EventSpill, "take", take)

    def growth(path) -> int:
        tracemalloc.start()
        try:
            run_to_archive(clusters_case(), path)
            return tracemalloc.get_traced_memory()[1] - at_result["traced"]
        finally:
            tracemalloc.stop()

    spilled = growth(tmp_path / "out.nc")
    assert tiny[0].table is not None
    assert spilled < table_bytes / 3, f"{spilled / 1024:.0f} KiB, table {table_bytes / 1024:.0f}"
    rows = 8 * 200 - 4 * 200 - 16  # the compiled buffer's handover, at most
    assert 0 < max(held) < RUN + rows
    monkeypatch.setattr(EventSpill, "RUN_EVENTS", 1 << 30)  # never spills
    assert growth(tmp_path / "kept.nc") > table_bytes
