"""TOML case files: the shipped cases, unknown keys, wrong types, and every section."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from case_factory import CASES, D
from hertzode.io.cases import CaseError, case_from_text, load_case
from hertzode.model import build_system

# sweep files (cases/sweeps) describe many cases and are tested in tests/studies/test_sweep.py
CASE_FILES = sorted(p for p in CASES.rglob("*.toml") if "sweeps" not in p.parts)

M_STEEL = 7.9e3 * math.pi * D**3 / 6.0
Y_STEEL = 200e9 / (1.0 - 0.28**2)
KG_STEEL = (4.0 / 3.0) * (Y_STEEL / 2.0) * math.sqrt(D / 4.0)

# file (relative to cases/) -> (N, {grain: mass ratio}, k0/kg)
EXPECTED = {
    "paper/mono-steel.toml": (20, {}, math.sqrt(2.0)),
    "paper/mono-rigid.toml": (20, {}, 2.0**1.5),
    "paper/soft-wall.toml": (20, {}, 5.115e8 / KG_STEEL),
    "paper/light-impurity.toml": (20, {5: 0.5}, math.sqrt(2.0)),
    "paper/heavy-impurity.toml": (20, {5: 2.0}, math.sqrt(2.0)),
}


def test_cases_folder_is_found():
    assert CASE_FILES, f"no case files under {CASES}"


@pytest.mark.parametrize("path", CASE_FILES, ids=[str(p.relative_to(CASES)) for p in CASE_FILES])
def test_every_case_file_loads_and_resolves(path):
    case = load_case(path)
    s = build_system(case)
    assert s.n == len(case.chain) >= 1
    assert np.all(s.mass > 0) and np.all(s.stiffness > 0)
    assert case.source_text == path.read_text(encoding="utf-8")
    assert case.title
    key = str(path.relative_to(CASES).as_posix())
    if key in EXPECTED:
        n, ratios, k0_over_kg = EXPECTED[key]
        masses = np.full(n, M_STEEL)
        for grain, ratio in ratios.items():
            masses[grain - 1] *= ratio
        assert s.n == n
        np.testing.assert_allclose(s.mass, masses, rtol=1e-14)
        np.testing.assert_allclose(s.stiffness[1:], KG_STEEL, rtol=1e-14)
        assert s.stiffness[0] / s.k_grain == pytest.approx(k0_over_kg, rel=1e-14)


def test_soft_wall_is_a_tenth_of_kg():
    s = build_system(load_case(CASES / "paper" / "soft-wall.toml"))
    assert s.stiffness[0] == 5.115e8
    assert s.stiffness[0] / s.k_grain == pytest.approx(0.1, rel=1e-3)


# ---------------------------------------------------------------------------
# Building blocks of case texts.

GRAINS = '[grains]\ncount = 3\ndiameter = 5.0e-3\nmaterial = "steel"\n'
WALL = '[wall]\nmaterial = "steel"\n'
INITIAL = "[initial]\nvelocity = 0.1\n"


def text(
    *extra: str, top: str = "", grains: str = GRAINS, wall: str = WALL, initial: str = INITIAL
) -> str:
    """A case text: top-level keys, [grains], [wall], [initial], then ``extra`` tables."""
    return "\n".join([top, grains, wall, initial, *extra])


def system_of(*parts: str, **blocks: str):
    case = case_from_text(text(*parts, **blocks))
    return case, build_system(case)


def test_minimal_case():
    case, s = system_of()
    assert s.n == 3
    assert case.title == "hertzode case"
    np.testing.assert_array_equal(s.velocity0, [-0.1] * 3)
    np.testing.assert_array_equal(s.overlap0, [0.0] * 3)
    assert case.gravity == 0.0 and case.end_time is None
    assert case.reference.rtol == 1e-12
    assert case.output.samples == 1000


# ---------------------------------------------------------------------------
# Unknown keys: rejected, with the list of known keys.

UNKNOWN = [
    (
        "top-level",
        dict(top="colour = 1\n"),
        "",
        "the case file",
        ["title", "grains", "impurity", "wall", "initial", "output"],
    ),
    (
        "grains",
        dict(grains=GRAINS + "colour = 1\n"),
        "",
        "[grains]",
        ["count", "density", "diameter", "material", "poisson_ratio", "youngs_modulus"],
    ),
    (
        "wall",
        dict(wall=WALL + "colour = 1\n"),
        "",
        "[wall]",
        ["material", "poisson_ratio", "rigid", "stiffness", "youngs_modulus"],
    ),
    (
        "initial",
        dict(initial=INITIAL + "colour = 1\n"),
        "",
        "[initial]",
        ["gap", "overlap", "velocity", "wall_gap", "wall_overlap"],
    ),
    (
        "output",
        {},
        "[output]\nsamples = 10\ncolour = 1\n",
        "[output]",
        ["event_states", "interval", "samples", "times"],
    ),
    (
        "reference",
        {},
        "[reference]\ncolour = 1\n",
        "[reference]",
        ["atol_overlap", "atol_velocity", "max_events", "method", "rtol"],
    ),
    ("time", {}, "[time]\ncolour = 1\n", "[time]", ["end"]),
    ("forces", {}, "[forces]\ncolour = 1\n", "[forces]", ["gravity"]),
    (
        "impurity",
        {},
        "[[impurity]]\nposition = 2\nmass_ratio = 2.0\ncolour = 1\n",
        "[[impurity]] number 1",
        ["diameter", "mass", "mass_ratio", "poisson_ratio", "position", "youngs_modulus"],
    ),
    ("unknown-section", {}, "[colours]\nred = 1\n", "the case file", ["title", "grains"]),
]


@pytest.mark.parametrize(
    ("blocks", "extra", "where", "known"),
    [u[1:] for u in UNKNOWN],
    ids=[u[0] for u in UNKNOWN],
)
def test_unknown_keys_are_rejected_with_the_known_keys(blocks, extra, where, known):
    with pytest.raises(CaseError) as info:
        case_from_text(text(extra, **blocks))
    msg = str(info.value)
    bad = "colours" if "colours" in extra else "colour"
    assert f"unknown key `{bad}`" in msg
    assert where in msg
    listed = msg.split("known keys:", 1)[1]
    for key in known:
        assert re.search(rf"\b{key}\b", listed), (key, msg)


def test_unknown_key_in_second_impurity_names_its_number():
    extra = "[[impurity]]\nposition = 2\nmass_ratio = 2.0\n[[impurity]]\nposition = 3\nmas = 1\n"
    with pytest.raises(CaseError, match=r"unknown key `mas` in \[\[impurity\]\] number 2"):
        case_from_text(text(extra))


# ---------------------------------------------------------------------------
# Wrong types: rejected, naming the key and the value.

WRONG_TYPES = [
    ("count-string", dict(grains=GRAINS.replace("count = 3", 'count = "20"')), "count", "'20'"),
    ("count-float", dict(grains=GRAINS.replace("count = 3", "count = 3.0")), "count", "3.0"),
    ("count-bool", dict(grains=GRAINS.replace("count = 3", "count = true")), "count", "True"),
    ("velocity-string", dict(initial='[initial]\nvelocity = "fast"\n'), "velocity", "'fast'"),
    (
        "velocity-list-of-strings",
        dict(initial='[initial]\nvelocity = ["a", "b", "c"]\n'),
        "velocity",
        "['a', 'b', 'c']",
    ),
    ("rigid-int", dict(wall="[wall]\nrigid = 1\n"), "rigid", "1"),
    ("stiffness-bool", dict(wall="[wall]\nstiffness = true\n"), "stiffness", "True"),
    ("material-number", dict(wall="[wall]\nmaterial = 3\n"), "material", "3"),
    ("diameter-string", dict(grains=GRAINS.replace("5.0e-3", '"5 mm"')), "diameter", "'5 mm'"),
]


@pytest.mark.parametrize(
    ("blocks", "key", "value"), [w[1:] for w in WRONG_TYPES], ids=[w[0] for w in WRONG_TYPES]
)
def test_wrong_types_are_rejected_naming_the_key(blocks, key, value):
    with pytest.raises(CaseError, match=re.escape(f"`{key}`") + ".*" + re.escape(value)):
        case_from_text(text(**blocks))


@pytest.mark.parametrize(
    ("extra", "key"),
    [
        ("TOP title = 3\n", "title"),
        ("[[impurity]]\nposition = 2.0\nmass_ratio = 2.0\n", "position"),
        ('[output]\nsamples = "10"\n', "samples"),
        ("[output]\nevent_states = 1\n", "event_states"),
        ('[time]\nend = "1e-3"\n', "end"),
        ("[reference]\nrtol = [1e-12]\n", "rtol"),
    ],
)
def test_wrong_types_in_other_sections(extra, key):
    with pytest.raises(CaseError, match=re.escape(f"`{key}`")):
        if extra.startswith("TOP "):
            case_from_text(text(top=extra[4:]))
        else:
            case_from_text(text(extra))


def test_type_message_grammar():
    # "must be a integer" today; should read "must be an integer".
    with pytest.raises(CaseError, match="must be an integer"):
        case_from_text(text(grains=GRAINS.replace("count = 3", 'count = "20"')))


@pytest.mark.parametrize(
    "src",
    [
        "[grains\ncount = 3\n",
        "x = = 1\n",
        'title = "unterminated\n',
        "[grains]\ncount = 3\ncount = 4\n",
    ],
    ids=["bracket", "double-equals", "string", "duplicate-key"],
)
def test_invalid_toml_is_a_case_error(src):
    with pytest.raises(CaseError, match="not valid TOML"):
        case_from_text(src)


def test_load_case_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(text(wall="[wall]\nrigid = 1\n"), encoding="utf-8")
    with pytest.raises(CaseError, match=re.escape(str(p)) + r".*`rigid`"):
        load_case(p)


def test_load_case_missing_file(tmp_path):
    p = tmp_path / "nope.toml"
    with pytest.raises(CaseError, match=re.escape(f"cannot read case file {p}")):
        load_case(p)


def test_load_case_not_utf8_is_a_case_error(tmp_path):
    # Today a UnicodeDecodeError escapes load_case (it is a ValueError, not an OSError).
    p = tmp_path / "latin1.toml"
    p.write_bytes(text(top='title = "caf\xe9"').encode("latin-1"))
    with pytest.raises(CaseError, match=re.escape(str(p))):
        load_case(p)


# ---------------------------------------------------------------------------
# Missing or conflicting pieces.


@pytest.mark.parametrize(
    ("blocks", "match"),
    [
        (dict(wall="[wall]\nrigid = true\nstiffness = 1e9\n"), r"2 ways \(stiffness, rigid\)"),
        (
            dict(wall='[wall]\nmaterial = "steel"\nyoungs_modulus = 1e9\npoisson_ratio = 0.3\n'),
            r"2 ways \(material, youngs_modulus/poisson_ratio\)",
        ),
        (dict(wall="[wall]\nrigid = false\n"), r"\[wall\] must give the wall one way"),
        (dict(wall=""), r"\[wall\] must give the wall one way"),
        (dict(wall="[wall]\nyoungs_modulus = 1e9\n"), r"missing `poisson_ratio`"),
        (dict(grains="[grains]\ncount = 3\n"), r"`count` and `diameter`"),
        (
            dict(grains="[grains]\ncount = 3\ndiameter = 5e-3\n"),
            r"missing `youngs_modulus`, `poisson_ratio` and `density`",
        ),
        (dict(grains=GRAINS + "density = 7.9e3\n"), r"`material` or `density`, not both"),
        (dict(grains=GRAINS.replace("count = 3", "count = 0")), r"`count`.*>= 1, got 0"),
        (dict(grains=GRAINS.replace('"steel"', '"unobtainium"')), r"`material`.*'unobtainium'"),
        (dict(grains=""), r"no \[grains\] section"),
        (dict(initial=""), r"no \[initial\] section"),
        (dict(initial="[initial]\ngap = 0.0\n"), r"\[initial\] needs `velocity`"),
        (dict(initial=INITIAL + "gap = -1e-6\n"), r"`gap`.*-1e-06.*`overlap`"),
        (dict(initial=INITIAL + "gap = 1e-6\noverlap = 1e-7\n"), r"`gap`.*`overlap`.*not both"),
        (dict(initial="[initial]\nvelocity = [0.1, 0.1]\n"), r"`velocity`.*3 values.*got 2"),
        (dict(initial=INITIAL + "gap = [1e-6]\n"), r"`gap`.*2 values.*got 1"),
    ],
    ids=[
        "wall-two-ways",
        "wall-material-and-moduli",
        "wall-rigid-false",
        "wall-missing",
        "wall-modulus-only",
        "grains-no-diameter",
        "grains-no-material",
        "grains-material-and-density",
        "count-0",
        "material-unknown",
        "no-grains",
        "no-initial",
        "no-velocity",
        "negative-gap",
        "gap-and-overlap",
        "velocity-list-short",
        "gap-list-short",
    ],
)
def test_missing_or_conflicting(blocks, match):
    with pytest.raises(CaseError, match=match):
        case_from_text(text(**blocks))


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ("[[impurity]]\nmass_ratio = 2.0\n", r"number 1 needs `position`"),
        ("[[impurity]]\nposition = 21\nmass_ratio = 2.0\n", r"`position`.*1\.\.3.*got 21"),
        ("[[impurity]]\nposition = 0\nmass_ratio = 2.0\n", r"`position`.*got 0"),
        ("[[impurity]]\nposition = 2\nmass = 1e-4\nmass_ratio = 2.0\n", r"`mass`.*not both"),
        (
            "[[impurity]]\nposition = 2\nmass_ratio = 2.0\n"
            "[[impurity]]\nposition = 2\nmass = 1e-4\n",
            r"number 2: position 2 is given twice",
        ),
        ("[[impurity]]\nposition = 2\nmass_ratio = -2.0\n", r"`mass_ratio`.*got -2\.0"),
        ("[reference]\nrtol = 1e-2\n", r"`rtol`.*\[1e-13, 1e-3\].*0\.01"),
        ('[reference]\nmethod = "RK45"\n', r"`method`.*'RK45'"),
        ("[output]\nsamples = 1\n", r"`samples`.*got 1"),
        ("[output]\nsamples = 10\ninterval = 1e-6\n", r"one of `samples`"),
        ("[output]\ntimes = [0.0, 2e-6, 1e-6]\n", r"`times`.*strictly increasing"),
        ("[forces]\ngravity = 9.81\n", r"`gravity`.*9\.81.*end"),
        ("[time]\nend = -1.0\n", r"`end`.*-1\.0"),
    ],
)
def test_invalid_sections(extra, match):
    with pytest.raises(CaseError, match=match):
        case_from_text(text(extra))


# ---------------------------------------------------------------------------
# Everything a case can say reaches the resolved system.


def test_title_and_source_text():
    src = text(top='title = "three grains"')
    case = case_from_text(src)
    assert case.title == "three grains"
    assert case.source_text == src


def test_per_grain_velocity_list():
    _, s = system_of(initial="[initial]\nvelocity = [0.1, 0.2, 0.3]\n")
    np.testing.assert_array_equal(s.velocity0, [-0.1, -0.2, -0.3])
    assert s.v_ref == 0.3


def test_integer_velocity_is_a_number():
    _, s = system_of(initial="[initial]\nvelocity = 1\n")
    np.testing.assert_array_equal(s.velocity0, [-1.0] * 3)


def test_scalar_gap_and_wall_gap():
    _, s = system_of(initial=INITIAL + "gap = 1e-6\nwall_gap = 2e-6\n")
    np.testing.assert_array_equal(s.overlap0, [-2e-6, -1e-6, -1e-6])


def test_gap_list():
    _, s = system_of(initial=INITIAL + "gap = [1e-6, 0.0]\n")
    np.testing.assert_array_equal(s.overlap0, [0.0, -1e-6, 0.0])


def test_overlap_precompression():
    _, s = system_of(initial=INITIAL + "overlap = 1e-7\nwall_overlap = 2e-7\n")
    np.testing.assert_array_equal(s.overlap0, [2e-7, 1e-7, 1e-7])


def test_overlap_list():
    _, s = system_of(initial=INITIAL + "overlap = [1e-7, 3e-7]\n")
    np.testing.assert_array_equal(s.overlap0, [0.0, 1e-7, 3e-7])


def test_wall_stiffness():
    case, s = system_of(wall="[wall]\nstiffness = 7.2e9\n")
    assert case.wall.kind == "stiffness"
    assert s.stiffness[0] == 7.2e9


def test_wall_integer_stiffness():
    _, s = system_of(wall="[wall]\nstiffness = 7200000000\n")
    assert s.stiffness[0] == 7.2e9


def test_rigid_wall():
    case, s = system_of(wall="[wall]\nrigid = true\n")
    assert case.wall.kind == "rigid"
    assert s.stiffness[0] == pytest.approx(2.0**1.5 * KG_STEEL, rel=1e-14)


def test_rigid_false_with_stiffness():
    _, s = system_of(wall="[wall]\nrigid = false\nstiffness = 1e9\n")
    assert s.stiffness[0] == 1e9


def test_wall_moduli():
    e_w, nu_w = 70e9, 0.33
    case, s = system_of(wall=f"[wall]\nyoungs_modulus = {e_w}\npoisson_ratio = {nu_w}\n")
    assert case.wall.kind == "material"
    y_w = e_w / (1.0 - nu_w**2)
    k0 = (4.0 / 3.0) * Y_STEEL * y_w / (Y_STEEL + y_w) * math.sqrt(D / 2.0)
    assert s.stiffness[0] == pytest.approx(k0, rel=1e-14)


def test_wall_moduli_record_no_made_up_density():
    # A wall needs no density; its record used to say density = 1.0, which nobody wrote.
    import json

    from hertzode.io.cases import case_from_json, case_to_json

    case, _ = system_of(wall="[wall]\nyoungs_modulus = 7e10\npoisson_ratio = 0.33\n")
    assert case.wall.material.density is None
    text = case_to_json(case)
    assert json.loads(text)["wall"]["material"]["density"] is None
    assert case_to_json(case_from_json(text)) == text


def test_grains_of_a_material_without_density_are_rejected():
    from hertzode.model.params import Grain, Material

    with pytest.raises(ValueError, match=r"need a `density`.*got none"):
        Grain.sphere(5e-3, Material(None, 7e10, 0.33))


def test_steel_wall_material():
    _, s = system_of(wall='[wall]\nmaterial = "steel"\n')
    assert s.stiffness[0] == pytest.approx(math.sqrt(2.0) * KG_STEEL, rel=1e-14)


def test_grains_from_properties():
    rho, e, nu, d = 2.7e3, 70e9, 0.33, 4e-3
    grains = (
        f"[grains]\ncount = 2\ndiameter = {d}\ndensity = {rho}\n"
        f"youngs_modulus = {e}\npoisson_ratio = {nu}\n"
    )
    _, s = system_of(grains=grains, wall="[wall]\nrigid = true\n")
    y = e / (1 - nu**2)
    np.testing.assert_allclose(s.mass, rho * math.pi * d**3 / 6, rtol=1e-14)
    assert s.stiffness[1] == pytest.approx((4 / 3) * (y / 2) * math.sqrt(d / 4), rel=1e-14)
    assert s.stiffness[0] == pytest.approx((4 / 3) * y * math.sqrt(d / 2), rel=1e-14)


def test_impurities_mass_ratio_mass_diameter_and_moduli():
    extra = (
        "[[impurity]]\nposition = 1\nmass = 1e-4\n"
        "[[impurity]]\nposition = 3\nmass_ratio = 0.2\ndiameter = 2.5e-3\n"
        "youngs_modulus = 100e9\npoisson_ratio = 0.2\n"
    )
    _, s = system_of(extra)
    np.testing.assert_allclose(s.mass, [1e-4, M_STEEL, 0.2 * M_STEEL], rtol=1e-14)
    np.testing.assert_array_equal(s.radius, [D / 2, D / 2, 1.25e-3])
    y3 = 100e9 / (1 - 0.2**2)
    k2 = (4 / 3) * Y_STEEL * y3 / (Y_STEEL + y3) * math.sqrt(2.5e-3 * 1.25e-3 / 3.75e-3)
    assert s.stiffness[1] == pytest.approx(KG_STEEL, rel=1e-14)
    assert s.stiffness[2] == pytest.approx(k2, rel=1e-14)
    # the wall sees grain 1, whose elastic constants and radius are unchanged
    assert s.stiffness[0] == pytest.approx(math.sqrt(2) * KG_STEEL, rel=1e-14)


def test_single_impurity_table():
    # `[impurity]` (one table, not an array) is accepted as a single impurity
    _, s = system_of("[impurity]\nposition = 2\nmass_ratio = 3.0\n")
    np.testing.assert_allclose(s.mass, [M_STEEL, 3 * M_STEEL, M_STEEL], rtol=1e-14)


def test_forces_time_and_reference():
    extra = (
        "[forces]\ngravity = 9.81\n[time]\nend = 1e-3\n"
        "[reference]\nrtol = 1e-10\natol_overlap = 1e-20\natol_velocity = 1e-14\n"
        'method = "BDF"\nmax_events = 1000\n'
    )
    case, s = system_of(extra)
    assert case.gravity == 9.81 and s.gravity == 9.81
    assert case.end_time == 1e-3
    r = case.reference
    assert (r.rtol, r.atol_overlap, r.atol_velocity, r.method, r.max_events) == (
        1e-10,
        1e-20,
        1e-14,
        "BDF",
        1000,
    )


@pytest.mark.parametrize(
    ("output", "expected"),
    [
        ("samples = 50", dict(samples=50, interval=None, times=None, event_states=False)),
        ("interval = 1e-7", dict(samples=None, interval=1e-7, times=None, event_states=False)),
        (
            "times = [0, 1e-6, 2.5e-6]\nevent_states = true",
            dict(samples=None, interval=None, times=(0.0, 1e-6, 2.5e-6), event_states=True),
        ),
        ("event_states = true", dict(samples=1000, interval=None, times=None, event_states=True)),
    ],
    ids=["samples", "interval", "times-event-states", "event-states-only"],
)
def test_output_section_maps_to_case(output, expected):
    case = case_from_text(text(f"[output]\n{output}\n"))
    got = {k: getattr(case.output, k) for k in expected}
    assert got == expected
    if case.output.times is not None:
        assert isinstance(case.output.times, tuple)
        assert all(isinstance(t, float) for t in case.output.times)


# ---------------------------------------------------------------------------
# Messages name the key the user wrote, with the value written, and which impurity or
# grain it belongs to.


@pytest.mark.parametrize(
    ("extra", "blocks", "message"),
    [
        (
            "[[impurity]]\nposition = 2\ndiameter = -1.0\n",
            {},
            "`diameter` of the impurity at position 2 must be finite and > 0, got -1.0",
        ),
        (
            "[[impurity]]\nposition = 2\ndiameter = 1e-300\n",
            {},
            "`diameter` = 1e-300 m of the impurity at position 2 gives it a mass of 0.0 kg",
        ),
        (
            "[[impurity]]\nposition = 3\nmass_ratio = 1e-322\n",
            {},
            "`mass_ratio` = 1e-322 of the impurity at position 3 gives a mass of 0.0 kg",
        ),
        (
            "[[impurity]]\nposition = 2\n",
            {},
            "[[impurity]] number 1 (position 2) changes nothing: give at least one of "
            "`mass_ratio`, `mass`, `diameter`, `youngs_modulus` and `poisson_ratio`",
        ),
        (
            "",
            {"grains": GRAINS.replace("diameter = 5.0e-3", "diameter = 1e-300")},
            "`diameter` = 1e-300 m with `density` = 7900.0 kg/m^3 gives a grain mass",
        ),
        (
            "",
            {"grains": GRAINS.replace("count = 3", "count = 100000000000")},
            "`count` in [grains] must be <= 1000000 (memory; see "
            "hertzode.model.params.MAX_GRAINS), got 100000000000",
        ),
    ],
    ids=[
        "impurity-diameter-negative",
        "impurity-diameter-tiny",
        "impurity-mass-ratio-tiny",
        "impurity-changes-nothing",
        "grain-diameter-tiny",
        "count-huge",
    ],
)
def test_messages_name_the_key_written(extra, blocks, message):
    with pytest.raises(CaseError) as info:
        case_from_text(text(extra, **blocks))
    assert message in str(info.value)
    assert "`radius`" not in str(info.value) and "`mass` must" not in str(info.value)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("radius", -1.0, "`radius` of grain 3 must be finite and > 0, got -1.0"),
        ("mass", 0.0, "`mass` of grain 3 must be finite and > 0, got 0.0"),
        ("poisson_ratio", 0.5, "`poisson_ratio` of grain 3 must lie in (-1, 0.5), got 0.5"),
        ("colour", 1, "grain 3 must give exactly `mass`, `radius`, `youngs_modulus` and"),
    ],
    ids=["radius", "mass", "poisson-ratio", "unknown-key"],
)
def test_case_record_names_the_grain(field, value, message):
    import json

    from hertzode.io.cases import case_from_json, case_to_json

    record = json.loads(case_to_json(case_from_text(text())))
    record["chain"]["grains"][2][field] = value
    with pytest.raises(CaseError) as info:
        case_from_json(json.dumps(record))
    assert message in str(info.value)


def test_case_record_missing_key_is_named():
    from hertzode.io.cases import case_from_json

    with pytest.raises(CaseError, match=r"not a hertzode case record: it has no key 'wall'"):
        case_from_json("{}")


def test_module_docstring_lists_every_key():
    # wall_overlap, atol_overlap, atol_velocity, method, max_events, backend,
    # nonlinear_solver and max_order are the keys most easily left out.
    import hertzode.io.cases as cases

    for section, keys in cases.SCHEMA.items():
        for key in keys:
            assert re.search(rf"\b{key}\b", cases.__doc__), (section, key)
        if section:
            assert f"[{section}]" in cases.__doc__ or f"[[{section}]]" in cases.__doc__


def test_every_bad_part_of_a_case_is_reported_at_once(tmp_path, capsys, keep_numpy_errstate):
    # three parts wrong (the grains, the initial state, the reference options): one
    # message lists the three, each naming its field, value and rule
    text = """
[grains]
count = 5
diameter = -5e-3
material = "steel"

[wall]
material = "steel"

[initial]
velocity = nan

[reference]
rtol = 0.0
"""
    with pytest.raises(CaseError) as info:
        case_from_text(text)
    lines = str(info.value).splitlines()
    assert lines[0] == "3 problems:"
    assert re.search(r"`diameter`.* must be finite and > 0, got -0\.005", lines[1]), lines
    assert re.search(r"`velocity`.*nan", lines[2]), lines
    assert re.search(r"`rtol` must be finite and > 0, got 0\.0", lines[3]), lines
    # one problem: the message as before, without the count
    with pytest.raises(CaseError, match=r"^`rtol` must be finite and > 0, got 0\.0$"):
        case_from_text(text.replace("-5e-3", "5e-3").replace("nan", "0.1"))
    # on the command line: exit status 2, every problem on stderr, nothing on stdout
    from hertzode.cli import main

    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    assert main(["run", str(path), "-o", str(tmp_path / "x.nc"), "-q"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "3 problems:" in captured.err and "`rtol`" in captured.err
    assert not (tmp_path / "x.nc").exists()
