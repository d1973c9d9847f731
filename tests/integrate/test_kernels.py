"""The compiled pieces the direct backend puts inside CVODE, against SUNDIALS' own."""

from __future__ import annotations

import ctypes
import itertools

import numba
import numpy as np
import pytest

import hertzode.integrate.cvode.direct as direct
from case_factory import steel_chain
from hertzode.integrate.cvode import callbacks, handle, nonlinear, nvector, sundials
from hertzode.integrate.cvode.interpolant import interp_rows
from hertzode.integrate.cvode.nordsieck import Q_FUSED, predict
from hertzode.integrate.cvode.solver import probe_cvode, probe_steps

pytestmark = pytest.mark.skipif(not direct.available(), reason="the direct backend needs SUNDIALS")


def pascal_passes(z, q):
    """CVODE's cvPredict: for k in 1..q, for j in q..k: zn[j-1] += zn[j]."""
    for k in range(1, q + 1):
        for j in range(q, k - 1, -1):
            z[j - 1] += z[j]


@pytest.mark.parametrize("n", [1, 7, 401, 4001])
def test_fused_prediction_is_cvodes_passes_bit_for_bit(n):
    """Every order 1 to 8, components of widely different sizes and signs (as in a
    Nordsieck array, where zn[j] ~ h^j y^(j) / j!), signed zeros among them: the
    one-pass kernel (rows above q padded with -0.0) must give exactly the
    floating-point numbers of CVODE's q (q + 1) / 2 passes, and leave zn[q] alone."""
    rng = np.random.default_rng(n)
    pad = np.full(n, -0.0)
    for q in range(1, Q_FUSED + 1):
        z = rng.standard_normal((q + 1, n)) * 10.0 ** rng.integers(-12, 3, (q + 1, 1))
        z[:, ::5] = 0.0
        z[:, 1::5] = -0.0
        want = z.copy()
        pascal_passes(want, q)
        got = z.copy()
        predict(tuple(got) + (pad,) * (Q_FUSED - q), q, n)
        np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64), err_msg=f"{q=}")
        assert np.array_equal(pad.view(np.uint64), np.full(n, -0.0).view(np.uint64))
        if n > 1:
            assert not np.array_equal(got[0], z[0])  # it did predict


def test_fast_norm_agrees_with_sundials_to_round_off():
    """The weighted RMS norm in eight partial sums is another summation order: it may
    differ from SUNDIALS' one running sum by the round-off of a sum of n positive terms,
    at most about n u = 4.4e-13 relative for n = 4001; typically far less."""
    lib = sundials.lib()
    ctx = ctypes.c_void_p()
    assert lib["SUNContext_Create"](0, ctypes.byref(ctx)) == 0
    serial = lib["libs"]["nvecserial"]
    serial.N_VWrmsNorm_Serial.restype = ctypes.c_double
    serial.N_VWrmsNorm_Serial.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    mine = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p)(
        callbacks.wrms_norm_c.address
    )
    rng = np.random.default_rng(1)
    try:
        for n in (1, 5, 8, 13, 401, 4001):
            x, w = lib["N_VNew_Serial"](n, ctx), lib["N_VNew_Serial"](n, ctx)
            try:
                for v in (x, w):
                    a = np.ctypeslib.as_array(lib["N_VGetArrayPointer_Serial"](v), shape=(n,))
                    a[:] = rng.standard_normal(n) * 10.0 ** rng.integers(-8, 8, n)
                want, got = serial.N_VWrmsNorm_Serial(x, w), mine(x, w)
                assert got == pytest.approx(want, rel=n * 1.2e-16 + 1e-16), n
            finally:
                lib["N_VDestroy_Serial"](x)
                lib["N_VDestroy_Serial"](w)
    finally:
        lib["SUNContext_Free"](ctypes.byref(ctx))


def _serial_vectors(ctx, n, count):
    """``count`` new serial N_Vectors of length n and numpy views of their data."""
    lib = sundials.lib()
    vecs = [lib["N_VNew_Serial"](n, ctx) for _ in range(count)]
    views = [np.ctypeslib.as_array(lib["N_VGetArrayPointer_Serial"](v), shape=(n,)) for v in vecs]
    return vecs, views


