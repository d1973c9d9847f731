"""Every validation rule of the configuration (hertzode.model.params), and the pair stiffness.

Each error case names the field and the offending value in its ``match``: a message that
does not say *what* is wrong and *with which value* is a bug too.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from case_factory import D
from case_factory import steel_chain as case
from hertzode.model import build_system
from hertzode.model.params import (
    STEEL,
    Case,
    Chain,
    Grain,
    InitialState,
    Material,
    OutputOptions,
    ReferenceOptions,
    Wall,
)

NAN, INF = math.nan, math.inf


def names(field: str, value=None, *, then: str = "") -> str:
    """A regex: the message names ``field`` (in backticks) and ``got <repr(value)>``.

    The value must end there (no further digits), so ``got 0`` does not match ``got 0.5``.
    """
    pattern = re.escape(f"`{field}`")
    if value is not None:
        pattern += ".*" + re.escape(f"got {value!r}") + r"(?![\d.e])"
    if then:
        pattern += ".*" + re.escape(then)
    return pattern


def grain(**changes) -> Grain:
    kw = {"mass": 5e-4, "radius": 2.5e-3, "youngs_modulus": 200e9, "poisson_ratio": 0.28}
    kw.update(changes)
    return Grain(**kw)


def material(**changes) -> Material:
    kw = {"density": 7.9e3, "youngs_modulus": 200e9, "poisson_ratio": 0.28}
    kw.update(changes)
    return Material(**kw)


def chain3() -> Chain:
    return Chain.mono(3, D, STEEL)


# (id, callable that must raise ValueError, regex the message must match)
BAD = [
    # --- positive, finite quantities: mass, radius, modulus, density, diameter, speed
    *[
        (f"grain-mass-{v!r}", lambda v=v: grain(mass=v), names("mass", v))
        for v in (0.0, -1e-3, NAN, INF)
    ],
    *[
        (f"grain-radius-{v!r}", lambda v=v: grain(radius=v), names("radius", v))
        for v in (0.0, -2.5e-3, NAN, INF)
    ],
    *[
        (
            f"grain-modulus-{v!r}",
            lambda v=v: grain(youngs_modulus=v),
            names("youngs_modulus", v),
        )
        for v in (0.0, -200e9, NAN, INF)
    ],
    *[
        (
            f"material-modulus-{v!r}",
            lambda v=v: material(youngs_modulus=v),
            names("youngs_modulus", v),
        )
        for v in (0.0, -1.0, NAN, INF)
    ],
    *[
        (f"material-density-{v!r}", lambda v=v: material(density=v), names("density", v))
        for v in (0.0, -7.9e3, NAN, INF)
    ],
    *[
        (f"sphere-diameter-{v!r}", lambda v=v: Grain.sphere(v, STEEL), names("diameter", v))
        for v in (0.0, -D, NAN, INF)
    ],
    *[
        (f"mono-diameter-{v!r}", lambda v=v: Chain.mono(3, v, STEEL), names("diameter", v))
        for v in (0.0, -D, NAN, INF)
    ],
    *[
        (f"speed-{v!r}", lambda v=v: InitialState(velocity=v), names("velocity", v))
        for v in (0.0, -0.1, NAN, INF)
    ],
    *[
        (
            f"speed-grain-2-{v!r}",
            lambda v=v: InitialState(velocity=(0.1, v, 0.1)),
            re.escape("`velocity` of grain 2") + ".*" + re.escape(f"got {v!r}"),
        )
        for v in (NAN, INF, "fast")
    ],
    (
        "speed-grain-2-names-grain",
        lambda: InitialState(velocity=[0.1, NAN, 0.1]),
        re.escape("`velocity` of grain 2 must be finite, got nan"),
    ),
    (
        # per grain, 0 (at rest) and < 0 (moving away) are allowed, but not all 0
        # unless the grains fall under gravity
        "speed-all-grains-at-rest",
        lambda: Case(chain3(), Wall(rigid=True), InitialState(velocity=[0.0, 0.0, 0.0])),
        re.escape("`velocity` must be nonzero for at least one grain") + ".* without gravity",
    ),
    (
        "speed-all-at-rest-under-gravity-touching",
        lambda: Case(
            chain3(),
            Wall(rigid=True),
            InitialState(velocity=[0.0, 0.0, 0.0]),
            gravity=9.81,
            end_time=1e-3,
        ),
        r"and no gap to fall through",
    ),
    (
        "impurity-mass-ratio-negative",
        lambda: chain3().with_impurity(2, mass_ratio=-0.5),
        names("mass_ratio", -0.5),
    ),
    (
        "impurity-mass-nan",
        lambda: chain3().with_impurity(2, mass=NAN),
        names("mass", NAN),
    ),
    (
        "wall-stiffness-negative",
        lambda: Wall(stiffness=-1e9),
        names("stiffness", -1e9),
    ),
    # --- Poisson ratio in the open interval (-1, 0.5)
    *[
        (
            f"poisson-{where}-{v!r}",
            fn,
            names("poisson_ratio", v),
        )
        for v in (0.5, -1.0, 0.7, NAN)
        for where, fn in (
            ("material", lambda v=v: material(poisson_ratio=v)),
            ("grain", lambda v=v: grain(poisson_ratio=v)),
            ("impurity", lambda v=v: chain3().with_impurity(2, poisson_ratio=v)),
        )
    ],
    # --- impurity position and mass
    *[
        (
            f"impurity-position-{p!r}",
            lambda p=p: chain3().with_impurity(p, mass_ratio=2.0),
            names("position", p),
        )
        for p in (0, 4, 2.5, -1)
    ],
    (
        "impurity-mass-and-mass-ratio",
        lambda: chain3().with_impurity(2, mass=1e-3, mass_ratio=2.0),
        r"position 2.*`mass`.*`mass_ratio`.*not both",
    ),
    # --- gaps and overlaps
    (
        "gap-negative-points-to-overlap",
        lambda: InitialState(velocity=0.1, gap=-1e-6),
        names("gap", -1e-6, then="`overlap`"),
    ),
    (
        "gap-list-negative-points-to-overlap",
        lambda: InitialState(velocity=0.1, gap=(0.0, -1e-6)),
        re.escape("`gap` between grains 2 and 3") + ".*got -1e-06.*`overlap`",
    ),
    (
        "wall-gap-negative-points-to-wall-overlap",
        lambda: InitialState(velocity=0.1, wall_gap=-1e-6),
        names("wall_gap", -1e-6, then="`wall_overlap`"),
    ),
    ("gap-nan", lambda: InitialState(velocity=0.1, gap=NAN), names("gap", NAN)),
    (
        "overlap-negative",
        lambda: InitialState(velocity=0.1, overlap=-1e-7),
        names("overlap", -1e-7),
    ),
    (
        "gap-and-overlap",
        lambda: InitialState(velocity=0.1, gap=1e-6, overlap=1e-7),
        r"`gap`.*`overlap`.*not both",
    ),
    (
        "gap-list-and-overlap",
        lambda: InitialState(velocity=0.1, gap=(0.0, 1e-6), overlap=1e-7),
        r"`gap`.*`overlap`.*not both",
    ),
    (
        "wall-gap-and-wall-overlap",
        lambda: InitialState(velocity=0.1, wall_gap=1e-6, wall_overlap=1e-7),
        r"`wall_gap`.*`wall_overlap`.*not both",
    ),
    # --- the wall: exactly one way
    (
        "wall-stiffness-and-rigid",
        lambda: Wall(stiffness=1e9, rigid=True),
        r"exactly one way.*got `stiffness` and `rigid`",
    ),
    (
        "wall-material-and-rigid",
        lambda: Wall(material=STEEL, rigid=True),
        r"exactly one way.*got `material` and `rigid`",
    ),
    ("wall-none", lambda: Wall(), r"exactly one way.*got none"),
    ("wall-rigid-false-only", lambda: Wall(rigid=False), r"exactly one way.*got none"),
    # --- the chain
    ("chain-empty", lambda: Chain(()), r"`grains`.*empty chain"),
    ("chain-mono-0", lambda: Chain.mono(0, D, STEEL), names("count", 0)),
    ("chain-mono-negative", lambda: Chain.mono(-3, D, STEEL), names("count", -3)),
    ("chain-mono-float", lambda: Chain.mono(2.0, D, STEEL), names("count", 2.0)),
    # --- reference options
    *[
        (f"rtol-{r!r}", lambda r=r: ReferenceOptions(rtol=r), names("rtol", r))
        for r in (1e-14, 9.9e-14, 1.1e-3, 1e-2, 0.0, -1e-12, NAN, INF)
    ],
    ("rtol-range-stated", lambda: ReferenceOptions(rtol=1e-2), re.escape("[1e-13, 1e-3]")),
    (
        "nonlinear-solver-unknown",
        lambda: ReferenceOptions(nonlinear_solver="anderson"),
        names("nonlinear_solver", "anderson"),
    ),
    (
        "fixedpoint-on-sksundae",
        lambda: ReferenceOptions(nonlinear_solver="fixedpoint", backend="sksundae"),
        r"`nonlinear_solver` must be 'newton' or 'auto' with backend 'sksundae', got "
        r"'fixedpoint' \(scikit-sundae offers Newton only\)",
    ),
    *[
        (f"max-order-{m!r}", lambda m=m: ReferenceOptions(max_order=m), names("max_order", m))
        for m in (0, 13, -1, 8.0, True)
    ],
    (
        "max-order-bdf",
        lambda: ReferenceOptions(method="BDF", max_order=6),
        r"`max_order` must be an integer in \[1, 5\] for BDF, got 6",
    ),
    # --- output options
    *[
        (f"samples-{s!r}", lambda s=s: OutputOptions(samples=s), names("samples", s))
        for s in (1, 0, -5, 2.5)
    ],
    (
        "times-not-increasing",
        lambda: OutputOptions(times=(0.0, 2e-6, 1e-6)),
        r"`times`.*strictly increasing.*2e-06 then 1e-06",
    ),
    (
        "times-repeated",
        lambda: OutputOptions(times=(0.0, 1e-6, 1e-6)),
        r"`times`.*strictly increasing.*1e-06 then 1e-06",
    ),
    ("times-negative", lambda: OutputOptions(times=(-1e-6, 0.0)), r"`times`.*-1e-06"),
    ("times-empty", lambda: OutputOptions(times=()), r"`times`"),
    (
        "samples-and-interval",
        lambda: OutputOptions(samples=10, interval=1e-6),
        r"`samples`.*`interval`.*got `samples` and `interval`",
    ),
    # --- the case as a whole
    (
        "gravity-without-end",
        lambda: case(gravity=9.81),
        names("gravity") + r".*9\.81.*end",
    ),
    ("gravity-negative", lambda: case(gravity=-9.81), names("gravity", -9.81)),
    (
        "velocity-list-too-short",
        lambda: case(3, initial=InitialState(velocity=(0.1, 0.1))),
        r"`velocity`.*3 values.*got 2",
    ),
    (
        "velocity-list-too-long",
        lambda: case(3, initial=InitialState(velocity=(0.1,) * 4)),
        r"`velocity`.*3 values.*got 4",
    ),
    (
        "gap-list-wrong-length",
        lambda: case(3, initial=InitialState(velocity=0.1, gap=(1e-6,))),
        r"`gap`.*2 values.*got 1",
    ),
    (
        "overlap-list-wrong-length",
        lambda: case(3, initial=InitialState(velocity=0.1, overlap=(1e-7,) * 3)),
        r"`overlap`.*2 values.*got 3",
    ),
    (
        "times-beyond-end",
        lambda: case(end_time=1e-6, output=OutputOptions(times=(0.0, 2e-6))),
        r"`times`.*1e-06.*2e-06",
    ),
]


@pytest.mark.parametrize(("make", "match"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_invalid_raises_naming_field_and_value(make, match):
    with pytest.raises(ValueError, match=match):
        make()


# (id, callable that must succeed, check of what it built)
#
# Tolerances: a value given is stored as given (==).  A derived value is compared with
# its closed form written out here, at rel = 1e-14 (a few roundings of double precision:
# the code evaluates the same formula in another order, e.g. rho pi d^3 / 6).
REL = 1e-14
RHO_S, E_S, NU_S = 7.9e3, 200e9, 0.28  # the paper's steel, written out
R_D = D / 2


def plane(e: float, nu: float) -> float:
    """Y = E / (1 - nu^2)."""
    return e / (1.0 - nu**2)


def sphere_mass(rho: float, r: float) -> float:
    """m = rho (4/3) pi R^3."""
    return rho * (4.0 / 3.0) * math.pi * r**3


def hertz_pair(yi: float, yj: float, ri: float, rj: float) -> float:
    """k = (4/3) Yi Yj / (Yi + Yj) sqrt(Ri Rj / (Ri + Rj))."""
    return (4.0 / 3.0) * yi * yj / (yi + yj) * math.sqrt(ri * rj / (ri + rj))


def hertz_flat_wall(y1: float, yw: float, r1: float) -> float:
    """A flat wall is a sphere of infinite radius: sqrt(R*) -> sqrt(R_1)."""
    return (4.0 / 3.0) * y1 * yw / (y1 + yw) * math.sqrt(r1)


def has(obj, **fields) -> None:
    """Each field given comes back unchanged."""
    for name, want in fields.items():
        got = getattr(obj, name)
        assert got == want, f"{type(obj).__name__}.{name} = {got!r}, given {want!r}"
        assert type(got) is type(want), f"{type(obj).__name__}.{name}: {type(got)}"


def check_material(m: Material, rho, e, nu) -> None:
    has(m, density=rho, youngs_modulus=e, poisson_ratio=nu)
    assert m.plane_modulus == pytest.approx(plane(e, nu), rel=REL)


def check_steel_grain(g: Grain) -> None:
    has(g, radius=R_D, youngs_modulus=E_S, poisson_ratio=NU_S)
    assert g.mass == pytest.approx(sphere_mass(RHO_S, R_D), rel=REL)
    assert g.plane_modulus == pytest.approx(plane(E_S, NU_S), rel=REL)


def check_masses(chain: Chain, ratios) -> None:
    """Grain i weighs ratios[i] steel spheres of diameter D; radii and moduli stay steel's."""
    m = sphere_mass(RHO_S, R_D)
    assert len(chain) == len(ratios)
    for g, ratio in zip(chain.grains, ratios, strict=True):
        assert g.mass == pytest.approx(ratio * m, rel=REL)
        has(g, radius=R_D, youngs_modulus=E_S, poisson_ratio=NU_S)


