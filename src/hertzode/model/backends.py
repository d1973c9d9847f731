"""What each CVODE backend of the reference integrator supports: one table, one rule.

The model layer checks a case against this table when it is made
(:class:`hertzode.model.params.ReferenceOptions`, :class:`hertzode.model.params.Case`),
and the reference driver checks a :class:`~hertzode.model.system.System` handed to it
directly with the same function, so every refusal has one wording: the field, the value
and the rule, and the backend that can do it instead.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BACKENDS", "BackendSupport", "unsupported"]


@dataclass(frozen=True)
class BackendSupport:
    """What a backend can integrate.

    Attributes
    ----------
    name : str
        The ``[reference] backend`` value.
    summary : str
        One line for the documentation.
    gravity : bool
        Integrates under gravity.
    event_states : bool
        Keeps the full state at every event (``[output] event_states``).
    methods : tuple of str
        CVODE's multistep families it runs (``"Adams"``, ``"BDF"``).
    nonlinear_solvers : tuple of str
        Corrector iterations it runs (``"fixedpoint"``, ``"newton"``).
    damping : bool
        Integrates damped contacts (``[damping]``).
    free_chain : bool
        Integrates chains without a wall (``[wall] none = true``).
    instead : str
        The backend to name in a refusal.
    why : str
        Why its nonlinear solvers are limited, if they are (added to that refusal).
    """

    name: str
    summary: str
    gravity: bool
    event_states: bool
    methods: tuple[str, ...]
    nonlinear_solvers: tuple[str, ...]
    damping: bool = True
    free_chain: bool = True
    instead: str = "direct"
    why: str = ""


#: The backends, in the order the documentation lists them ("auto" resolves to one).
BACKENDS = {
    "sksundae": BackendSupport(
        "sksundae",
        "CVODE through scikit-sundae's Python interface (Newton only)",
        gravity=True,
        event_states=True,
        methods=("Adams", "BDF"),
        nonlinear_solvers=("newton",),
        why="scikit-sundae offers Newton only",
    ),
    "direct": BackendSupport(
        "direct",
        "one CVODE for the chain, called through ctypes with a compiled right-hand side",
        gravity=True,
        event_states=True,
        methods=("Adams", "BDF"),
        nonlinear_solvers=("fixedpoint", "newton"),
        instead="sksundae",
    ),
    "clusters": BackendSupport(
        "clusters",
        "one CVODE per cluster of grains in contact, free grains in closed form",
        gravity=True,
        event_states=True,
        methods=("Adams", "BDF"),
        nonlinear_solvers=("fixedpoint", "newton"),
        damping=False,
        free_chain=False,
    ),
}


def unsupported(
    backend: str,
    *,
    gravity: float = 0.0,
    event_states: bool = False,
    method: str | None = None,
    nonlinear_solver: str | None = None,
    damped: bool = False,
    wall: bool = True,
) -> list[str]:
    """What ``backend`` cannot do of what is asked, one message per field.

    ``nonlinear_solver`` is the one asked for (``"auto"`` is always possible);
    ``method`` None and ``gravity`` 0 ask for nothing.  ``"auto"`` and unknown names
    give no message (the options' own checks name those).

    Returns
    -------
    list of str
        Messages such as "`gravity` must be 0 with backend 'clusters', got 9.81
        (backend 'direct' integrates under gravity)"; empty if the backend can.
    """
    b = BACKENDS.get(backend)
    if b is None:
        return []
    out = []
    if gravity > 0 and not b.gravity:
        out.append(
            f"`gravity` must be 0 with backend {backend!r}, got {gravity!r} "
            f"(backend {b.instead!r} integrates under gravity)"
        )
    if event_states and not b.event_states:
        out.append(
            f"`event_states` must be false with backend {backend!r}, got true "
            f"(backend {b.instead!r} keeps the states at events)"
        )
    if damped and not b.damping:
        out.append(
            f"`[damping] model` must be 'none' with backend {backend!r} "
            f"(backend {b.instead!r} integrates damped contacts)"
        )
    if not wall and not b.free_chain:
        out.append(
            f"`[wall] none` must be false with backend {backend!r}, got true "
            f"(backend {b.instead!r} integrates chains without a wall)"
        )
    if method is not None and method not in b.methods:
        rule = " or ".join(repr(m) for m in b.methods)
        out.append(f"`method` must be {rule} with backend {backend!r}, got {method!r}")
    if nonlinear_solver not in (None, "auto") and nonlinear_solver not in b.nonlinear_solvers:
        rule = " or ".join(repr(s) for s in (*b.nonlinear_solvers, "auto"))
        why = f" ({b.why})" if b.why else ""
        out.append(
            f"`nonlinear_solver` must be {rule} with backend {backend!r}, "
            f"got {nonlinear_solver!r}{why}"
        )
    return out
