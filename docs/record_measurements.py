"""Record the benchmarks' results for the documentation's measured tables.

Run from the repository root after the benchmark scripts::

    python benchmarks/run_all.py --big                        # benchmarks/results/*.json
    python benchmarks/clusters.py --n 20 200 400 1000 2000
    python docs/record_measurements.py                        # docs/data/*.json

Each table of ``docs/data/`` names the machine, the date and the command that produced
it; the documentation renders it (``.. measured-table::``).  Only the tables whose
benchmark JSON is present are rewritten.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
DATA = ROOT / "docs" / "data"

#: docs table -> (benchmark JSON, the command that writes it, its kind in hertzode_docs)
TABLES = {
    "work_precision": (
        "work_precision.json",
        "python benchmarks/run_all.py --big",
        "work_precision",
    ),
    "clusters": (
        "clusters.json",
        "python benchmarks/clusters.py --n 20 200 400 1000 2000",
        "clusters",
    ),
    "verlet_speed": ("verlet.json", "python benchmarks/verlet_bench.py", "verlet_speed"),
}


def record(name: str, source: Path, command: str, kind: str, note: str | None) -> Path:
    raw = json.loads(source.read_text(encoding="utf-8"))
    if isinstance(raw, list):  # clusters.py writes its rows alone
        raw = {"rows": raw}
    rows = raw.get("work_precision", raw.get("rows"))
    machine = raw.get("machine", os.uname().nodename)
    cpus = raw.get("cpus", os.cpu_count())
    date = dt.datetime.fromtimestamp(source.stat().st_mtime, dt.UTC).date().isoformat()
    old = DATA / f"{name}.json"
    previous = json.loads(old.read_text(encoding="utf-8")) if old.exists() else {}
    out = {
        "kind": kind,
        "date": date,
        "command": command,
        "machine": f"{machine} ({cpus} CPUs)",
        "cpus": cpus,
        "note": note if note is not None else previous.get("note", ""),
        "rows": rows,
    }
    old.write_text(json.dumps(out, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
    return old


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--note", help="replace the tables' notes (default: keep them)")
    args = ap.parse_args()
    done = 0
    for name, (source, command, kind) in TABLES.items():
        path = RESULTS / source
        if path.exists():
            print(f"written {record(name, path, command, kind, args.note)}")
            done += 1
        else:
            print(f"no {path}: {name} kept")
    return 0 if done else 1


if __name__ == "__main__":
    raise SystemExit(main())