def check_wall(wall: Wall, kind: str, k0: float) -> None:
    """``kind`` and the wall stiffness a 3-grain steel chain gets from it."""
    assert wall.kind == kind
    s = build_system(case(3, wall=wall))
    assert s.stiffness[0] == pytest.approx(k0, rel=REL)


def check_system(c: Case, speed=0.1, overlaps=None, k0=None) -> None:
    """A chain of steel spheres of diameter D: masses, stiffnesses (Hertz; a steel wall
    unless ``k0`` is given) and the initial state from the closed forms.  ``speed``:
    one for every grain or one per grain; ``overlaps``: per contact, wall first
    (default none)."""
    s = build_system(c)
    n = len(c.chain)
    y = plane(E_S, NU_S)
    speeds = np.broadcast_to(np.asarray(speed, dtype=float), (n,))
    np.testing.assert_allclose(s.mass, sphere_mass(RHO_S, R_D), rtol=REL)
    np.testing.assert_array_equal(s.radius, R_D)
    wall = hertz_flat_wall(y, y, R_D) if k0 is None else k0
    k = [wall] + [hertz_pair(y, y, R_D, R_D)] * (n - 1)
    np.testing.assert_allclose(s.stiffness, k, rtol=REL)
    assert s.k_grain == pytest.approx(hertz_pair(y, y, R_D, R_D), rel=REL)
    np.testing.assert_array_equal(s.velocity0, -speeds)  # + away from the wall
    np.testing.assert_array_equal(s.overlap0, np.zeros(n) if overlaps is None else overlaps)
    assert s.v_ref == np.abs(speeds).max()
    assert s.gravity == c.gravity


