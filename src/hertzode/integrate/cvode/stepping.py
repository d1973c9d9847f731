"""The direct backend's step loop in compiled code: one-step CVode calls, the scan for
contact candidates after each, and the location of force maxima on CVODE's interpolant,
until something needs Python (:func:`advance`)."""

from __future__ import annotations

import numba
import numpy as np

from ...model.contact import hertz_force
from ...model.damping import LAW_LIMIT
from ...model.system import overlaps_and_speeds
from ..events import FORCE_MAXIMUM, rearm, scan_limits, scan_step
from .speed_roots import locate_speed_root
from .sundials import CV_ONE_STEP, CVode, CVodeGetDky, as_voidptr, last_step

__all__ = ["advance", "end_rates", "locate_maxima"]


@numba.njit(cache=True)
def locate_maxima(
    mem, zn, hq, dky_p, dky, t0, y0, t1, y1, nc, cand_contact, cand_root, mass, stiffness,
    closed, armed, v0, g, t_limit, m_t, m_j, m_f, m_n, damping, law, eps_speed, s1,
):  # fmt: skip
    """Locate the force maxima of one step on CVODE's interpolant, in time order.

    The same iteration as the Python driver
    (:func:`~hertzode.integrate.cvode.speed_roots.locate_speed_root`), so the times and
    forces are bit-identical to the scikit-sundae backend's.  Appends the maxima at or
    before ``t_limit`` to the buffers ``m_t`` (s), ``m_j`` (contact) and ``m_f`` (N),
    counted in ``m_n[0]`` (``m_n[1]`` counts the interpolations); returns the CVodeGetDky
    flag (< 0 on failure).  A maximum logged disarms its contact (``armed``), unless it
    came before a bottom of the speed inside the step and the speed ends above
    ``eps_speed`` (``s1``, the step end's closing speeds).

    With ``zn`` (the data addresses of the Nordsieck vectors) not empty, only the
    state components that contact j's rates read are interpolated
    (:func:`~hertzode.integrate.cvode.interpolant.interp_rows`, bit-identical to
    CVodeGetDky): the cost of a maximum does not grow with N.
    """
    mem_p = as_voidptr(np.uint64(mem))
    first = m_n[0]
    q = last_step(mem, hq) if zn.size > 0 else 0
    for c in range(nc):
        j = cand_contact[c]
        flag, t = locate_speed_root(
            zn, mem_p, dky_p, dky, hq[0], q, cand_root[c], j, t0, y0, t1, y1, mass,
            stiffness, closed, v0, g, damping, law, armed[j] != 0, eps_speed, m_n[1:2],
        )  # fmt: skip
        if flag < 0:
            return flag
        if not t <= t_limit:  # (NaN: a turn that makes no maximum)
            continue
        # insert in time order (stable: equal times keep the candidates' order)
        k = m_n[0]
        while k > first and m_t[k - 1] > t:
            m_t[k], m_j[k], m_f[k] = m_t[k - 1], m_j[k - 1], m_f[k - 1]
            k -= 1
        m_t[k], m_j[k], m_f[k] = t, j, hertz_force(stiffness[j], dky[1 + 2 * j])
        m_n[0] += 1
        armed[j] = rearm(cand_root[c], s1[j], eps_speed)
    return 0


@numba.njit(cache=True)
def end_rates(zn, mem_p, dky_p, dky, t, h, n, gravity, r_out):
    """The closing speeds' rates d^2 z_j/dt^2 at the end ``t`` of the last step, m/s^2,
    into ``r_out`` (shape (N,)): the slope of CVODE's interpolant there, zn[1] / h from
    the Nordsieck vectors' data ``zn`` (CVodeGetDky with k = 1 into ``dky`` if ``zn``
    is empty).  Returns CVodeGetDky's flag (0 from zn)."""
    if zn.size > 1:
        d = numba.carray(as_voidptr(zn[1]), 2 * n + 1, dtype=np.float64)
        inv = 1.0 / h
    else:
        flag = CVodeGetDky(mem_p, t, 1, dky_p)
        if flag < 0:
            return flag
        d = dky
        inv = 1.0
    u_prev = d[2] * inv
    r_out[0] = gravity - u_prev
    for j in range(1, n):
        u = d[2 + 2 * j] * inv
        r_out[j] = u_prev - u
        u_prev = u
    return 0


@numba.njit(cache=True)
def _swap_rows(a):
    """Exchange the two rows of a (2, N) array in place."""
    for j in range(a.shape[1]):
        a[0, j], a[1, j] = a[1, j], a[0, j]


