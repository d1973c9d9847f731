"""The chain as a first-order ODE: state layout, right-hand side, invariants.

No solver is imported here.  Every integrator builds on :class:`System` and on the
kernels below, which all call the one contact law of :mod:`hertzode.model.contact`.

State layout
------------
The state vector ``y`` has ``2 N + 1`` entries, interleaved per contact so that the
Jacobian is tridiagonal (``lband = uband = 1``)::

    y[0]        J      wall impulse, N s (the time integral of the wall force)
    y[1 + 2 j]  z_j    overlap of contact j, m (j = 0: wall and grain 1)
    y[2 + 2 j]  u_j    velocity of grain j+1 relative to free flight, m/s

Overlaps are state variables, not differences of positions: ahead of the wave they
fall super-exponentially (1e-20, 1e-200 m, ...) and keep their full relative
precision this way, whereas x_{i+1} - x_i near 0.1 m carries only ~1e-17 m.
For the same reason velocities are stored relative to free flight,
``v_j(t) = v_j(0) - g t + u_j``: ahead of the wave ``u_j`` is tiny and exact, so the
closing speed ``u_{j-1} - u_j`` is exact too.  ``v`` is positive away from the wall.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from .contact import (
    contact_force,
    hertz_energy,
    hertz_force,
    pair_stiffness,
    rigid_wall_stiffness,
    wall_stiffness,
)
from .damping import LAW_NONE, damping_law, damping_prefactors

if TYPE_CHECKING:  # the configuration imports this module for its whole-case limits
    from .params import Case

__all__ = [
    "ContactScales",
    "System",
    "absent_wall_distance",
    "build_system",
    "closing_speed",
    "closing_speeds_of",
    "contact_forces",
    "contact_scales",
    "damped_contact_forces",
    "dissipation_rates",
    "energy",
    "forces_of",
    "from_state",
    "initial_state",
    "momentum",
    "rhs",
]

#: The exact constant of tau_0: sqrt(pi) Gamma(7/5) / Gamma(9/10).
TAU0_CONSTANT = math.sqrt(math.pi) * math.gamma(1.4) / math.gamma(0.9)


@dataclass(frozen=True, eq=False)
class System:
    """Resolved arrays of a chain collision, SI units.

    Attributes
    ----------
    mass : ndarray, shape (N,)
        Grain masses, kg.
    radius : ndarray, shape (N,)
        Grain radii, m.
    stiffness : ndarray, shape (N,)
        Contact stiffness, N/m^1.5; index 0 is the wall contact (k_0), index i the
        contact of grains i and i+1.
    velocity0 : ndarray, shape (N,)
        Initial velocities, m/s, positive away from the wall.
    overlap0 : ndarray, shape (N,)
        Initial overlaps, m (negative = gap).
    gravity : float
        Acceleration toward the wall, m/s^2.
    k_grain : float
        Reference grain-grain stiffness k_g, N/m^1.5 (median of the inner contacts;
        for N = 1 the pair stiffness of grain 1 with its own kind).
    m_ref, v_ref : float
        Reference mass (median, kg) and speed (largest initial speed, m/s).
    damping : ndarray, shape (N,), optional
        Damping prefactor a_j of every contact, N s/m^(1+p) (eta_j(z) = a_j z^p,
        :mod:`hertzode.model.damping`); zeros (the default) for an undamped chain.
    damping_law : int
        The code of the power p (``hertzode.model.damping.LAW_*``); 0: undamped.
    wall : bool
        Whether there is a wall.  Without one (``[wall] none = true``) contact 0 has
        k_0 = 0 and starts :func:`absent_wall_distance` open, so that it can never
        close; positions are then measured from grain 1's surface at t = 0
        (:func:`from_state`).
    """

    mass: np.ndarray
    radius: np.ndarray
    stiffness: np.ndarray
    velocity0: np.ndarray
    overlap0: np.ndarray
    gravity: float
    k_grain: float
    m_ref: float
    v_ref: float
    damping: np.ndarray | None = None
    damping_law: int = LAW_NONE
    wall: bool = True

    def __post_init__(self) -> None:
        if self.damping is None:
            object.__setattr__(self, "damping", np.zeros(self.mass.size))
        else:
            object.__setattr__(self, "damping", np.asarray(self.damping, dtype=np.float64))
        object.__setattr__(self, "damping_law", int(self.damping_law))

    @property
    def damped(self) -> bool:
        """Whether any contact is damped."""
        return self.damping_law != LAW_NONE

    @property
    def n(self) -> int:
        """Number of grains N (= number of contacts, the wall one included)."""
        return int(self.mass.size)

    @property
    def n_state(self) -> int:
        """Length of the state vector, 2 N + 1."""
        return 2 * self.n + 1

    @property
    def n_sample(self) -> int:
        """Length of a sample row: the state, then for a damped chain the energy each
        contact has dissipated (N more), 2 N + 1 or 3 N + 1."""
        return self.n_state + (self.n if self.damped else 0)

    @property
    def gap_total(self) -> float:
        """The sum of the initial gaps, m: of every contact, the wall's included, and
        without a wall (contact 0 far open, :func:`absent_wall_distance`) of the others."""
        return _gap_sum(self.overlap0[0 if self.wall else 1 :])

    @property
    def length_scale(self) -> float:
        """L = (5 m v0^2 / (4 k_g))^(2/5), m: the overlap scale of the chain."""
        return (5.0 * self.m_ref * self.v_ref**2 / (4.0 * self.k_grain)) ** 0.4

    @property
    def wall_length_scale(self) -> float:
        """delta_max of grain 1 alone on the wall, (5 m_1 v^2 / (4 k_0))^(2/5), m
        (:attr:`length_scale` without a wall)."""
        if not self.wall:
            return self.length_scale
        return (5.0 * self.mass[0] * self.v_ref**2 / (4.0 * self.stiffness[0])) ** 0.4

    @property
    def time_scale(self) -> float:
        """T = L / v0, s."""
        return self.length_scale / self.v_ref

    @property
    def force_scale(self) -> float:
        """F* = k_g L^(3/2), N."""
        return self.k_grain * self.length_scale**1.5


def build_system(case: Case) -> System:
    """Resolve a :class:`~hertzode.model.params.Case` into the arrays the kernels use."""
    grains = case.chain.grains
    n = len(grains)
    mass = np.array([g.mass for g in grains], dtype=np.float64)
    radius = np.array([g.radius for g in grains], dtype=np.float64)
    ymod = np.array([g.plane_modulus for g in grains], dtype=np.float64)
    k = np.empty(n, dtype=np.float64)
    wall = case.wall
    if wall.kind == "none":
        k[0] = 0.0
    elif wall.kind == "stiffness":
        k[0] = wall.stiffness
    elif wall.kind == "material":
        k[0] = wall_stiffness(ymod[0], wall.material.plane_modulus, radius[0])
    else:
        k[0] = rigid_wall_stiffness(ymod[0], radius[0])
    for i in range(1, n):
        k[i] = pair_stiffness(ymod[i - 1], ymod[i], radius[i - 1], radius[i])
    k_grain = (
        float(np.median(k[1:])) if n > 1 else pair_stiffness(ymod[0], ymod[0], radius[0], radius[0])
    )
    speeds = np.array(case.initial.speeds(n), dtype=np.float64)
    overlap0 = np.array(case.initial.contact_overlaps(n), dtype=np.float64)
    system = System(
        damping=damping_prefactors(case.damping, mass, radius, k),
        damping_law=damping_law(case.damping),
        mass=mass,
        radius=radius,
        stiffness=k,
        velocity0=-speeds,
        overlap0=overlap0,
        gravity=float(case.gravity),
        k_grain=k_grain,
        m_ref=float(np.median(mass)),
        v_ref=_speed_scale(speeds, overlap0, float(case.gravity)),
        wall=wall.present,
    )
    if not system.wall:
        system.overlap0[0] = -absent_wall_distance(system, case.end_time)
    return system


def _speed_scale(speeds: np.ndarray, overlap0: np.ndarray, gravity: float) -> float:
    """v_ref, m/s: the largest initial speed, or for grains dropped from rest under
    gravity the speed sqrt(2 g h) of a fall through all the gaps h (shapes (N,))."""
    v = float(np.abs(speeds).max())
    if v > 0.0:
        return v
    return math.sqrt(2.0 * gravity * _gap_sum(overlap0))


def _gap_sum(overlaps: np.ndarray) -> float:
    """The sum of the gaps (negative overlaps) among ``overlaps``, m."""
    return float(-np.minimum(overlaps, 0.0).sum())


def absent_wall_distance(system: System, end_time: float | None = None) -> float:
    """How far open contact 0 of a chain without a wall starts, m: so far that it cannot
    close before the run ends.

    No grain is faster than sqrt(2 E / m_min), E the initial kinetic and elastic energy
    (no gravity without a wall; damping only lowers it).  The distance is 10 times what
    that speed covers by :func:`time_cap` (or ``end_time``, s, if later), at least
    1 m, rounded up to a power of 2.  Contact 0 carries no force (k_0 = 0) and its
    overlap no physics; the distance only keeps it from ever closing.
    """
    z = np.maximum(system.overlap0[1:], 0.0)
    elastic = float((0.4 * system.stiffness[1:] * z**2.5).sum())
    kinetic = float(0.5 * (system.mass * system.velocity0**2).sum())
    fastest = math.sqrt(2.0 * (kinetic + elastic) / float(system.mass.min()))
    t = max(time_cap(system), end_time or 0.0)
    return 2.0 ** math.ceil(math.log2(max(1.0, 10.0 * fastest * t)))


@dataclass(frozen=True, eq=False)
class ContactScales:
    """Every contact's Hertz scales, as base-10 logarithms (they cannot overflow).

    For contact j with stiffness k_j, the lighter of its grains' masses m_j (grain 1's
    for the wall) and a speed v: the compression z_j = (5 m_j v^2 / (4 k_j))^(2/5), the
    time z_j / v and the force k_j z_j^(3/2).  For a mono-dispersed chain these are the
    chain's scales L, T = L / v0 and F* = k_g L^(3/2) for every grain contact, and
    delta_max, its time and force for the wall; a light impurity has shorter ones, as
    its motion is faster.

    Attributes
    ----------
    speed : float
        v, m/s.
    log_compression, log_time, log_force : ndarray, shape (N,)
        log10 of z_j (m), z_j / v (s) and k_j z_j^(3/2) (N); index 0 is the wall.
    log_radius : ndarray, shape (N,)
        log10 of the smaller radius of each contact's grains (R_1 for the wall), m.
    lighter_mass : ndarray, shape (N,)
        m_j, kg.
    """

    speed: float
    log_compression: np.ndarray
    log_time: np.ndarray
    log_force: np.ndarray
    log_radius: np.ndarray
    lighter_mass: np.ndarray

    @property
    def shortest_time(self) -> tuple[float, int]:
        """The shortest contact time scale (s) and its contact."""
        j = int(np.nanargmin(self.log_time))
        return float(10.0 ** self.log_time[j]), j


def contact_scales(system: System, speed: float | None = None) -> ContactScales:
    """The Hertz scales of every contact (:class:`ContactScales`).

    Parameters
    ----------
    system : System
        Stiffnesses must be finite and > 0 (but k_0 = 0 without a wall: contact 0's
        scales are then NaN).
    speed : float, optional
        v, m/s (> 0); default the largest initial speed ``system.v_ref``.
    """
    v = system.v_ref if speed is None else float(speed)
    m = np.empty(system.n)
    m[0] = system.mass[0]
    m[1:] = np.minimum(system.mass[:-1], system.mass[1:])
    r = np.empty(system.n)
    r[0] = system.radius[0]
    r[1:] = np.minimum(system.radius[:-1], system.radius[1:])
    log_v = math.log10(v)
    k = (
        system.stiffness
        if system.wall
        else np.where(np.arange(system.n) == 0, np.nan, system.stiffness)
    )
    log_k = np.log10(k)
    log_z = 0.4 * (math.log10(1.25) + np.log10(m) - log_k) + 0.8 * log_v
    return ContactScales(
        speed=v,
        log_compression=log_z,
        log_time=log_z - log_v,
        log_force=log_k + 1.5 * log_z,
        log_radius=np.log10(r),
        lighter_mass=m,
    )


def time_cap(system: System) -> float:
    """Where a run without an end time gives up, s: far beyond any collision.

    10^4 (N + 10) times the longer of the chain's and the wall's time scales, plus 100
    times the time the slowest moving grain needs to cross all the gaps.
    """
    gaps = system.gap_total
    speeds = np.abs(system.velocity0)
    moving = speeds[speeds > 0.0]
    slowest = moving.min() if moving.size else system.v_ref  # (dropped from rest)
    scale = max(system.time_scale, system.wall_length_scale / system.v_ref)
    return 1e4 * (system.n + 10) * scale + 100.0 * gaps / slowest


def collision_over(
    velocity: np.ndarray,
    overlap: np.ndarray,
    speed_tol: float = 0.0,
    closed: np.ndarray | None = None,
    wall: bool = True,
) -> bool:
    """True when no contact can ever be loaded again (no gravity): no closed contact's
    overlap is positive, grain 1 does not move toward the wall (if there is one) and the
    velocities do not decrease away from it, the last two within ``speed_tol`` (m/s).

    A pair approaching at less than ``speed_tol`` could still meet, but what it could
    exchange is bounded by that speed: hertzode's reference passes its velocity
    tolerance, so that the end is not decided by round-off (three equal grains at 0.1,
    0 and -0.1 m/s end with grain 1 at -1.3e-14 m/s and would otherwise never end).

    Parameters
    ----------
    velocity : ndarray, shape (N,)
        Grain velocities, m/s, positive away from the wall.
    overlap : ndarray, shape (N,)
        Contact overlaps, m (contact 0 = the wall).
    speed_tol : float
        m/s (>= 0).
    closed : ndarray of int8, shape (N,), optional
        Contact modes; an open contact's overlap does not count (it is zero at the
        located opening).  Default: every contact counts.
    wall : bool
        Whether there is a wall (:attr:`System.wall`): without one grain 1 may move
        either way.
    """
    loaded = overlap > 0.0 if closed is None else (closed != 0) & (overlap > 0.0)
    return bool(
        (velocity[0] >= -speed_tol or not wall)
        and not loaded.any()
        and (np.diff(velocity) >= -speed_tol).all()
    )


def initial_state(system: System) -> np.ndarray:
    """The state vector at t = 0, shape (2 N + 1,)."""
    y = np.zeros(system.n_state)
    y[1::2] = system.overlap0
    return y


def initial_closed(system: System) -> np.ndarray:
    """Contact modes at t = 0 (1 = closed), shape (N,), int8.

    A contact that starts touching (overlap exactly 0) is closed if its grains approach
    or move together (closing speed >= 0): in exact arithmetic it is loaded the moment
    the motion starts.  If they move apart it starts open, as does a gap: it would
    open at t = 0 anyway, and no opening event is logged for it.
    """
    s = np.empty(system.n)
    closing_speeds(0.0, initial_state(system), system.velocity0, system.gravity, s)
    z = system.overlap0
    return ((z > 0.0) | ((z == 0.0) & (s >= 0.0))).astype(np.int8)


#: from this many grains :func:`rhs` takes its vectorised loop (measured crossover: the
#: running loop is faster below 28 grains, the vectorised one 2.6 times faster
#: at 2000)
VECTOR_RHS_MIN = 28


@numba.njit(cache=True, error_model="numpy")
def rhs(t, y, yp, mass, stiffness, closed, velocity0, gravity, damping, law):
    """Right-hand side dy/dt of the chain ODE (fills ``yp`` in place).

    Parameters
    ----------
    t : float
        Time, s.
    y : ndarray, shape (2 N + 1,)
        State (see the module docstring).
    yp : ndarray, shape (2 N + 1,)
        Output: dy/dt.
    mass, stiffness, velocity0 : ndarray, shape (N,)
        As in :class:`System`.
    closed : ndarray of int8, shape (N,)
        Contact modes; an open contact carries no force even if its overlap has
        crept above zero before its closing event is located.
    gravity : float
        Acceleration toward the wall, m/s^2.
    damping : ndarray, shape (N,)
        Damping prefactors (:attr:`System.damping`); not read if ``law`` is 0.
    law : int
        :attr:`System.damping_law`.

    Notes
    -----
    A damped chain (``law`` not 0) takes one running loop with the damped contact
    law (:func:`hertzode.model.contact.contact_force`).  Undamped, two loops give
    bit-identical values (the same operations on each component):
    below :data:`VECTOR_RHS_MIN` grains one running loop computes each contact force
    once; from there a loop without carried values computes each interior force twice
    (once for each of its grains) and the compiler vectorises it (square roots and
    divisions eight at a time), 2.6 times faster at 2000 grains.
    """
    if law != 0:
        _rhs_damped(t, y, yp, mass, stiffness, closed, velocity0, gravity, damping, law)
    elif mass.size < VECTOR_RHS_MIN:
        _rhs_running(t, y, yp, mass, stiffness, closed, velocity0, gravity)
    else:
        _rhs_vectorised(t, y, yp, mass, stiffness, closed, velocity0, gravity)


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_running(t, y, yp, mass, stiffness, closed, velocity0, gravity):
    """:func:`rhs` in one loop that carries each contact force to the next grain."""
    n = mass.size
    f = hertz_force(stiffness[0], y[1]) if closed[0] != 0 else 0.0
    yp[0] = f
    yp[1] = -(velocity0[0] - gravity * t + y[2])
    for j in range(n):
        if j > 0:
            yp[1 + 2 * j] = (velocity0[j - 1] - velocity0[j]) + (y[2 * j] - y[2 + 2 * j])
        if j + 1 < n:
            f_next = hertz_force(stiffness[j + 1], y[3 + 2 * j]) if closed[j + 1] != 0 else 0.0
        else:
            f_next = 0.0
        yp[2 + 2 * j] = (f - f_next) / mass[j]
        f = f_next


@numba.njit(cache=True, error_model="numpy")
def _rhs_damped(t, y, yp, mass, stiffness, closed, velocity0, gravity, damping, law):
    """:func:`rhs` of a damped chain: one running loop, each contact's closing speed
    computed first (it is dz_j/dt) and then its force."""
    n = mass.size
    w = -(velocity0[0] - gravity * t + y[2])
    yp[1] = w
    f = contact_force(stiffness[0], damping[0], law, y[1], w) if closed[0] != 0 else 0.0
    yp[0] = f
    for j in range(n):
        if j + 1 < n:
            w = (velocity0[j] - velocity0[j + 1]) + (y[2 + 2 * j] - y[4 + 2 * j])
            yp[3 + 2 * j] = w
            on = closed[j + 1] != 0
            f_next = (
                contact_force(stiffness[j + 1], damping[j + 1], law, y[3 + 2 * j], w) if on else 0.0
            )
        else:
            f_next = 0.0
        yp[2 + 2 * j] = (f - f_next) / mass[j]
        f = f_next


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rhs_vectorised(t, y, yp, mass, stiffness, closed, velocity0, gravity):
    """:func:`rhs` for N >= 3 in a loop without carried values (each interior force
    computed for both its grains), which the compiler vectorises."""
    n = mass.size
    f0 = hertz_force(stiffness[0], y[1]) if closed[0] != 0 else 0.0
    f1 = hertz_force(stiffness[1], y[3]) if closed[1] != 0 else 0.0
    yp[0] = f0
    yp[1] = -(velocity0[0] - gravity * t + y[2])
    yp[2] = (f0 - f1) / mass[0]
    for j in range(1, n - 1):
        za = y[1 + 2 * j]  # (loaded outside the conditionals: a load made conditional
        zb = y[3 + 2 * j]  # stops the vectoriser)
        fa = hertz_force(stiffness[j], za) if closed[j] != 0 else 0.0
        fb = hertz_force(stiffness[j + 1], zb) if closed[j + 1] != 0 else 0.0
        yp[1 + 2 * j] = (velocity0[j - 1] - velocity0[j]) + (y[2 * j] - y[2 + 2 * j])
        yp[2 + 2 * j] = (fa - fb) / mass[j]
    k = n - 1
    f_last = hertz_force(stiffness[k], y[1 + 2 * k]) if closed[k] != 0 else 0.0
    yp[1 + 2 * k] = (velocity0[k - 1] - velocity0[k]) + (y[2 * k] - y[2 + 2 * k])
    yp[2 + 2 * k] = (f_last - 0.0) / mass[k]


@numba.njit(cache=True)
def closing_speeds(t, y, velocity0, gravity, out):
    """Closing speed dz_j/dt of every contact, m/s, into ``out`` (shape (N,)); see
    :func:`overlaps_and_speeds`, which the step loops call."""
    overlaps_and_speeds(t, y, velocity0, gravity, np.empty(velocity0.size), out)


@numba.njit(cache=True)
def overlaps_and_speeds(t, y, velocity0, gravity, z_out, s_out):
    """Overlaps (m) and closing speeds dz_j/dt (m/s) of every contact into ``z_out`` and
    ``s_out`` (shape (N,)), in one pass over ``y``.

    The same operations as :func:`rhs` (the speeds are bit-identical to its
    ``dz_j/dt``).  Each relative velocity is read once and carried to the next
    contact: a loop reading ``y`` with stride 2 at two offsets is slower (the compiler
    does not vectorise it).
    """
    n = velocity0.size
    u_prev = y[2]
    z_out[0] = y[1]
    s_out[0] = -(velocity0[0] - gravity * t + u_prev)
    for j in range(1, n):
        z = y[1 + 2 * j]
        u = y[2 + 2 * j]
        z_out[j] = z
        s_out[j] = (velocity0[j - 1] - velocity0[j]) + (u_prev - u)
        u_prev = u


@numba.njit(cache=True)
def contact_forces(stiffness, overlap):
    """Hertz forces of overlaps, N.

    Parameters
    ----------
    stiffness : ndarray, shape (N,)
    overlap : ndarray, shape (..., N)

    Returns
    -------
    ndarray, shape (..., N)
    """
    z = overlap.reshape(-1, stiffness.size)
    out = np.empty_like(z)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            out[i, j] = hertz_force(stiffness[j], z[i, j])
    return out.reshape(overlap.shape)


@numba.njit(cache=True)
def contact_energies(stiffness, overlap):
    """Elastic energy of each contact, J; shapes as :func:`contact_forces`."""
    z = overlap.reshape(-1, stiffness.size)
    out = np.empty_like(z)
    for i in range(z.shape[0]):
        for j in range(z.shape[1]):
            out[i, j] = hertz_energy(stiffness[j], z[i, j])
    return out.reshape(overlap.shape)


@numba.njit(cache=True, error_model="numpy")
def dissipation_rates(t, y, out, stiffness, closed, velocity0, gravity, damping, law):
    """The power each damped contact dissipates, (F_j - k_j z_j^(3/2)) dz_j/dt, W.

    For a closed contact with z_j > 0 that is a_j z_j^p w_j^2 >= 0 (the damping
    force times the closing speed w_j), or with ``limit`` where the force is held at
    0, -k_j z_j^(3/2) w_j >= 0 (w_j < 0 there); 0 for an open one.  Kinetic + elastic +
    gravitational energy falls at the sum of these rates, so their time integrals, the
    energy each contact has dissipated, close the energy balance of a damped chain.

    Parameters
    ----------
    t : float
        Time, s.
    y : ndarray, shape (2 N + 1,)
        State.
    out : ndarray, shape (N,)
        Output, W.
    stiffness, closed, velocity0, gravity, damping, law
        As in :func:`rhs`.
    """
    for j in range(velocity0.size):
        z = y[1 + 2 * j]
        if closed[j] != 0 and z > 0.0:
            w = closing_speed(j, t, y, velocity0, gravity)
            elastic = hertz_force(stiffness[j], z)
            out[j] = (contact_force(stiffness[j], damping[j], law, z, w) - elastic) * w
        else:
            out[j] = 0.0


@numba.njit(cache=True)
def damped_contact_forces(stiffness, damping, law, overlap, speed):
    """Damped contact forces (:func:`hertzode.model.contact.contact_force`), N.

    Parameters
    ----------
    stiffness, damping : ndarray, shape (N,)
    law : int
    overlap, speed : ndarray, shape (n_times, N)
        Overlaps (m) and closing speeds (m/s).

    Returns
    -------
    ndarray, shape (n_times, N)
    """
    out = np.empty_like(overlap)
    for i in range(overlap.shape[0]):
        for j in range(overlap.shape[1]):
            out[i, j] = contact_force(stiffness[j], damping[j], law, overlap[i, j], speed[i, j])
    return out


def closing_speeds_of(velocity) -> np.ndarray:
    """Closing speeds dz_j/dt of velocities, m/s: -v_1 for the wall, v_(j-1) - v_j.

    Shapes: velocity (n_times, N) m/s, positive away from the wall; returns the same.
    """
    v = np.asarray(velocity, dtype=np.float64)
    w = np.empty_like(v)
    w[..., 0] = -v[..., 0]
    w[..., 1:] = v[..., :-1] - v[..., 1:]
    return w


def forces_of(system: System, overlap, velocity) -> np.ndarray:
    """Contact forces of overlaps and velocities, N, with the system's damping.

    Shapes: overlap, velocity (n_times, N); returns (n_times, N).
    """
    z = np.ascontiguousarray(overlap, dtype=np.float64)
    if not system.damped:
        return contact_forces(system.stiffness, z)
    w = np.ascontiguousarray(closing_speeds_of(velocity))
    return damped_contact_forces(system.stiffness, system.damping, system.damping_law, z, w)


def from_state(system: System, t, y) -> dict[str, np.ndarray]:
    """Physical quantities from states.

    Parameters
    ----------
    system : System
    t : array_like, shape (n_times,)
        Times, s.
    y : array_like, shape (n_times, 2 N + 1)
        States.

    Returns
    -------
    dict
        ``position`` (n_times, N) m, centre of each grain measured from the wall;
        ``velocity`` (n_times, N) m/s, positive away from the wall; ``overlap``
        (n_times, N) m; ``force`` (n_times, N) N; ``wall_impulse`` (n_times,) N s.
    """
    t = np.asarray(t, dtype=np.float64)
    # (sample rows of a damped chain carry the dissipated energies after the state)
    y = np.asarray(y, dtype=np.float64)
    width = y.size // t.size if t.size else system.n_state
    y = y.reshape(t.size, width)[:, : system.n_state]
    z = np.ascontiguousarray(y[:, 1::2])
    u = y[:, 2::2]
    v = system.velocity0[None, :] - system.gravity * t[:, None] + u
    r = system.radius
    # x_1 = R_1 - z_0;  x_{j+1} = x_j + R_j + R_{j+1} - z_j
    spacing = np.empty_like(z)
    spacing[:, 0] = r[0] - z[:, 0]
    spacing[:, 1:] = (r[:-1] + r[1:])[None, :] - z[:, 1:]
    position = np.cumsum(spacing, axis=1)
    if not system.wall:
        position = _free_positions(system, t, v, position)
    return {
        "position": position,
        "velocity": v,
        "overlap": z,
        "force": forces_of(system, z, v),
        "wall_impulse": y[:, 0].copy(),
    }


def _free_positions(system: System, t, velocity, position) -> np.ndarray:
    """Positions of a chain without a wall, measured from grain 1's surface at t = 0.

    Its centre of mass moves at the constant P / M (no external force), exactly; the
    grains sit about it as their overlaps place them.  Contact 0's overlap, far from
    zero (:func:`absent_wall_distance`), does not enter.
    """
    m = system.mass
    inner = position - position[:, :1]  # x_i - x_1 from the overlaps of contacts >= 1
    x1_0 = system.radius[0]
    inner0 = np.concatenate(
        ([0.0], np.cumsum(system.radius[:-1] + system.radius[1:] - system.overlap0[1:]))
    )
    centre0 = x1_0 + (m * inner0).sum() / m.sum()
    drift = (m * system.velocity0).sum() / m.sum()
    centre = centre0 + drift * np.asarray(t)[:, None]
    return centre - (m * inner).sum(axis=1, keepdims=True) / m.sum() + inner


def energy(system: System, velocity, overlap, position) -> np.ndarray:
    """Total energy, J: kinetic + Hertz elastic + gravitational (m g x).

    Shapes: velocity, overlap, position (n_times, N); returns (n_times,).
    """
    kinetic = 0.5 * (system.mass * np.asarray(velocity) ** 2).sum(axis=-1)
    elastic = contact_energies(system.stiffness, np.ascontiguousarray(overlap)).sum(axis=-1)
    potential = system.gravity * (system.mass * np.asarray(position)).sum(axis=-1)
    return kinetic + elastic + potential


def momentum(system: System, velocity) -> np.ndarray:
    """Total momentum sum(m_i v_i), N s, positive away from the wall; shape (n_times,)."""
    return (system.mass * np.asarray(velocity)).sum(axis=-1)


@numba.njit(cache=True)
def closing_speed(j, t, y, velocity0, gravity):
    """dz_j/dt of contact ``j`` at state ``y``, m/s: the same operations as :func:`rhs`."""
    if j == 0:
        return -(velocity0[0] - gravity * t + y[2])
    return (velocity0[j - 1] - velocity0[j]) + (y[2 * j] - y[2 + 2 * j])


@numba.njit(cache=True)
def _force(j, t, y, stiffness, closed, velocity0, gravity, damping, law):
    n = stiffness.size
    if j >= n or not closed[j]:
        return 0.0
    if law == 0:
        return hertz_force(stiffness[j], y[1 + 2 * j])
    w = closing_speed(j, t, y, velocity0, gravity)
    return contact_force(stiffness[j], damping[j], law, y[1 + 2 * j], w)


@numba.njit(cache=True)
def contact_rates(t, y, j, mass, stiffness, closed, velocity0, gravity, damping, law):
    """Overlap, closing speed and closing acceleration of contact ``j``, in O(1).

    ``damping`` and ``law`` as in :func:`rhs` (``damping`` not read if ``law`` is 0).

    Returns
    -------
    z, s, ds : float
        z_j (m), dz_j/dt (m/s) and d^2 z_j/dt^2 (m/s^2) at state ``y``.
    """
    z = y[1 + 2 * j]
    f_j = _force(j, t, y, stiffness, closed, velocity0, gravity, damping, law)
    f_next = _force(j + 1, t, y, stiffness, closed, velocity0, gravity, damping, law)
    acc_j = (f_j - f_next) / mass[j]
    s = closing_speed(j, t, y, velocity0, gravity)
    if j == 0:
        ds = gravity - acc_j
    else:
        f_prev = _force(j - 1, t, y, stiffness, closed, velocity0, gravity, damping, law)
        acc_prev = (f_prev - f_j) / mass[j - 1]
        ds = acc_prev - acc_j
    return z, s, ds


@numba.njit(cache=True)
def closing_rates(t, y, mass, stiffness, closed, velocity0, gravity, damping, law, out):
    """d^2 z_j/dt^2 of every contact, m/s^2, into ``out`` (shape (N,)), in one pass.

    The rates :func:`contact_rates` gives contact by contact (the same forces and
    accelerations), each force computed once: O(N).  ``mass``, ``stiffness``, ``closed``,
    ``velocity0``, ``damping`` (shape (N,)), ``gravity`` and ``law`` as in :func:`rhs`.
    """
    n = stiffness.size
    f_j = _force(0, t, y, stiffness, closed, velocity0, gravity, damping, law)
    acc_prev = 0.0
    for j in range(n):
        f_next = _force(j + 1, t, y, stiffness, closed, velocity0, gravity, damping, law)
        acc_j = (f_j - f_next) / mass[j]
        out[j] = gravity - acc_j if j == 0 else acc_prev - acc_j
        acc_prev = acc_j
        f_j = f_next