GOOD = [
    ("steel", lambda: material(), lambda m: check_material(m, 7.9e3, 200e9, 0.28)),
    (
        "poisson-just-inside",
        lambda: material(poisson_ratio=0.4999),
        lambda m: check_material(m, 7.9e3, 200e9, 0.4999),
    ),
    (
        "poisson-auxetic",
        lambda: material(poisson_ratio=-0.9),
        lambda m: check_material(m, 7.9e3, 200e9, -0.9),
    ),
    (
        "grain",
        lambda: grain(),
        lambda g: (
            has(g, mass=5e-4, radius=2.5e-3, youngs_modulus=200e9, poisson_ratio=0.28),
            assert_approx(g.plane_modulus, plane(200e9, 0.28)),
        ),
    ),
    (
        "mono-1",
        lambda: Chain.mono(1, D, STEEL),
        lambda c: (check_masses(c, [1.0]), check_steel_grain(c.grains[0])),
    ),
    (
        "impurity-first",
        lambda: chain3().with_impurity(1, mass_ratio=0.5),
        lambda c: check_masses(c, [0.5, 1.0, 1.0]),
    ),
    (
        "impurity-last",
        lambda: chain3().with_impurity(3, mass=1e-3),
        lambda c: (
            check_masses(Chain(c.grains[:2]), [1.0, 1.0]),
            has(c.grains[2], mass=1e-3, radius=R_D, youngs_modulus=E_S, poisson_ratio=NU_S),
        ),
    ),
    (
        "wall-stiffness",
        lambda: Wall(stiffness=7.2e9),
        lambda w: (
            has(w, stiffness=7.2e9, material=None, rigid=False),
            check_wall(w, "stiffness", 7.2e9),
        ),
    ),
    (
        "wall-material",
        lambda: Wall(material=STEEL),
        lambda w: (
            has(w, stiffness=None, material=STEEL, rigid=False),
            check_wall(w, "material", hertz_flat_wall(plane(E_S, NU_S), plane(E_S, NU_S), R_D)),
        ),
    ),
    (
        "wall-rigid",
        lambda: Wall(rigid=True),
        lambda w: (
            has(w, stiffness=None, material=None, rigid=True),
            # the limit Y_wall -> infinity of the flat wall: (4/3) Y_1 sqrt(R_1)
            check_wall(w, "rigid", (4.0 / 3.0) * plane(E_S, NU_S) * math.sqrt(R_D)),
        ),
    ),
    (
        "speed-per-grain",
        lambda: InitialState(velocity=[0.1, 0.2, 0.3]),
        lambda i: (
            has(i, velocity=(0.1, 0.2, 0.3), gap=0.0, wall_gap=0.0, overlap=None),
            check_system(case(3, initial=i), speed=(0.1, 0.2, 0.3)),
        ),
    ),
    (
        "gap-zero-with-overlap",
        lambda: InitialState(velocity=0.1, overlap=(1e-7, 0.0)),
        lambda i: (
            has(i, velocity=0.1, gap=0.0, overlap=(1e-7, 0.0), wall_overlap=0.0),
            check_system(case(3, initial=i), overlaps=(0.0, 1e-7, 0.0)),
        ),
    ),
    (
        "rtol-low-end",
        lambda: ReferenceOptions(rtol=1e-13),
        lambda r: has(r, rtol=1e-13, atol_overlap=None, atol_velocity=None, method="Adams"),
    ),
    ("rtol-high-end", lambda: ReferenceOptions(rtol=1e-3), lambda r: has(r, rtol=1e-3)),
    (
        "max-order-adams-12",
        lambda: ReferenceOptions(max_order=12),
        lambda r: (has(r, max_order=12, method="Adams"), assert_equal(r.order, 12)),
    ),
    (
        "max-order-bdf-5",
        lambda: ReferenceOptions(method="BDF", max_order=5),
        lambda r: (has(r, max_order=5, method="BDF"), assert_equal(r.order, 5)),
    ),
    (
        "newton-on-sksundae",
        lambda: ReferenceOptions(nonlinear_solver="newton", backend="sksundae"),
        lambda r: (
            has(r, nonlinear_solver="newton", backend="sksundae", rtol=1e-12, method="Adams"),
            assert_equal(r.order, 8),  # Adams' default
        ),
    ),
    (
        "samples-2",
        lambda: OutputOptions(samples=2),
        lambda o: has(o, samples=2, interval=None, times=None, event_states=False),
    ),
    (
        "times",
        lambda: OutputOptions(times=[0.0, 1e-6, 2e-6]),
        lambda o: has(o, samples=None, interval=None, times=(0.0, 1e-6, 2e-6)),
    ),
    (
        "gravity-with-end",
        lambda: case(gravity=9.81, end_time=1e-3),
        lambda c: (
            has(c, gravity=9.81, end_time=1e-3),
            check_system(c),
        ),
    ),
    (
        "velocity-list-right-length",
        lambda: case(3, initial=InitialState(velocity=[0.1] * 3)),
        lambda c: (has(c.initial, velocity=(0.1,) * 3), check_system(c)),
    ),
]


