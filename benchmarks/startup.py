"""What a user waits for before and around a solve: whole processes, and the stages of one.

    python benchmarks/startup.py [--repeat 5] [--json benchmarks/results/startup.json]

Table 1 times whole processes (wall clock, median of ``--repeat`` runs, interleaved):
Python itself, the imports hertzode rests on, ``hertzode --help``, ``hertzode run`` of
the paper's 20-grain chain with a warm cache (numba's machine code and the probe
verdicts on disk), and ``hertzode run`` of a 200-grain chain beside a plain scipy DOP853
script integrating the same chain to the same end (benchmarks/peers/scipy_dop853.py,
rtol 1e-10 and 1e-8: no events, its energy error printed beside).

Table 2 splits one fresh process running the paper's chain into its stages, with the
garbage collector handled as the command line does: the imports (numpy, pandas, xarray
and netCDF4; numba), numba's first use (its target's registries and its BLAS check,
which imports scipy.linalg: paid once, by whatever first loads a kernel), hertzode
(whose import loads its compiled C callbacks from numba's cache), the probe verdicts
(read from disk when warm),
the first solve (numba's cached machine code of the step loop loaded, the integration,
the Dataset), a second solve of the same case (the integration and the Dataset only)
and the archive written.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "cases" / "paper" / "mono-steel.toml"
PEER = ROOT / "benchmarks" / "peers" / "scipy_dop853.py"

STAGES = r"""
import gc, json, sys, time
gc.disable()  # as the command line imports the library (hertzode.cli.main)
t0 = time.perf_counter()
import numpy, pandas, xarray, netCDF4
ta = time.perf_counter()
import numba
tb = time.perf_counter()
try:  # numba's first use: its target's registries, and its BLAS check (scipy.linalg)
    from numba.core.registry import cpu_target
    cpu_target.target_context.refresh()
except (ImportError, AttributeError):
    pass
tc = time.perf_counter()
import hertzode.api as api
from hertzode.io.cases import load_case
from hertzode.io.archive import write_archive
gc.freeze()
gc.enable()
t1 = time.perf_counter()
from hertzode.integrate.cvode import direct
ok = [direct.available(), direct.local_interp_ok(), direct.fused_prediction_ok(),
      direct.fast_norm_ok(), direct.fast_error_weights_ok(), direct.fused_scale_add_ok(),
      direct.fast_scale_ok(), direct.fused_fixed_point_ok()]
t2 = time.perf_counter()
case = load_case(sys.argv[1])
ds = api.solve_reference(case)
t3 = time.perf_counter()
ds = api.solve_reference(case)
t4 = time.perf_counter()
t5 = time.perf_counter()
write_archive(ds, sys.argv[2], overwrite=True)
t6 = time.perf_counter()
print(json.dumps({"import numpy, pandas, xarray, netCDF4": ta - t0,
                  "import numba": tb - ta,
                  "numba's first use (registries, BLAS check)": tc - tb,
                  "import hertzode (its compiled C callbacks)": t1 - tc,
                  "probe verdicts": t2 - t1,
                  "first solve (numba's cached code loaded)": t3 - t2,
                  "second solve (integration and Dataset)": t4 - t3,
                  "archive written": t6 - t5, "all fast paths": all(ok)}))
"""


def timed(cmd: list[str]) -> float:
    t = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    elapsed = time.perf_counter() - t
    if run.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{run.stderr}")
    return elapsed


def median_times(commands: dict[str, list[str]], repeat: int) -> dict[str, float]:
    """Median wall time of each command, the commands interleaved ``repeat`` times."""
    for cmd in commands.values():
        timed(cmd)  # warm (numba's cache, the probe verdicts, the OS's file cache)
    samples: dict[str, list[float]] = {name: [] for name in commands}
    for _ in range(repeat):
        for name, cmd in commands.items():
            samples[name].append(timed(cmd))
    return {name: statistics.median(s) for name, s in samples.items()}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", type=Path, help="also write the tables here")
    a = p.parse_args()
    py = sys.executable
    hz = [py, "-m", "hertzode"]
    tmp = Path(tempfile.mkdtemp(prefix="hertzode-startup-"))
    chain200 = tmp / "mono-200.toml"
    chain200.write_text(PAPER.read_text().replace("count = 20\n", "count = 200\n"))
    out = str(tmp / "out.nc")
    run = [*hz, "run", "-o", out, "--overwrite", "--quiet"]
    # the 200-grain chain's end (collision over), for the peer to integrate to
    subprocess.run([*run, str(chain200)], check=True, capture_output=True)
    import xarray as xr

    with xr.open_dataset(out) as ds:
        end = float(ds.attrs["end_time"])
        hz_error = float(ds.attrs["energy_error"])
    peer_error = {}
    for rtol in ("1e-10", "1e-8"):
        got = subprocess.run([py, str(PEER), "--n", "200", "--end", repr(end), "--rtol", rtol],
                             check=True, capture_output=True, text=True).stdout  # fmt: skip
        peer_error[rtol] = float(got.split("energy_error")[1].split()[0])
    commands = {
        "python -c pass": [py, "-c", "pass"],
        "import numpy": [py, "-c", "import numpy"],
        "import xarray": [py, "-c", "import xarray"],
        "import numba": [py, "-c", "import numba"],
        "import hertzode": [py, "-c", "import hertzode"],
        "hertzode --help": [*hz, "--help"],
        "hertzode run --help": [*hz, "run", "--help"],
        "hertzode run (20 grains, paper)": [*run, str(PAPER)],
        "hertzode run (200 grains)": [*run, str(chain200)],
        "scipy DOP853 script (200 grains, rtol 1e-10)": [
            py, str(PEER), "--n", "200", "--end", repr(end), "--rtol", "1e-10"],
        "scipy DOP853 script (200 grains, rtol 1e-8)": [
            py, str(PEER), "--n", "200", "--end", repr(end), "--rtol", "1e-8"],
    }  # fmt: skip
    whole = median_times(commands, a.repeat)
    no_bytecode = bool(os.environ.get("PYTHONDONTWRITEBYTECODE"))
    print(f"Whole processes, median of {a.repeat} (wall clock, s); {os.cpu_count()} cores"
          + ("; PYTHONDONTWRITEBYTECODE is set: Python compiles every module not already"
             " compiled at each start" if no_bytecode else ""))  # fmt: skip
    for name, t in whole.items():
        print(f"  {name:48s} {t:7.3f}", flush=True)
    ratio = (
        whole["hertzode run (200 grains)"] / whole["scipy DOP853 script (200 grains, rtol 1e-10)"]
    )
    print(f"  200 grains: hertzode / scipy (rtol 1e-10) = {ratio:.3f}; energy errors "
          f"{hz_error:.1e} (hertzode), {peer_error['1e-10']:.1e} (1e-10), "
          f"{peer_error['1e-8']:.1e} (1e-8)")  # fmt: skip
    stage_run = subprocess.run([py, "-c", STAGES, str(PAPER), str(tmp / "stages.nc")],
                               check=True, capture_output=True, text=True)  # fmt: skip
    stages = json.loads(stage_run.stdout)
    print("Stages of one process (the paper's chain, s)")
    for name, t in stages.items():
        print(f"  {name:48s} {t if isinstance(t, bool) else f'{t:7.3f}'}")
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(json.dumps({"whole": whole, "stages": stages, "end_200": end,
                                      "energy_error_200": hz_error,
                                      "peer_energy_error": peer_error, "repeat": a.repeat,
                                      "dont_write_bytecode": no_bytecode,
                                      "cores": os.cpu_count()}, indent=1))  # fmt: skip


if __name__ == "__main__":
    main()