@numba.njit(cache=True)
def advance(
    mem, y_nv, tbuf, y, y_start, t_out, t_stop, max_steps, drift_limit, zbuf, sbuf, rbuf,
    closed, armed, velocity0, gravity, eps_open, eps_track, eps_speed, cand_contact, cand_kind,
    cand_root, scan_stiffness, damping, law, out, dky_nv, dky, mass, stiffness, t_limit, m_t,
    m_j, m_f, m_n, zn, hq,
):  # fmt: skip
    """CVODE steps without leaving compiled code, until something needs Python.

    Takes one-step CVode calls until a contact candidate appears in a step
    (:func:`hertzode.integrate.events.scan_step`), the step ends at or past ``t_stop``, a
    velocity component of the state exceeds ``drift_limit`` in size (m/s; ``inf``
    turns the test off), or ``max_steps`` were taken.  With ``m_n[2] = 1``, steps
    whose only candidates are force maxima do not return: the maxima are located here
    (:func:`locate_maxima`, those after ``t_limit`` dropped) into the buffers ``m_t``,
    ``m_j``, ``m_f`` (count ``m_n[0]``), and the loop returns when another step could
    overflow them.

    On return ``y`` (CVODE's own vector) is the state at ``tbuf[1]``, ``y_start``
    the state at ``tbuf[0]`` (the start of the last step), and ``zbuf``/``sbuf``/``rbuf``
    hold the overlaps, closing speeds and their rates at both ends (:func:`end_rates`),
    as the Python driver keeps them.
    ``out`` = (steps taken, candidates, flag, 1 if the flag is CVodeGetDky's else 0).
    ``scan_stiffness``, ``damping`` (shape (N,)) and ``law`` are the contact law's
    (:class:`hertzode.integrate.events.Scan`): the maxima's Newton slopes read the
    damping, and with ``limit`` the scan looks for unloadings and reloadings too
    (:func:`hertzode.integrate.events.scan_limits`).
    """
    mem_p = as_voidptr(mem)
    y_p = as_voidptr(y_nv)
    dky_p = as_voidptr(dky_nv)
    t_p = as_voidptr(np.uint64(tbuf.ctypes.data) + np.uint64(8))
    n = velocity0.size
    compiled_maxima = m_n[2] > 0
    room = m_t.size - n
    steps = 0
    out[1] = 0
    out[2] = 0
    out[3] = 0
    # the rows of zbuf/sbuf take turns holding the start and the end of a step (no
    # copy per step); on return row 0 is the start and row 1 the end, as before
    end = 1
    moved_on = False
    while steps < max_steps:
        moved_on = False
        y_start[:] = y
        tbuf[0] = tbuf[1]
        flag = CVode(mem_p, t_out, y_p, t_p, CV_ONE_STEP)
        if flag < 0:
            out[2] = flag
            moved_on = True  # no step: both rows hold the last end
            break
        steps += 1
        t = tbuf[1]
        start = 1 - end
        overlaps_and_speeds(t, y, velocity0, gravity, zbuf[end], sbuf[end])
        if zn.size > 0:
            last_step(mem, hq)
        flag = end_rates(zn, mem_p, dky_p, dky, t, hq[0], n, gravity, rbuf[end])
        if flag < 0:
            out[2] = flag
            out[3] = 1
            break
        nc = scan_step(
            zbuf[start],
            sbuf[start],
            rbuf[start],
            zbuf[end],
            sbuf[end],
            rbuf[end],
            closed,
            armed,
            eps_open,
            eps_track,
            eps_speed,
            cand_contact,
            cand_kind,
            cand_root,
        )
        if law & LAW_LIMIT:
            nc = scan_limits(
                zbuf[start], sbuf[start], zbuf[end], sbuf[end], closed, scan_stiffness, damping,
                law, eps_track, cand_contact, cand_kind, cand_root, nc,
            )  # fmt: skip
        if nc > 0:
            only_maxima = compiled_maxima
            for c in range(nc):
                if cand_kind[c] != FORCE_MAXIMUM:
                    only_maxima = False
            if not only_maxima:
                out[1] = nc
                break
            flag = locate_maxima(
                mem, zn, hq, dky_p, dky, tbuf[0], y_start, t, y, nc, cand_contact, cand_root,
                mass, stiffness, closed, armed, velocity0, gravity, t_limit, m_t, m_j, m_f, m_n,
                damping, law, eps_speed, sbuf[end],
            )  # fmt: skip
            if flag < 0:
                out[2] = flag
                out[3] = 1  # the failure was CVodeGetDky's
                break
            if m_n[0] > room:
                break  # the driver empties the buffers (and moves the step on)
        if t >= t_stop:
            break
        if drift_limit < np.inf:
            drift = 0.0
            for j in range(n):
                drift = max(drift, abs(y[2 + 2 * j]))
            if drift > drift_limit:
                break
        end = start  # this step's end is the next one's start
        moved_on = True
    if moved_on:
        # the last step ran through (max_steps taken) or CVode failed: both rows hold
        # the last end, as the driver expects of a step moved on
        zbuf[end, :] = zbuf[1 - end]
        sbuf[end, :] = sbuf[1 - end]
        rbuf[end, :] = rbuf[1 - end]
    elif end == 0:
        _swap_rows(zbuf)
        _swap_rows(sbuf)
        _swap_rows(rbuf)
    out[0] = steps