def assert_equal(got, want) -> None:
    assert got == want, f"got {got!r}, want {want!r}"


def assert_approx(got: float, want: float) -> None:
    assert got == pytest.approx(want, rel=REL)


@pytest.mark.parametrize(("make", "check"), [g[1:] for g in GOOD], ids=[g[0] for g in GOOD])
def test_valid_configurations_build(make, check):
    """Each valid configuration builds and holds what it was given; derived values
    (plane modulus, masses, stiffnesses) equal their closed forms to rel 1e-14."""
    check(make())


@pytest.mark.parametrize(
    ("make", "text"),
    [
        (lambda: grain(mass=np.float64(-1.0)), "`mass` must be finite and > 0, got -1.0"),
        (lambda: material(poisson_ratio=np.float64(0.7)), "got 0.7"),
        (
            lambda: InitialState(velocity=np.float64(NAN)),
            "`velocity` must be finite and > 0, got nan",
        ),
        (lambda: OutputOptions(samples=np.int64(1)), "`samples` must be an integer >= 2, got 1"),
        (lambda: OutputOptions(times=(np.float64(2e-6), 1e-6)), "got 2e-06 then 1e-06"),
        (
            lambda: Case(
                Chain.mono(2, D, STEEL), Wall(rigid=True), InitialState((0.0, np.float64(0.0)))
            ),
            "got [0.0, 0.0]",
        ),
        (lambda: Wall(stiffness=1e9, rigid=np.bool_(True)), "got `stiffness` and `rigid`"),
    ],
    ids=["mass", "poisson", "speed", "samples", "times", "speeds", "wall-ways"],
)
def test_messages_show_plain_numbers_and_names(make, text):
    """Values as the user wrote them, not ``np.float64(...)``; names, not list reprs."""
    with pytest.raises(ValueError) as info:
        make()
    message = str(info.value)
    assert text in message
    assert "np." not in message and "float64" not in message and "['" not in message


