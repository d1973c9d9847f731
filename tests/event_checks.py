"""Event tables compared as sequences, contact by contact (a test helper).

Two integrators of the same chain may order events of different contacts differently at
round-off ties, and take their steps at other times, so their tables agree contact by
contact, within a time tolerance, not row by row.  :func:`assert_same_events` compares
each contact's sequence of (kind, time) and reports the first difference: the contact,
the position in its sequence, both kinds and both times.  :func:`assert_alternates`
checks one table for consistency: a contact's openings and closings alternate, no two of
them at the same instant, and its force maxima lie where it is closed.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

CLOSE, OPEN, FORCE_MAXIMUM, UNLOAD, RELOAD = 1, 2, 3, 4, 5
KIND = {
    CLOSE: "close", OPEN: "open", FORCE_MAXIMUM: "force maximum", UNLOAD: "unload",
    RELOAD: "reload",
}  # fmt: skip


def event_rows(events) -> list[tuple[float, int, int, int]]:
    """``(time, contact, kind, row)`` of a hertzode Dataset (``event_time``,
    ``event_contact``, ``event_kind``) or of a sequence of ``(time, contact, kind)``
    triples (the oracle's ``events``), in time order (stable: rows at one time keep
    their order); ``row`` is the position in the table given."""
    if hasattr(events, "data_vars"):
        rows = zip(
            events["event_time"].values.tolist(),
            events["event_contact"].values.tolist(),
            events["event_kind"].values.tolist(),
            strict=True,
        )
    else:
        rows = ((t, j, k) for t, j, k in events)
    out = [(float(t), int(j), int(k), i) for i, (t, j, k) in enumerate(rows)]
    return sorted(out, key=lambda r: r[0])


def by_contact(events, kinds: Iterable[int]) -> dict[int, list[tuple[int, float, int]]]:
    """Each contact's ``(kind, time, row)`` sequence, keeping only ``kinds``."""
    keep = set(kinds)
    out: dict[int, list[tuple[int, float, int]]] = {}
    for t, j, k, i in event_rows(events):
        if k in keep:
            out.setdefault(j, []).append((k, t, i))
    return out


def time_tolerance(ds, system, accuracy: float) -> np.ndarray:
    """How far each event of ``ds`` may move when the run's velocities are off by
    ``accuracy`` v0; shape (n_event,), s.

    ``ds`` needs its event states (``[output] event_states``).  An error of
    ``accuracy`` v0 in the velocities, grown over the run, moves positions by about
    ``accuracy v0 t`` and closing speeds by about ``accuracy v0 t / T`` (T the chain's
    time scale) by time t.  An opening or closing is where an overlap crosses 0 at
    closing speed s, so it moves by ``accuracy v0 t / |s|``; a force maximum is where a
    closing speed crosses 0 at closing acceleration a, so it moves by
    ``accuracy v0 (t / T) / |a|``.  Measured on the 100-grain chain of
    ``tests/integrate/test_oracle.py`` (hertzode against the oracle, whose final velocities are
    7.3e-12 v0 apart): every difference is at most 0.13 of this with ``accuracy`` set to
    that 7.3e-12, for both kinds.  An event where s or a vanishes (a grazing contact) is
    ill-conditioned and gets a large tolerance, as it should.  Floor: 16 ulps of t.
    """
    t = ds["event_time"].values
    contact = ds["event_contact"].values.astype(int)
    kind = ds["event_kind"].values
    v = ds["event_velocity"].values  # (event, grain), + away from the wall
    z = ds["event_overlap"].values  # (event, contact)
    rows = np.arange(t.size)
    wall = np.zeros((t.size, 1))
    vpad = np.concatenate([wall, v], axis=1)
    speed = vpad[rows, contact] - vpad[rows, contact + 1]  # closing speed of the contact
    force = system.stiffness * np.where(z > 0, z, 0.0) ** 1.5
    ahead = np.concatenate([force[:, 1:], wall], axis=1)
    acc = np.concatenate([wall, (force - ahead) / system.mass - system.gravity], axis=1)
    rate = acc[rows, contact] - acc[rows, contact + 1]
    with np.errstate(divide="ignore"):
        tol = np.where(
            kind == FORCE_MAXIMUM,
            accuracy * system.v_ref * (t / system.time_scale) / np.abs(rate),
            accuracy * system.v_ref * t / np.abs(speed),
        )
    return np.maximum(tol, 16 * np.spacing(t))


