"""The module paths of 0.1 still import, with a DeprecationWarning naming the new path."""

from __future__ import annotations

import importlib

import pytest

from hertzode._moved import MOVED, MOVED_NAMES


@pytest.mark.parametrize("old", sorted(MOVED))
def test_every_old_path_forwards_with_a_warning(old):
    new = importlib.import_module(MOVED[old])
    name = next(n for n in sorted(getattr(new, "__all__", dir(new))) if not n.startswith("_"))
    module = importlib.import_module(old)
    with pytest.warns(DeprecationWarning, match=f"{old} moved to {MOVED[old]}: import {name}"):
        got = getattr(module, name)
    assert got is getattr(new, name)


@pytest.mark.parametrize(("old", "name"), sorted(MOVED_NAMES))
def test_names_that_moved_elsewhere_come_from_their_new_home(old, name):
    new = importlib.import_module(MOVED_NAMES[(old, name)])
    with pytest.warns(DeprecationWarning, match=f"import {name} from {new.__name__}"):
        got = getattr(importlib.import_module(old), name)
    assert got is getattr(new, name)
    assert name in dir(importlib.import_module(old))


def test_the_public_api_is_unchanged():
    import hertzode as hz
    from hertzode import api
    from hertzode.io.cases import load_case
    from hertzode.model import params

    assert hz.solve_reference is api.solve_reference and hz.solve is api.solve
    assert hz.load_case is load_case and hz.Case is params.Case and hz.STEEL is params.STEEL
    with pytest.warns(DeprecationWarning, match="hertzode.reference moved"):
        from hertzode.reference import solve_reference
    assert solve_reference is api.solve_reference
