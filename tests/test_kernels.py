"""The compiled pieces the direct backend puts inside CVODE, against SUNDIALS' own."""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from hertzode import _cvode_direct as direct
from hertzode._nordsieck import Q_FUSED, predict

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
    lib = direct._lib()
    ctx = ctypes.c_void_p()
    assert lib["SUNContext_Create"](0, ctypes.byref(ctx)) == 0
    serial = lib["_libs"]["nvecserial"]
    serial.N_VWrmsNorm_Serial.restype = ctypes.c_double
    serial.N_VWrmsNorm_Serial.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    mine = ctypes.CFUNCTYPE(ctypes.c_double, ctypes.c_void_p, ctypes.c_void_p)(
        direct._wrms_norm_c.address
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


def test_the_checks_behind_the_fast_paths_pass_here():
    """Both self-checks against SUNDIALS (the Nordsieck array found where it is
    expected; the interpolant of a few rows and the fused prediction bit-identical to
    CVODE's) pass with the SUNDIALS scikit-sundae ships, so the fast paths are on."""
    assert direct.local_interp_ok()
    assert direct.fused_prediction_ok()


def test_results_record_the_fast_paths_taken():
    """A result says which fast paths produced it (attribute ``cvode_fast_paths``): all
    three by default, two with Newton (the norm is only replaced under fixed point, so
    that Newton stays bit-identical to scikit-sundae), none through scikit-sundae."""
    from hertzode.params import (
        STEEL,
        Case,
        Chain,
        InitialState,
        OutputOptions,
        ReferenceOptions,
        Wall,
    )
    from hertzode.reference import solve_reference

    def paths(**options):
        case = Case(
            chain=Chain.mono(3, 5e-3, STEEL),
            wall=Wall(material=STEEL),
            initial=InitialState(velocity=0.1),
            reference=ReferenceOptions(**options),
            output=OutputOptions(times=(0.0,)),
        )
        return solve_reference(case).attrs["cvode_fast_paths"]

    default = paths()
    assert "fused Nordsieck prediction up to order 8" in default
    assert "force maxima on five rows" in default
    assert "eight partial sums" in default
    newton = paths(backend="direct", nonlinear_solver="newton")
    assert "fused Nordsieck" in newton and "partial sums" not in newton
    assert paths(backend="sksundae") == "none"
