"""Check an archive: its checksums, then a re-run of the case it embeds.

``hertzode verify FILE.nc`` calls :func:`audit_archive`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import xarray as xr

from ..api import solve
from ..io.archive import input_hash, open_archive, read_checksums
from ..io.cases import case_from_json
from ..io.dataset import variable_attrs
from ..model.params import OutputOptions

#: Global attributes that the case determines: a re-run must give them again.
DERIVED_ATTRS = (
    "method",
    "n_grains",
    "k0",
    "k_grain",
    "k0_over_kg",
    "gravity",
    "initial_energy",
    "length_scale",
    "time_scale",
    "force_scale",
    "rtol",
    "dt",
    "cvode_method",
    "cvode_max_order",
    "cvode_nonlinear_solver",
)
# (CVODE's own tolerances, cvode_rtol and cvode_atol_*, are hertzode's rule applied to
# rtol: another version may apply another rule without the archive being wrong; the
# re-run's bound uses the case's rtol anyway)

__all__ = ["AuditReport", "audit_archive", "case_from_archive"]


@dataclass
class AuditReport:
    """Outcome of :func:`audit_archive`: one line per check."""

    path: Path
    lines: list[tuple[bool, str]] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True if every check passed."""
        return all(ok for ok, _ in self.lines)

    def add(self, ok: bool, text: str) -> None:
        self.lines.append((bool(ok), text))

    def add_problems(self, problems: list[str], ok_text: str, failed: str, sep: str) -> None:
        """One check: passed (``ok_text``) if there are no ``problems``, else failed with
        ``failed`` and the problems joined by ``sep``."""
        self.add(not problems, ok_text if not problems else failed + sep.join(problems))

    def __str__(self) -> str:
        body = "\n".join(f"{'ok  ' if ok else 'FAIL'}  {text}" for ok, text in self.lines)
        verdict = "passed" if self.ok else "FAILED"
        return f"{self.path}: verification {verdict}\n{body}"


def case_from_archive(ds: xr.Dataset):
    """Rebuild the :class:`~hertzode.model.params.Case` a result was computed from."""
    if "case_json" not in ds.attrs:
        raise ValueError("the file does not record its case (no `case_json` attribute)")
    return case_from_json(ds.attrs["case_json"], ds.attrs.get("case_toml", ""))


def pin_solver(case, ds: xr.Dataset):
    """``case`` with the solver settings it left to hertzode pinned to the run's.

    ``nonlinear_solver = "auto"`` and an unset ``max_order`` take what the run used
    (attributes ``cvode_nonlinear_solver`` and ``cvode_max_order``), so that a re-run
    takes the same steps wherever it runs; files that predate these attributes were made
    with Newton and the largest order.
    """
    if ds.attrs.get("method", "reference") != "reference":
        return case
    ref = case.reference
    solver = ds.attrs.get("cvode_nonlinear_solver", "newton")
    order = int(ds.attrs.get("cvode_max_order", 12 if ref.method == "Adams" else 5))
    pinned = {}
    if ref.nonlinear_solver == "auto" and solver in ("newton", "fixedpoint"):
        pinned["nonlinear_solver"] = solver
    if ref.max_order is None:
        pinned["max_order"] = order
    return case.replace(reference=dataclasses.replace(ref, **pinned)) if pinned else case


def _error_estimate(ds: xr.Dataset, name: str) -> np.ndarray | None:
    """The stored error estimate of variable ``name`` (CF ``ancillary_variables``)."""
    for anc in str(ds[name].attrs.get("ancillary_variables", "")).split():
        if anc in ds and ds[anc].shape == ds[name].shape:
            return np.abs(ds[anc].values)
    return None


def _compare(report: AuditReport, ds, new, name: str, scale: float, rtol: float) -> None:
    a, b = ds[name].values, new[name].values
    if a.shape != b.shape:
        report.add(False, f"{name}: shape {a.shape} stored, {b.shape} re-run")
        return
    if a.size == 0:
        report.add(True, f"{name}: empty")
        return
    diff = np.abs(a - b)
    est = _error_estimate(ds, name)
    # without a stored estimate: 100 rtol of the quantity's scale (the reference's
    # global error is measured at 0.1 to 3 rtol on single collisions, more on long runs
    # that amplify errors)
    bound = 2.0 * est + 1e-3 * rtol * scale if est is not None else 100.0 * rtol * scale
    ok = bool(np.all(diff <= bound))
    src = "stored error estimate" if est is not None else f"100 rtol x {scale:.3g}"
    report.add(
        ok, f"{name}: largest difference {diff.max():.3e}, bound {np.max(bound):.3e} ({src})"
    )