def test_default_output_is_1000_samples():
    assert OutputOptions().samples == 1000


# ---------------------------------------------------------------------------
# Validation gaps found while writing these tests (each fails until src is fixed).


def test_times_with_a_non_number_names_times():
    # float("a") escapes unwrapped: "could not convert string to float: 'a'".
    with pytest.raises(ValueError, match=r"`times`.*'a'"):
        OutputOptions(times=(0.0, "a"))


@pytest.mark.parametrize("field", ["gap", "overlap"])
def test_single_grain_rejects_a_per_contact_list_of_wrong_length(field):
    # N = 1 has no inner contact, so a list for `gap`/`overlap` must be empty; a list of
    # three is silently ignored today (InitialState.contact_overlaps returns early).
    initial = InitialState(velocity=0.1, **{field: (1e-7, 1e-7, 1e-7)})
    with pytest.raises(ValueError, match=rf"`{field}`.*0 values.*got 3"):
        case(1, initial=initial)


# ---------------------------------------------------------------------------
# The pair stiffness and the grain mass of the paper's steel.

Y_STEEL = 200e9 / (1.0 - 0.28**2)
R_STEEL = 0.5 * D
KG_STEEL = (4.0 / 3.0) * (Y_STEEL / 2.0) * math.sqrt(R_STEEL / 2.0)


def test_steel_pair_stiffness_value():
    assert KG_STEEL == pytest.approx(5.1e9, rel=0.01)  # the paper's rounded value
    s = build_system(case(20))
    assert np.all(s.stiffness[1:] == pytest.approx(KG_STEEL, rel=1e-14))
    assert s.k_grain == pytest.approx(KG_STEEL, rel=1e-14)


@pytest.mark.parametrize(
    ("wall", "ratio"),
    [
        (Wall(material=STEEL), math.sqrt(2.0)),
        (Wall(rigid=True), 2.0**1.5),
        (Wall(stiffness=0.1 * KG_STEEL), 0.1),
    ],
    ids=["steel-wall", "rigid-wall", "stiffness"],
)
def test_wall_stiffness(wall, ratio):
    s = build_system(case(20, wall=wall))
    assert s.stiffness[0] == pytest.approx(ratio * KG_STEEL, rel=1e-14)
    assert s.stiffness[0] / s.k_grain == pytest.approx(ratio, rel=1e-14)


def test_single_grain_reference_stiffness_is_its_own_pair():
    s = build_system(case(1, wall=Wall(rigid=True)))
    assert s.k_grain == pytest.approx(KG_STEEL, rel=1e-14)
    assert s.stiffness[0] == pytest.approx(2.0**1.5 * KG_STEEL, rel=1e-14)


