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


def _three_grains():
    from hertzode.model import build_system
    from hertzode.params import STEEL, Case, Chain, InitialState, Wall

    case = Case(
        chain=Chain.mono(3, 5e-3, STEEL), wall=Wall(material=STEEL), initial=InitialState(0.1)
    )
    return build_system(case)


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

    from hertzode.params import ReferenceOptions
    from hertzode.reference import ReferenceSolverError, integrate_reference

    s = dataclasses.replace(_three_grains(), velocity0=np.full(3, -1e-300), v_ref=1e-300)
    with pytest.raises(ReferenceSolverError) as info:
        integrate_reference(s, ReferenceOptions(backend="direct"), end_time=None)
    message = str(info.value)
    assert "CVode returned flag -27 (cvInitialSetup: tout too close to t0" in message
    assert "What to change:" in message
    captured = capfd.readouterr()
    assert "[ERROR]" not in captured.err and "[ERROR]" not in captured.out