def _check_metadata(report: AuditReport, ds: xr.Dataset) -> None:
    """The hash of the inputs and the units of the standard variables."""
    stored = ds.attrs.get("input_sha256")
    if stored is not None:
        ok = stored == input_hash(ds.attrs)
        report.add(
            ok,
            "input_sha256 matches the recorded case"
            if ok
            else "input_sha256 does not match the recorded case, method or dt: the "
            "inputs were changed after the run",
        )
    wrong = []
    for name in ds.variables:
        try:
            expected = variable_attrs(str(name))["units"]
        except KeyError:
            continue
        got = ds[name].attrs.get("units")
        if got != expected:
            wrong.append(f"`{name}` in {got!r} (hertzode writes {expected!r})")
    report.add_problems(
        wrong, "units of the standard variables are hertzode's", "units changed: ", ", "
    )


def _check_derived(report: AuditReport, ds: xr.Dataset, new: xr.Dataset) -> None:
    """Global attributes that follow from the case, stored against re-computed."""
    wrong = []
    for key in DERIVED_ATTRS:
        a, b = ds.attrs.get(key), new.attrs.get(key)
        a, b = (v.item() if isinstance(v, np.generic) else v for v in (a, b))
        if a is None and b is None:
            continue
        try:
            same = np.isclose(float(a), float(b), rtol=1e-12, atol=0.0)
        except (TypeError, ValueError):
            same = str(a) == str(b)
        if not same:
            wrong.append(f"{key} = {a!r} stored, {b!r} from the case")
    report.add_problems(
        wrong,
        "attributes derived from the case agree",
        "attributes disagree with the case: ",
        "; ",
    )


def audit_archive(path: str | Path, *, rerun: bool = True) -> AuditReport:
    """Verify an archive.

    1. Every variable's stored SHA-256 checksum against its values (catches any changed
       value); a variable without a checksum fails.
    2. ``input_sha256`` against the recorded case, method and step, and the units of the
       standard variables against hertzode's.
    3. With ``rerun``: the embedded case is solved again (same method, same sample
       times, and for a run cut short the same end) and the final velocities, event
       times and sampled wall force are compared within the stored error estimates
       (``ancillary_variables``), or within 100 rtol of their scale without them (rtol
       from the recorded case); the attributes that follow from the case
       (:data:`DERIVED_ATTRS`: stiffnesses, scales, tolerances) must come out the same.

    A partial run (``complete = 0``) is re-run to the same end and says so.

    Returns
    -------
    AuditReport

    Raises
    ------
    ArchiveError
        If the file cannot be read or is not a hertzode result (a comparison report, a
        sweep summary and the paper's tables are not).
    """
    path = Path(path)
    report = AuditReport(path)
    ds = open_archive(path)
    sums = read_checksums(path)
    bad = [n for n, (stored, new) in sums.items() if stored != new]
    for name in bad:
        stored, new = sums[name]
        what = (
            "has no checksum"
            if not stored
            else f"checksum {new[:16]}... != stored {stored[:16]}..."
        )
        report.add(False, f"variable `{name}` {what}: its values were changed")
    if not bad:
        report.add(True, f"checksums of all {len(sums)} variables match")
    _check_metadata(report, ds)
    complete = int(ds.attrs.get("complete", 1))
    if not complete:
        report.add(
            True,
            f"a partial run (complete = 0): it stops at t = {float(ds.attrs['end_time'])!r} s, "
            "before the collision's end",
        )
    if not rerun:
        return report
    method = ds.attrs.get("method", "reference")
    if method not in ("reference", "verlet"):
        report.add(
            True,
            f"no re-run: method {method!r} was computed outside hertzode "
            "(compare it with `hertzode compare CASE --against FILE`)",
        )
        return report
    try:
        case = pin_solver(case_from_archive(ds), ds)
    except ValueError as err:
        report.add(False, f"no re-run: {err}")
        return report
    case = case.replace(
        output=OutputOptions(
            times=tuple(ds["time"].values.tolist()), event_states=case.output.event_states
        )
        if ds.sizes.get("time", 0)
        else case.output,
        end_time=case.end_time if complete else float(ds.attrs["end_time"]),
    )
    new = solve(case, method=method, dt=ds.attrs.get("dt"))
    _check_derived(report, ds, new)
    # the tolerance the case asked for, not the stored attribute (which could be edited)
    rtol = float(case.reference.rtol)
    v_scale = float(np.max(np.abs(ds["final_velocity"].values))) or 1.0
    f_scale = float(ds.attrs.get("force_scale", 1.0))
    t_scale = float(ds.attrs.get("end_time", 1.0))
    _compare(report, ds, new, "final_velocity", v_scale, rtol)
    if ds.sizes["event"] == new.sizes["event"]:
        _compare(report, ds, new, "event_time", t_scale, rtol)
        same = np.array_equal(ds["event_kind"].values, new["event_kind"].values) and (
            np.array_equal(ds["event_contact"].values, new["event_contact"].values)
        )
        report.add(same, "event kinds and contacts " + ("agree" if same else "differ"))
    else:
        report.add(False, f"{ds.sizes['event']} events stored, {new.sizes['event']} re-run")
    _compare(report, ds, new, "wall_force", f_scale, rtol)
    return report