def first_difference(
    a,
    b,
    *,
    tol,
    kinds: Iterable[int] = (CLOSE, OPEN, FORCE_MAXIMUM),
    names: tuple[str, str] = ("a", "b"),
) -> str | None:
    """The first difference between two event tables, in words, or None.

    ``tol`` (s) is one number or one per row of ``a`` (:func:`time_tolerance`); times
    agree when ``|t_a - t_b| <= tol``.  Contacts are looked at in order; within a
    contact, events in time order.
    """
    kinds = tuple(kinds)
    sa, sb = by_contact(a, kinds), by_contact(b, kinds)
    tol = np.broadcast_to(np.asarray(tol, float), (max(len(event_rows(a)), 1),))
    na, nb = names
    for j in sorted(set(sa) | set(sb)):
        ea, eb = sa.get(j, []), sb.get(j, [])
        for i, (x, y) in enumerate(zip(ea, eb, strict=False)):
            (ka, ta, row), (kb, tb, _) = x, y
            if ka != kb or abs(ta - tb) > tol[row]:
                return (
                    f"contact {j}, event {i}: {na} has {KIND[ka]} at {ta!r} s, "
                    f"{nb} has {KIND[kb]} at {tb!r} s (difference {tb - ta:.3g} s, "
                    f"tolerance {tol[row]:.3g} s)"
                )
        if len(ea) != len(eb):
            longer, name, other = (ea, na, nb) if len(ea) > len(eb) else (eb, nb, na)
            k, t, _ = longer[min(len(ea), len(eb))]
            return (
                f"contact {j}: {na} has {len(ea)} events, {nb} has {len(eb)}; the first "
                f"that {other} lacks is {name}'s {KIND[k]} at {t!r} s"
            )
    return None


def assert_same_events(a, b, **kw) -> None:
    """Assert that two event tables agree contact by contact (:func:`first_difference`)."""
    diff = first_difference(a, b, **kw)
    assert diff is None, diff


def time_differences(a, b, kinds: Iterable[int] = (CLOSE, OPEN, FORCE_MAXIMUM)) -> np.ndarray:
    """``|t_a - t_b|`` (s) of matching events, one per row of ``a`` (NaN where a row is
    of another kind or has no partner); call :func:`assert_same_events` first."""
    kinds = tuple(kinds)
    sa, sb = by_contact(a, kinds), by_contact(b, kinds)
    out = np.full(len(event_rows(a)), np.nan)
    for j, ea in sa.items():
        for (_, ta, row), (_, tb, _) in zip(ea, sb.get(j, []), strict=False):
            out[row] = abs(ta - tb)
    return out


def alternation_error(events, initially_closed=None) -> str | None:
    """The first inconsistency of one event table, in words, or None.

    A contact's openings and closings alternate (an opening is never followed by another
    opening, nor a closing by a closing), no opening or closing shares its instant with
    the contact's previous one, and a force maximum is logged only while the contact is
    closed and loaded.  A limited damped contact's unloadings and reloadings alternate
    too, starting with an unloading, only while it is closed.  ``initially_closed``
    (bool per contact, optional) also fixes the first: a contact closed at the start
    opens first.
    """
    state: dict[int, tuple[int, float]] = {}  # contact -> (last open/close kind, time)
    unloaded: set[int] = set()
    for t, j, k, _ in event_rows(events):
        last = state.get(j)
        if last is None and initially_closed is not None:
            last = (CLOSE if initially_closed[j] else OPEN, -np.inf)
        if k == FORCE_MAXIMUM:
            if last is not None and last[0] == OPEN:
                return f"contact {j}: force maximum at {t!r} s while open (opened at {last[1]!r} s)"
            if j in unloaded:
                return f"contact {j}: force maximum at {t!r} s while unloaded"
            continue
        if k in (UNLOAD, RELOAD):
            if last is not None and last[0] == OPEN:
                return f"contact {j}: {KIND[k]} at {t!r} s while open"
            if (k == UNLOAD) == (j in unloaded):
                return f"contact {j}: {KIND[k]} at {t!r} s out of turn"
            (unloaded.add if k == UNLOAD else unloaded.discard)(j)
            continue
        unloaded.discard(j)
        if last is not None:
            if last[0] == k:
                return f"contact {j}: {KIND[k]} at {t!r} s follows a {KIND[k]} at {last[1]!r} s"
            if t <= last[1]:
                return f"contact {j}: {KIND[k]} at {t!r} s at the instant of its {KIND[last[0]]}"
        state[j] = (k, t)
    return None


def assert_alternates(events, initially_closed=None) -> None:
    """Assert :func:`alternation_error` finds nothing."""
    err = alternation_error(events, initially_closed)
    assert err is None, err