def test_steel_grain_mass():
    m = 7.9e3 * math.pi * D**3 / 6.0
    assert m == pytest.approx(0.517e-3, rel=1e-3)  # 0.517 g, as in the paper
    s = build_system(case(20))
    assert np.all(s.mass == pytest.approx(m, rel=1e-14))
    assert np.all(s.radius == R_STEEL)


def test_impurity_changes_only_its_grain():
    s = build_system(case(20, impurity=(5, 0.5)))
    m = 7.9e3 * math.pi * D**3 / 6.0
    expected = np.full(20, m)
    expected[4] = 0.5 * m
    np.testing.assert_allclose(s.mass, expected, rtol=1e-14)
    np.testing.assert_allclose(s.stiffness[1:], KG_STEEL, rtol=1e-14)


def test_impurity_radius_keeps_density():
    """A new radius without a mass keeps the replaced grain's density (mass ~ r^3); with
    a mass or mass ratio the mass is the one given."""
    chain = Chain.mono(3, D, STEEL)
    old = chain.grains[1]
    bigger = chain.with_impurity(2, radius=D).grains[1]  # twice the radius
    assert bigger.radius == D
    assert bigger.mass == pytest.approx(8.0 * old.mass, rel=1e-15)
    given = chain.with_impurity(2, radius=D, mass=1e-3).grains[1]
    assert given.mass == 1e-3
    ratio = chain.with_impurity(2, radius=D, mass_ratio=2.0).grains[1]
    assert ratio.mass == pytest.approx(2.0 * old.mass, rel=1e-15)


def test_top_level_names():
    import hertzode as hz
    from hertzode import api

    assert hz.solve_reference is api.solve_reference
    assert hz.solve_verlet is api.solve_verlet
    assert {"Case", "Chain", "solve", "solve_verlet", "load_case"} <= set(dir(hz))
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hz.nope  # noqa: B018


# ---------------------------------------------------------------------------
# Impurities and grains: the field the user gave, an impurity that changes nothing, and
# the longest chain.


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: chain3().with_impurity(2, diameter=-1.0),
            "`diameter` of the impurity at position 2 must be finite and > 0, got -1.0",
        ),
        (
            lambda: chain3().with_impurity(2, diameter=1e-300),
            "`diameter` = 1e-300 m of the impurity at position 2 gives it a mass of 0.0 kg",
        ),
        (
            lambda: chain3().with_impurity(2, radius=-1.0),
            "`radius` of the impurity at position 2 must be finite and > 0, got -1.0",
        ),
        (
            lambda: chain3().with_impurity(2, radius=1e-3, diameter=2e-3),
            "impurity at position 2: give `radius` or `diameter`, not both",
        ),
        (lambda: chain3().with_impurity(2), "the impurity at position 2 changes nothing"),
        (
            lambda: Grain.sphere(1e-300, STEEL),
            "`diameter` = 1e-300 m with `density` = 7900.0 kg/m^3 gives a grain mass",
        ),
        (lambda: Chain.mono(10**6 + 1, D, STEEL), "`count` must be <= 1000000"),
        (
            lambda: Chain((grain(),) * (10**6 + 1)),
            "`grains` must hold at most 1000000 grains (memory; see "
            "hertzode.model.params.MAX_GRAINS), got 1000001",
        ),
        (
            lambda: Grain.from_record(
                {"mass": 1e-3, "radius": -1.0, "youngs_modulus": 2e11, "poisson_ratio": 0.3}, 3
            ),
            "`radius` of grain 3 must be finite and > 0, got -1.0",
        ),
    ],
    ids=[
        "impurity-diameter-negative",
        "impurity-diameter-tiny",
        "impurity-radius-negative",
        "impurity-radius-and-diameter",
        "impurity-nothing",
        "sphere-mass-underflow",
        "mono-too-long",
        "chain-too-long",
        "record-names-grain",
    ],
)
def test_impurity_and_grain_messages(make, message):
    with pytest.raises(ValueError) as info:
        make()
    assert message in str(info.value)


def test_impurity_diameter_keeps_density():
    old = chain3().grains[1]
    bigger = chain3().with_impurity(2, diameter=2 * D).grains[1]
    assert bigger.radius == D
    assert bigger.mass == pytest.approx(8.0 * old.mass, rel=1e-15)


# ---------------------------------------------------------------------------
# The case as a whole: geometry, representable scales, time resolution, memory and
# tolerances (hertzode.model.params, "Limits").  Each message names the field, the value
# written and the rule.

R = D / 2


def wall_stiffness_case(k0: float, **kw) -> Case:
    return case(3, wall=Wall(stiffness=k0), **kw)


