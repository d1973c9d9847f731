"""The cases most tests start from: a chain of the paper's steel grains hitting a wall.

``steel_chain(20)`` is 20 steel grains of diameter :data:`D` touching each other and
the steel wall, all arriving at :data:`V0`; each test states only what it changes.
"""

from __future__ import annotations

from pathlib import Path

from hertzode.model.params import STEEL, Case, Chain, InitialState, Wall

#: The repository's root folder.
ROOT = Path(__file__).resolve().parents[1]
#: The shipped case files.
CASES = ROOT / "cases"
#: The paper's chain: 20 steel grains on a steel wall at 0.1 m/s (2000 samples).
MONO = CASES / "paper" / "mono-steel.toml"

#: The paper's grain diameter, m.
D = 5e-3
#: The paper's impact speed, m/s.
V0 = 0.1


def steel_chain(
    n: int = 3,
    v0: float | tuple[float, ...] = V0,
    *,
    wall: Wall | None = None,
    impurity: tuple[int, float] | None = None,
    **case_options,
) -> Case:
    """``n`` steel grains of diameter :data:`D` on a wall, arriving at ``v0``.

    Parameters
    ----------
    n : int
        Number of grains.
    v0 : float or tuple of float, shape (n,)
        Speed toward the wall of every grain, or of each, m/s.
    wall : Wall, optional
        The wall; a steel one by default.
    impurity : (int, float), optional
        ``(position, mass_ratio)``: grain ``position`` (1 = next to the wall) with its
        mass scaled by ``mass_ratio``.
    **case_options
        Further :class:`~hertzode.model.params.Case` fields (``output``, ``gravity``,
        ``end_time``, ``reference``, ...); ``chain`` or ``initial`` replace the ones above.

    Returns
    -------
    Case
    """
    chain = Chain.mono(n, D, STEEL)
    if impurity is not None:
        chain = chain.with_impurity(impurity[0], mass_ratio=impurity[1])
    options = {
        "chain": chain,
        "wall": wall if wall is not None else Wall(material=STEEL),
        "initial": InitialState(velocity=v0),
    }
    return Case(**(options | case_options))


def steel_chain_toml(n: int, output: str, title: str = "t") -> str:
    """The case file of ``steel_chain(n)``, with ``output`` as its ``[output]`` table.

    Parameters
    ----------
    n : int
        Number of grains.
    output : str
        The lines of the ``[output]`` table, e.g. ``"samples = 50"``.
    title : str
        The case's title.

    Returns
    -------
    str
        TOML text, one ``key = value`` a line, no blank lines.
    """
    return (
        f'title = "{title}"\n'
        f'[grains]\ncount = {n}\ndiameter = 5.0e-3\nmaterial = "steel"\n'
        '[wall]\nmaterial = "steel"\n'
        "[initial]\nvelocity = 0.1\n"
        f"[output]\n{output}\n"
    )
