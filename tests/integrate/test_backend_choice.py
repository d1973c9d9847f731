"""What "auto" chooses for a chain, decided before solving, and the record of why."""

from __future__ import annotations

import pytest

import hertzode.integrate.backends as backends
from case_factory import steel_chain
from hertzode import solve_reference
from hertzode.integrate.cvode import direct
from hertzode.model import build_system
from hertzode.model.params import InitialState, OutputOptions, ReferenceOptions

pytestmark = pytest.mark.skipif(not direct.available(), reason="the direct backend needs SUNDIALS")


def system_of(n, **initial):
    return build_system(steel_chain(n, initial=InitialState(**{"velocity": 0.1, **initial})))


AUTO = ReferenceOptions()


@pytest.mark.parametrize(
    ("initial", "kind"),
    [
        ({}, "barely touching"),
        ({"overlap": 1e-7}, "precompressed"),
        ({"wall_overlap": 1e-7}, "precompressed"),
        ({"gap": 1e-6}, "gaps"),
        ({"wall_gap": 1e-6}, "gaps"),
        ({"velocity": (0.1, 0.2, 0.1, 0.1)}, "mixed speeds"),
    ],
)
def test_the_kind_of_chain(initial, kind):
    assert backends.chain_kind(system_of(4, **initial)) == kind


def test_short_chains_take_direct_long_ones_clusters():
    limit = backends.CLUSTERS_FROM["barely touching"]
    short = backends.choose_backend(system_of(limit - 1), AUTO)
    assert short.name == "direct"
    assert f"{limit - 1} grains" in short.reason and f"below {limit}" in short.reason
    long = backends.choose_backend(system_of(limit), AUTO)
    assert long.name == "clusters" and f"from {limit} grains" in long.reason


def test_asked_for_is_taken_as_asked():
    for name in ("direct", "clusters", "sksundae"):
        options = ReferenceOptions(
            backend=name, nonlinear_solver="newton" if name == "sksundae" else "auto"
        )
        got = backends.choose_backend(system_of(3), options)
        assert got.name == name and got.reason == f"asked for (backend = {name!r})"


def test_what_clusters_cannot_do_keeps_direct(monkeypatch):
    """A long chain with something "clusters" refuses (here made to refuse everything)
    stays on "direct", and the reason names the refusal."""
    monkeypatch.setattr(backends, "unsupported", lambda *a, **k: ["`gravity` must be 0"])
    got = backends.choose_backend(system_of(backends.CLUSTERS_FROM["barely touching"]), AUTO)
    assert got.name == "direct" and "cannot (`gravity` must be 0)" in got.reason


def test_without_the_direct_backend_auto_is_scikit_sundae(monkeypatch):
    monkeypatch.setattr(direct, "available", lambda: False)
    monkeypatch.setattr(direct, "unavailable_reason", lambda: "OSError: no library")
    got = backends.choose_backend(system_of(500), AUTO)
    assert got.name == "sksundae" and "no library" in got.reason


def test_the_result_records_the_choice(monkeypatch):
    """The choice is made and recorded by the solve itself: with the threshold at 6
    grains, a 6-grain chain runs on "clusters" and a 5-grain one on "direct", each
    result saying so and why."""
    monkeypatch.setitem(backends.CLUSTERS_FROM, "barely touching", 6)
    for n, name in ((5, "direct"), (6, "clusters")):
        ds = solve_reference(steel_chain(n, output=OutputOptions(times=(0.0,))))
        assert ds.attrs["cvode_backend"] == name
        assert (
            ds.attrs["cvode_backend_reason"]
            == backends.choose_backend(build_system(steel_chain(n)), AUTO).reason
        )