PHYSICS = [
    (
        "overlap-beyond-centres",
        lambda: case(3, initial=InitialState(velocity=0.1, overlap=1e-2)),
        "`overlap` between grains 1 and 2 must be < R_1 + R_2 = 0.005 m (their centres "
        "would meet or cross), got 0.01",
    ),
    (
        "overlap-list-beyond-centres",
        lambda: case(3, initial=InitialState(velocity=0.1, overlap=(1e-7, 5e-3))),
        "`overlap` between grains 2 and 3 must be < R_2 + R_3 = 0.005 m",
    ),
    (
        "wall-overlap-behind-wall",
        lambda: case(3, initial=InitialState(velocity=0.1, wall_overlap=R)),
        "`wall_overlap` must be < the radius of grain 1, 0.0025 m (its centre would be at or "
        "behind the wall), got 0.0025",
    ),
    (
        "velocity-huge",
        lambda: case(3, initial=InitialState(velocity=1e300)),
        "would be compressed by more than a grain radius",
    ),
    (
        "velocity-huge-names-velocity",
        lambda: case(3, initial=InitialState(velocity=1e300)),
        "`velocity` = 1e+300 m/s",
    ),
    (
        "velocity-list-huge",
        lambda: case(3, initial=InitialState(velocity=(0.1, 1e10, 0.0))),
        "the largest `velocity`, 1e+10 m/s",
    ),
    (
        "velocity-tiny",
        lambda: case(3, initial=InitialState(velocity=1e-300)),
        "from `velocity` = 1e-300 m/s",
    ),
    (
        "velocity-tiny-rule",
        lambda: case(3, initial=InitialState(velocity=1e-300)),
        "each must lie in [1e-100, 1e+100] (SI units)",
    ),
    (
        "youngs-modulus-tiny",
        lambda: case(3, chain=Chain.mono(3, D, material(youngs_modulus=1e-300))),
        "`youngs_modulus` 1e-300 Pa",
    ),
    (
        "diameter-huge",
        lambda: case(3, chain=Chain.mono(3, 1e100, STEEL)),
        "the mass of grain 1, 4.13643e+303 kg (from its `diameter`, `density` or `mass`), "
        "must lie in [1e-100, 1e+100] kg",
    ),
    *[
        (
            f"wall-stiffness-{k!r}",
            lambda k=k: wall_stiffness_case(k),
            f"`stiffness` of the wall must lie in [1e-100, 1e+100] N/m^1.5 (no material is "
            f"that far out, and the solver's products of it would over- or underflow), "
            f"got {k!r}",
        )
        for k in (1e300, 1e-300)
    ],
    (
        "wall-stiffness-too-soft",
        lambda: wall_stiffness_case(1e-90),
        "the wall contact would be compressed by more than a grain radius",
    ),
    (
        "gravity-crushes",
        lambda: case(3, gravity=1e300, end_time=1e-4),
        "`gravity` = 1e+300 m/s^2 is too strong for these grains: the weight of the whole chain",
    ),
    (
        "end-huge",
        lambda: case(3, end_time=1e300),
        "`end` must be <= 1e+12 collision times T = 9.56e-06 s",
    ),
    (
        "end-huge-value",
        lambda: case(3, end_time=1e300),
        "got 1e+300",
    ),
    (
        "times-far",
        lambda: case(3, output=OutputOptions(times=(0.0, 1e300))),
        "`times` must stay <= 1e+12 collision times",
    ),
    (
        "wall-gap-far",
        lambda: case(3, initial=InitialState(velocity=0.1, wall_gap=1e30)),
        "`wall_gap` must be <= ",
    ),
    (
        "gap-far",
        lambda: case(3, initial=InitialState(velocity=0.1, gap=(0.0, 1e30))),
        "`gap` between grains 2 and 3 must be <= ",
    ),
    (
        "interval-tiny",
        lambda: case(3, output=OutputOptions(interval=1e-300)),
        "`interval` must be >= 1e-06 collision times T = 9.56e-06 s",
    ),
    (
        "interval-beyond-end",
        lambda: case(3, end_time=1e-4, output=OutputOptions(interval=1e-3)),
        "`interval` must not exceed the end time 0.0001 s (only t = 0 would be sampled), got 0.001",
    ),
    (
        "interval-too-many-samples",
        lambda: case(3, end_time=1.0, output=OutputOptions(interval=1e-10)),
        "`interval` must be >= 3e-09 s for 3 grains and the end time 1.0 s",
    ),
    (
        "samples-huge",
        lambda: case(5, output=OutputOptions(samples=10**12)),
        "`samples` must be <= 200000000 for 5 grains (samples x grains must be <= 1e+09",
    ),
    (
        "times-too-many",
        lambda: case(10**5, output=OutputOptions(times=tuple(1e-6 * i for i in range(10001)))),
        "`times` must hold at most 10000 times for 100000 grains",
    ),
    (
        "atol-overlap-huge",
        lambda: case(3, reference=ReferenceOptions(atol_overlap=1e300)),
        "`atol_overlap` must be <= 0.001 of the overlap scale min(L, delta_max), 9.56e-07 m",
    ),
    (
        "atol-velocity-huge",
        lambda: case(3, reference=ReferenceOptions(atol_velocity=1.0)),
        "`atol_velocity` must be <= 0.001 of the largest initial speed, 0.1 m/s, i.e. <= "
        "0.0001 m/s",
    ),
]