def _awkward(rng, n):
    """Values of widely different sizes and both signs, with signed zeros, infinities,
    a NaN and subnormals among them (as many as there is room for)."""
    v = rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)
    special = [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -2.5e-310, 1.0, -1.0]
    k = min(n // 2, len(special))
    v[rng.choice(n, k, replace=False)] = special[:k]
    return v


@pytest.mark.parametrize("n", [1, 3, 200, 2000])
def test_error_weights_are_cvodes_bit_for_bit(n):
    """The one-pass error weights (:func:`~hertzode.integrate.cvode.callbacks.ewt_c`, a
    ``CVEwtFn`` on the parameter block) against SUNDIALS' own cvEwtSet of a solver with
    CVodeSVtolerances: the same weights bit for bit and the same flag, for states with
    zeros, signed zeros, infinities, NaN and subnormals, with every atol > 0 (no test, as
    cvEwtSetSV) and with an atol = 0 (cvEwtSetSV's N_VMin test: -1 when a weight cannot be
    formed)."""
    lib = sundials.lib()
    m = 2 * n + 1
    cvode = lib["libs"]["cvode"]
    cvode.cvEwtSet.restype = ctypes.c_int
    cvode.cvEwtSet.argtypes = [ctypes.c_void_p] * 3
    mine = ctypes.CFUNCTYPE(ctypes.c_int, *[ctypes.c_void_p] * 3)(callbacks.ewt_c.address)
    rng = np.random.default_rng(n)
    ones = np.ones(n)
    flags = set()
    for rtol, zero_atol in itertools.product((1e-12, 0.0, 1.0, 3.7), (False, True)):
        atol = rng.random(m) * 10.0 ** rng.integers(-20, 0, m)
        if zero_atol:
            atol[rng.integers(m)] = 0.0
        params = direct.pack_params(ones, ones, ones, ones, 0.0)
        solvers = [
            direct.DirectCVODE(
                direct.pack_params(ones, ones, ones, ones, 0.0) if plain else params, m,
                method="Adams", rtol=rtol, atol=atol, t0=0.0, y0=np.ones(m),
                fast_error_weights=not plain,
            )
            for plain in (False, True)
        ]  # fmt: skip
        fast, plain = solvers
        (y, w_sd, w_me), (yv, sd, me) = _serial_vectors(fast.ctx, m, 3)
        try:
            assert fast.fast_ewt and not plain.fast_ewt
            assert params[-m:].tolist() == atol.tolist()
            for trial in range(20):
                yv[:] = _awkward(rng, m)
                if trial % 2:  # no failure with atol = 0 where the state is not 0
                    yv[atol == 0.0] = rng.uniform(1.0, 2.0)
                sd[:], me[:] = 7.0, 7.0
                flag = cvode.cvEwtSet(y, w_sd, plain.mem)
                assert mine(y, w_me, params.ctypes.data) == flag, (rtol, zero_atol, trial)
                flags.add(flag)
                if flag == 0:
                    np.testing.assert_array_equal(sd.view(np.uint64), me.view(np.uint64))
                else:
                    assert (me == 7.0).all()  # untouched, as SUNDIALS leaves it
        finally:
            for v in (y, w_sd, w_me):
                lib["N_VDestroy_Serial"](v)
            for cv in solvers:
                cv.close()
    assert flags == {0, -1}


def test_error_weights_need_their_own_tolerance_words():
    """The tolerances the one-pass weights read live in the parameter block: a second
    solver on the same block with other tolerances, or a block without the words,
    keeps SUNDIALS' weights; with the same tolerances both use them."""
    ones = np.ones(3)
    params = direct.pack_params(ones, ones, ones, ones, 0.0)
    assert params.size == 2 + 4 * 3 + 2 + 7 and np.isnan(params[14:]).all()

    def solver(p, rtol=1e-10):
        return direct.DirectCVODE(
            p, 7, method="Adams", rtol=rtol, atol=np.full(7, 1e-14), t0=0.0,
            y0=np.zeros(7), fast_error_weights=True,
        )  # fmt: skip

    solvers = [solver(params), solver(params), solver(params, rtol=1e-9), solver(params[:14])]
    try:
        assert [cv.fast_ewt for cv in solvers] == [True, True, False, False]
        assert params[14] == 1e-10 and params[15] == 0.0
        assert "error weights in one pass" in solvers[0].fast_paths()
        assert "error weights" not in solvers[2].fast_paths()
    finally:
        for cv in solvers:
            cv.close()


def _scale_add_multi(ctx, fused, a, x, ys, in_place):
    """N_VScaleAddMulti(len(a), a, x, Y, Z) of SUNDIALS' core on new serial vectors
    holding ``x`` and ``ys``, x's slot NULL (SUNDIALS' fallback) or, x then a hertzode
    N_Vector, :func:`~hertzode.integrate.cvode.callbacks.scale_add_multi_c` (``fused``); Z is Y or
    new vectors of NaN.  The Z."""
    lib = sundials.lib()
    core = lib["libs"]["core"]
    core.N_VScaleAddMulti.restype = ctypes.c_int
    core.N_VScaleAddMulti.argtypes = [ctypes.c_int, ctypes.c_void_p] + [ctypes.c_void_p] * 3
    nvec, n = len(a), len(x)
    vecs, views = _serial_vectors(ctx, n, 1 + 2 * nvec)
    try:
        for view, value in zip(views, [x, *ys, *[np.full(n, np.nan)] * nvec], strict=True):
            view[:] = value
        x_nv = vecs[0]
        if fused:
            registry = nvector.Registry(4)
            x_nv = registry.new(ctx.value, n, vecs[0])
            views[0] = np.ctypeslib.as_array(lib["N_VGetArrayPointer"](x_nv), shape=(n,))
            views[0][:] = x
            nvector.set_op(x_nv, "ScaleAddMulti", callbacks.scale_add_multi_c.address)
        Y = (ctypes.c_void_p * nvec)(*vecs[1 : 1 + nvec])
        Z = Y if in_place else (ctypes.c_void_p * nvec)(*vecs[1 + nvec :])
        flag = core.N_VScaleAddMulti(nvec, np.ascontiguousarray(a).ctypes.data, x_nv, Y, Z)
        assert flag == 0
        assert np.array_equal(views[0].view(np.uint64), np.asarray(x).view(np.uint64))
        return np.array(views[1 : 1 + nvec] if in_place else views[1 + nvec :])
    finally:
        if x_nv != vecs[0]:
            lib["N_VDestroy"](x_nv)
        for v in vecs:
            lib["N_VDestroy_Serial"](v)


@pytest.mark.parametrize("n", [1, 7, 257, 401, 4001])
def test_scale_add_multi_is_sundials_bit_for_bit(n):
    """The one-pass N_VScaleAddMulti
    (:func:`~hertzode.integrate.cvode.callbacks.scale_add_multi`) against SUNDIALS'
    (the slot NULL: N_VLinearSum vector by vector, Vaxpy with its a = 1 and a = -1
    cases): 1 to 13 vectors, coefficients 1, -1, 0 and others, awkward values, in
    place (Z = Y, as CVODE calls it) and into other vectors."""
    lib = sundials.lib()
    ctx = ctypes.c_void_p()
    assert lib["SUNContext_Create"](0, ctypes.byref(ctx)) == 0
    rng = np.random.default_rng(n)
    try:
        for nvec, in_place in itertools.product((1, 2, 9, 13), (True, False)):
            a = rng.standard_normal(nvec) * 10.0 ** rng.integers(-5, 5, nvec)
            a[: min(nvec, 3)] = [1.0, -1.0, 0.0][: min(nvec, 3)]
            rng.shuffle(a)
            x, ys = _awkward(rng, n), [_awkward(rng, n) for _ in range(nvec)]
            want, got = (_scale_add_multi(ctx, f, a, x, ys, in_place) for f in (False, True))
            np.testing.assert_array_equal(got.view(np.uint64), want.view(np.uint64))
            assert not np.array_equal(got[0], ys[0]) or n == 1
    finally:
        lib["SUNContext_Free"](ctypes.byref(ctx))


@pytest.mark.parametrize("n", [1, 7, 401, 4001])
def test_scale_is_sundials_bit_for_bit(n):
    """N_VScale compiled here (:func:`~hertzode.integrate.cvode.callbacks.scale_c`) against
    N_VScale_Serial: in place and into another vector, c = 1 (a copy), -1, 0 and others,
    awkward values."""
    lib = sundials.lib()
    serial = lib["libs"]["nvecserial"]
    serial.N_VScale_Serial.restype = None
    serial.N_VScale_Serial.argtypes = [ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p]
    mine = ctypes.CFUNCTYPE(None, ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p)(
        callbacks.scale_c.address
    )
    ctx = ctypes.c_void_p()
    assert lib["SUNContext_Create"](0, ctypes.byref(ctx)) == 0
    rng = np.random.default_rng(n)
    vecs, views = _serial_vectors(ctx, n, 2)
    try:
        for c, in_place in itertools.product((1.0, -1.0, 0.0, -0.0, 3.7e-9, -2.5e7), (True, False)):
            x = _awkward(rng, n)
            results = []
            for scale in (serial.N_VScale_Serial, mine):
                views[0][:], views[1][:] = x, np.nan
                scale(c, vecs[0], vecs[0] if in_place else vecs[1])
                results.append(np.array(views[0 if in_place else 1]))
                if not in_place:
                    assert np.array_equal(views[0].view(np.uint64), x.view(np.uint64))
            np.testing.assert_array_equal(results[1].view(np.uint64), results[0].view(np.uint64))
    finally:
        for v in vecs:
            lib["N_VDestroy_Serial"](v)
        lib["SUNContext_Free"](ctypes.byref(ctx))


def test_the_checks_behind_the_fast_paths_pass_here():
    """The self-checks against SUNDIALS (the Nordsieck array found where it is
    expected; the interpolant of a few rows, the fused prediction, the one-pass error
    weights, the one-pass Nordsieck correction and N_VScale bit-identical to CVODE's) pass with
    the SUNDIALS scikit-sundae ships, so the fast paths are on."""
    assert direct.local_interp_ok()
    assert direct.fused_prediction_ok()
    assert direct.fast_error_weights_ok()
    assert direct.fused_scale_add_ok()
    assert direct.fast_scale_ok()
    assert direct.fused_fixed_point_ok()
    assert direct.fast_norm_ok()


def test_the_interpolant_on_a_few_rows_is_cvodegetdky_bit_for_bit():
    """The one Nordsieck kernel both backends interpolate with, on rows lo..hi-1 (the
    five a force maximum reads, one an opening reads, all of them), through the
    solver's table of its vectors' data and through its compiled handle
    (:func:`hertzode.integrate.cvode.handle.interp`, what the clusters engine calls):
    CVodeGetDky's numbers bit for bit at five times inside each of 300 steps (orders 1
    to 12), and the other rows of ``out`` untouched."""
    cv = probe_cvode()
    try:
        n = cv.n_state
        assert cv.handle[handle.H_ZN + cv.zn_data.size - 1] != 0
        t_prev = 0.0
        orders = set()
        for tn in probe_steps(cv):
            q = sundials.last_step(np.uint64(cv.mem.value), cv.hq)
            orders.add(q)
            for frac in (0.0, 0.1, 0.5, 0.93, 1.0):
                t = t_prev + frac * (tn - t_prev)
                assert cv.lib["CVodeGetDky"](cv.mem, t, 0, cv.dky) == 0
                want = cv.dky_view.view(np.uint64)
                for lo, hi in ((0, n), (1, 6), (3, 4), (n - 3, n)):
                    for kernel, table in ((interp_rows, cv.zn_data), (handle.interp, cv.handle)):
                        out = np.full(n, np.nan)
                        kernel(table, t, tn, cv.hq[0], q, lo, hi, out)
                        np.testing.assert_array_equal(out[lo:hi].view(np.uint64), want[lo:hi])
                        assert np.isnan(out[:lo]).all() and np.isnan(out[hi:]).all()
            t_prev = tn
        assert orders >= set(range(1, 13))
    finally:
        cv.close()


def test_the_handle_integrates_a_row_of_the_interpolant():
    """:func:`hertzode.integrate.cvode.handle.row_integral` (how the clusters engine
    moves a cluster's last grain) against 8-point Gauss-Legendre quadrature of
    CVodeGetDky over the same part of the step: exact for the interpolant's degree
    q <= 12 < 16, so the two differ by round-off only: 1e-14 of the step times the sum
    of the row's Nordsieck terms (which cancel) times 1 + |tn| / h (the nodes' times
    are rounded to tn's ulp; measured: 8e-17 of that), at three ends inside each step
    of orders 1 to 12."""
    cv = probe_cvode()
    x, w = np.polynomial.legendre.leggauss(8)
    try:
        orders = set()
        for k, tn in enumerate(probe_steps(cv)):
            q = sundials.last_step(np.uint64(cv.mem.value), cv.hq)
            h = cv.hq[0]
            orders.add(q)
            if k % 7:
                continue
            for frac in (0.3, 0.8, 1.0):
                t = (tn - h) + frac * h
                for row in (2, 4, 6):
                    nodes = (tn - h) + 0.5 * (t - (tn - h)) * (x + 1.0)
                    values = [cv.interp(s)[row] for s in nodes]
                    want = 0.5 * (t - (tn - h)) * float(np.dot(w, values))
                    got = handle.row_integral(cv.handle, row, t, tn, h, q)
                    zn = [(ctypes.c_double * (row + 1)).from_address(int(a))[row]
                          for a in cv.zn_data[: q + 1]]  # fmt: skip
                    scale = h * sum(abs(z) for z in zn)  # (the sum cancels)
                    # the quadrature's nodes carry time round-off: eps |tn| / h in s
                    tol = 1e-14 * scale * (1.0 + abs(tn) / h)
                    assert abs(got - want) <= tol + 1e-300, (q, row, frac)
        assert orders >= set(range(1, 13))
    finally:
        cv.close()


@pytest.mark.parametrize(
    "check",
    [
        "fast_error_weights_ok",
        "fused_scale_add_ok",
        "fast_scale_ok",
        "fused_fixed_point_ok",
        "fast_norm_ok",
    ],
)
def test_the_checks_fail_on_a_kernel_off_by_one_bit(monkeypatch, check):
    """The probe comparison would notice a kernel that is off in the last bit: with
    SUNDIALS' error weights times (1 + 2^-52), or its Nordsieck correction with the
    same factor on the increment, or N_VScale so, the check returns False (the fast path
    stays off)."""
    import numba
    from numba import types

    if check == "fast_error_weights_ok":

        @numba.cfunc(types.intc(types.voidptr, types.voidptr, types.voidptr))
        def bad(y_nv, w_nv, user):
            n = int(numba.carray(user, 1, dtype=np.float64)[0])
            m, at = 2 * n + 1, 2 + 4 * n
            p = numba.carray(user, at + 2 + m, dtype=np.float64)
            y = numba.carray(sundials.nvector_data(y_nv), m, dtype=np.float64)
            w = numba.carray(sundials.nvector_data(w_nv), m, dtype=np.float64)
            for i in range(m):
                w[i] = (1.0 / (p[at] * abs(y[i]) + p[at + 2 + i])) * (1.0 + 2.0**-52)
            return 0

        monkeypatch.setattr(callbacks, "ewt_c", bad)
    elif check == "fast_scale_ok":

        @numba.cfunc(types.void(types.double, types.voidptr, types.voidptr))
        def bad(c, x_nv, z_nv):
            n = numba.carray(
                direct.as_voidptr(numba.carray(x_nv, 1, dtype=np.uint64)[0]), 1, dtype=np.int32
            )[0]
            x = numba.carray(sundials.nvector_data(x_nv), n, dtype=np.float64)
            z = numba.carray(sundials.nvector_data(z_nv), n, dtype=np.float64)
            for i in range(n):
                z[i] = (c * x[i]) * (1.0 + 2.0**-52)

        monkeypatch.setattr(callbacks, "scale_c", bad)
    elif check == "fast_norm_ok":
        good = callbacks.wrms_norm_c.ctypes

        @numba.cfunc(types.double(types.voidptr, types.voidptr))
        def bad(x_nv, w_nv):
            return good(x_nv, w_nv) * (1.0 + 2.0**-52)

        monkeypatch.setattr(callbacks, "wrms_norm_c", bad)
    elif check == "fused_fixed_point_ok":
        # hertzode's fixed-point solve, then its correction times (1 + 2^-52)
        good = np.uint64(nonlinear.SOLVE_C.address)

        @numba.cfunc(nonlinear.SOLVE_SIG)
        def bad(nls, y0, ycor_nv, w_nv, tol, call_setup, mem):
            flag = nonlinear.call_solve(good, nls, y0, ycor_nv, w_nv, tol, call_setup, mem)
            n = sundials.nvector_length(ycor_nv)
            ycor = numba.carray(sundials.nvector_data(ycor_nv), n, dtype=np.float64)
            for i in range(n):
                ycor[i] *= 1.0 + 2.0**-52
            return flag

        monkeypatch.setattr(nonlinear, "SOLVE_C", bad)
    else:

        @numba.cfunc(
            types.intc(types.intc, types.voidptr, types.voidptr, types.voidptr, types.voidptr)
        )
        def bad(nvec, a_p, x_nv, y_p, z_p):
            ys = numba.carray(y_p, nvec, dtype=np.uint64)
            a = numba.carray(a_p, nvec, dtype=np.float64)
            n = numba.carray(
                direct.as_voidptr(numba.carray(x_nv, 1, dtype=np.uint64)[0]), 1, dtype=np.int32
            )[0]
            x = numba.carray(sundials.nvector_data(x_nv), n, dtype=np.float64)
            for i in range(nvec):
                y_nv = direct.as_voidptr(ys[i])
                y = numba.carray(sundials.nvector_data(y_nv), n, dtype=np.float64)
                for j in range(n):
                    y[j] += (a[i] * x[j]) * (1.0 + 2.0**-52)
            return 0

        monkeypatch.setattr(callbacks, "scale_add_multi_c", bad)
    assert not getattr(direct, check).__wrapped__()


def test_results_record_the_fast_paths_taken():
    """A result says which fast paths produced it (attribute ``cvode_fast_paths``): all
    seven by default, five with Newton (the norm and the fixed-point iteration are only
    replaced under fixed point, so that Newton stays bit-identical to scikit-sundae),
    none through scikit-sundae."""
    from hertzode.api import solve_reference
    from hertzode.model.params import OutputOptions, ReferenceOptions

    def paths(**options):
        case = steel_chain(
            3, reference=ReferenceOptions(**options), output=OutputOptions(times=(0.0,))
        )
        return solve_reference(case).attrs["cvode_fast_paths"]

    default = paths()
    assert "fused Nordsieck prediction up to order 8" in default
    assert "force maxima on five rows" in default
    assert "eight partial sums" in default
    assert "error weights in one pass" in default
    assert "Nordsieck correction in one pass" in default
    assert "N_VScale compiled here" in default
    assert "fixed-point iteration in two passes" in default
    newton = paths(backend="direct", nonlinear_solver="newton")
    assert "fused Nordsieck" in newton and "partial sums" not in newton
    assert "fixed-point iteration" not in newton
    assert "error weights in one pass" in newton and "correction in one pass" in newton
    assert paths(backend="sksundae") == "none"


def _three_grains():
    from hertzode.model import build_system

    return build_system(steel_chain(3))


def test_sundials_errors_are_recorded_not_printed(capfd):
    """SUNDIALS' own handler printed ``[ERROR][rank 0][.../cvode.c:2039]...`` on stderr;
    the direct backend records the message and names it in the exception instead."""
    from hertzode.model import initial_closed

    s = _three_grains()
    params = direct.pack_params(s.mass, s.stiffness, initial_closed(s), s.velocity0, s.gravity)
    cv = direct.DirectCVODE(
        params, s.n_state, method="Adams", rtol=1e-10, atol=np.full(s.n_state, 1e-20),
        t0=0.0, y0=np.zeros(s.n_state),
    )  # fmt: skip
    try:
        with pytest.raises(RuntimeError, match=r"CVodeGetDky failed with flag -25 .*Illegal value"):
            cv.interp(1.0)  # outside the (empty) last step
    finally:
        cv.close()
    captured = capfd.readouterr()
    assert "[ERROR]" not in captured.err and "[ERROR]" not in captured.out


def test_cvode_failure_names_sundials_message_and_what_to_change(capfd):
    """A system that bypassed Case's checks (v0 = 1e-300: its time scale is 0, every
    output time 'too close' to t = 0) fails in CVODE with its reason in the message."""
    import dataclasses

    from hertzode.integrate.reference import ReferenceSolverError, integrate_reference
    from hertzode.model.params import ReferenceOptions

    s = dataclasses.replace(_three_grains(), velocity0=np.full(3, -1e-300), v_ref=1e-300)
    with pytest.raises(ReferenceSolverError) as info:
        integrate_reference(s, ReferenceOptions(backend="direct"), end_time=None)
    message = str(info.value)
    assert "CVode returned flag -27 (cvInitialSetup: tout too close to t0" in message
    assert "What to change:" in message
    captured = capfd.readouterr()
    assert "[ERROR]" not in captured.err and "[ERROR]" not in captured.out


def test_sundials_warnings_go_to_stderr(capfd):
    """A step below the resolution of the time makes CVODE warn (``t + h = t``): on
    stderr, never on stdout, which is a command's data."""
    ones = np.ones(3)
    cv = direct.DirectCVODE(
        direct.pack_params(ones, ones, ones, ones, 0.0), 7, method="Adams", rtol=1e-10,
        atol=np.full(7, 1e-14), t0=1e10, y0=np.zeros(7),
    )  # fmt: skip
    cvode = sundials.lib()["libs"]["cvode"]
    cvode.CVodeSetInitStep.argtypes = [ctypes.c_void_p, ctypes.c_double]
    cvode.CVode.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_void_p,
                            ctypes.POINTER(ctypes.c_double), ctypes.c_int]  # fmt: skip
    try:
        cvode.CVodeSetInitStep(cv.mem, 1e-12)  # ulp(1e10) is 1.9e-6
        t = ctypes.c_double()
        cvode.CVode(cv.mem, 2e10, cv.y, ctypes.byref(t), sundials.CV_ONE_STEP)
    finally:
        cv.close()
    out, err = capfd.readouterr()
    assert "t + h = t" in err
    assert "t + h = t" not in out and "WARNING" not in out