@pytest.mark.parametrize(("make", "message"), [p[1:] for p in PHYSICS], ids=[p[0] for p in PHYSICS])
def test_case_rejects_what_the_model_cannot_describe(make, message):
    with pytest.raises(ValueError) as info:
        make()
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: case(3, initial=InitialState(velocity=0.1, overlap=(1e-7, 5e-4))),
            "`overlap` between grains 2 and 3 = 0.0005 m is 0.2 of their smaller radius",
        ),
        (
            lambda: case(3, initial=InitialState(velocity=0.1, wall_overlap=1e-3)),
            "`wall_overlap` = 0.001 m is 0.4 of the radius of grain 1",
        ),
        (
            lambda: case(3, initial=InitialState(velocity=1e3)),
            "the collision compresses the wall contact by about 1.52e-03 m",
        ),
        (
            lambda: case(3, gravity=3e7, end_time=1e-4),
            "under `gravity` = 30000000.0 m/s^2 the weight of the whole chain",
        ),
    ],
    ids=["overlap", "wall-overlap", "velocity", "gravity"],
)
def test_overlaps_beyond_a_tenth_of_the_radius_warn(make, message):
    from hertzode.model.params import HertzValidityWarning

    with pytest.warns(HertzValidityWarning) as record:
        make()
    texts = [str(w.message) for w in record]
    assert any(message in t for t in texts), texts
    assert all("Hertz theory assumes overlaps of a small fraction of the radii" in t for t in texts)


# (id, case at an edge of what is accepted, check of what it holds)
SOUND = [
    (
        "slow",
        lambda: case(3, initial=InitialState(velocity=1e-6)),
        lambda c: (has(c.initial, velocity=1e-6), check_system(c, speed=1e-6)),
    ),
    (
        "fast",
        lambda: case(3, initial=InitialState(velocity=30.0)),
        lambda c: (has(c.initial, velocity=30.0), check_system(c, speed=30.0)),
    ),
    (
        "precompressed",
        lambda: case(3, initial=InitialState(velocity=0.1, overlap=2e-4, wall_overlap=2e-4)),
        lambda c: (
            has(c.initial, overlap=2e-4, wall_overlap=2e-4, wall_gap=0.0),
            check_system(c, overlaps=(2e-4, 2e-4, 2e-4)),
        ),
    ),
    (
        "stiff-wall",
        lambda: wall_stiffness_case(1e3 * KG_STEEL),
        lambda c: (has(c.wall, stiffness=1e3 * KG_STEEL), check_system(c, k0=1e3 * KG_STEEL)),
    ),
    (
        "soft-wall",
        lambda: wall_stiffness_case(1e-3 * KG_STEEL),
        lambda c: (has(c.wall, stiffness=1e-3 * KG_STEEL), check_system(c, k0=1e-3 * KG_STEEL)),
    ),
    (
        "gravity",
        lambda: case(3, gravity=9.81, end_time=10.0),
        lambda c: (has(c, gravity=9.81, end_time=10.0), check_system(c)),
    ),
    (
        "long-end",
        lambda: case(3, end_time=1e6),
        lambda c: (has(c, end_time=1e6, gravity=0.0), check_system(c)),
    ),
    (
        "fine-interval",
        lambda: case(3, output=OutputOptions(interval=1e-10)),
        lambda c: (has(c.output, interval=1e-10, samples=None, times=None), check_system(c)),
    ),
    (
        "interval-equals-end",
        lambda: case(3, end_time=1e-3, output=OutputOptions(interval=1e-3)),
        lambda c: (has(c, end_time=1e-3), has(c.output, interval=1e-3), check_system(c)),
    ),
    (
        "wall-gap",
        lambda: case(3, initial=InitialState(velocity=0.1, wall_gap=1.0)),
        lambda c: (has(c.initial, wall_gap=1.0), check_system(c, overlaps=(-1.0, 0.0, 0.0))),
    ),
    (
        "tolerances",
        lambda: case(3, reference=ReferenceOptions(atol_overlap=1e-18, atol_velocity=1e-13)),
        lambda c: (
            has(c.reference, atol_overlap=1e-18, atol_velocity=1e-13, rtol=1e-12),
            check_system(c),
        ),
    ),
    (
        "many-samples",
        lambda: case(5, output=OutputOptions(samples=2 * 10**8)),
        lambda c: (has(c.output, samples=2 * 10**8, interval=None), check_system(c)),
    ),
]


@pytest.mark.parametrize(("make", "check"), [e[1:] for e in SOUND], ids=[e[0] for e in SOUND])
def test_case_accepts_sound_extremes(make, check):
    """Accepted without a warning, holding the values given; masses and stiffnesses
    from their closed forms (rel 1e-14)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        built = make()
    check(built)


def test_a_touching_column_under_gravity_is_not_taken_for_a_fall():
    """20 soft grains (1 cm, E = 30 kPa) resting on a rigid wall under gravity: their
    weight compresses the lowest contact by about 0.7 R (a warning), but nothing falls.
    The compression check once took every grain to fall freely from the column's height
    (0.2 m, 2 m/s) and refused it; only initial gaps can be fallen through."""
    import warnings

    from hertzode.model.params import HertzValidityWarning

    gel = Material(density=1000.0, youngs_modulus=3e4, poisson_ratio=0.45)
    kw = dict(
        chain=Chain.mono(20, 1e-2, gel),
        wall=Wall(rigid=True),
        initial=InitialState(velocity=(0.0,) * 19 + (1e-6,)),
        gravity=9.81,
        end_time=0.3,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HertzValidityWarning)
        Case(**kw)
        # a fall through a real gap still counts: 1 m above the wall the same column
        # arrives at 4.4 m/s and would be crushed
        with pytest.raises(ValueError, match="compressed by more than a grain radius"):
            Case(**{**kw, "initial": InitialState(velocity=kw["initial"].velocity, wall_gap=1.0)})