@numba.cfunc(
    numba.types.intc(numba.types.double, numba.types.voidptr, numba.types.voidptr,
                     numba.types.voidptr), cache=True,
)  # fmt: skip
def _oscillator_rhs_c(t, y_nv, yp_nv, user):
    """z'' = -w^2 z in the one-grain layout (dz/dt = -u, du/dt = w^2 z), w^2 read from
    the word after the parameter block's (an extended block)."""
    p = numba.carray(user, 12, dtype=np.float64)
    y = numba.carray(sundials.nvector_data(y_nv), 3, dtype=np.float64)
    yp = numba.carray(sundials.nvector_data(yp_nv), 3, dtype=np.float64)
    yp[0] = 0.0
    yp[1] = -y[2]
    yp[2] = p[11] * y[1]
    return 0


def test_a_solver_takes_another_right_hand_side():
    """``DirectCVODE(rhs=...)`` integrates the cfunc it is given, on a parameter block
    extended after its words: a harmonic oscillator z'' = -w^2 z (w^2 in the extension)
    against z0 cos(w t), u = z0 w sin(w t) over 1.6 periods.  Tolerance: CVODE at rtol
    1e-12 (atol 1e-16 of a unit amplitude) keeps the global error of ~150 steps below
    1e-9; the chain's own right-hand side on the same block would give du/dt = 0 (no
    force on an open contact) and miss by ~1."""
    w = 3.0
    ones = np.ones(1)
    params = np.concatenate([direct.pack_params(ones, ones, np.zeros(1), np.zeros(1), 0.0),
                             [w * w]])  # fmt: skip
    assert params.size == 12
    cv = direct.DirectCVODE(
        params, 3, method="Adams", rtol=1e-12, atol=np.full(3, 1e-16), t0=0.0,
        y0=np.array([0.0, 1.0, 0.0]), nonlinear_solver="fixedpoint", rhs=_oscillator_rhs_c,
    )  # fmt: skip
    try:
        tbuf, hq = np.zeros(2), np.zeros(2)
        t_end = 1.6 * 2 * np.pi / w
        q = 0
        while tbuf[0] < t_end:
            flag, q = handle.step(cv.handle, 10.0, tbuf, hq)
            assert flag >= 0
        y = np.zeros(3)
        handle.interp(cv.handle, t_end, tbuf[0], hq[0], q, 0, 3, y)
    finally:
        cv.close()
    assert abs(y[1] - np.cos(w * t_end)) < 1e-9
    assert abs(y[2] - w * np.sin(w * t_end)) < 1e-9
