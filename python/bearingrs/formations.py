"""Formation generators: lattices, rings and random geometric graphs from 3 to 10^6 agents,
and complete lattice scenarios for benchmarks.

Each generator returns ``(formation, positions)``: a :class:`~bearingrs.Formation` whose
bearings are those of the nominal ``positions`` ``(n, d)``, with leaders for which ``B_ff``
is nonsingular (Assumption 1). The generators run in the Rust core, in time and memory
linear in ``n``, and number the agents so that neighbours are close in numbering (row-major
lattices, ring order, cell order for random points), which keeps the closed loop's memory
accesses local.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import _core
from ._arrays import positive_scalar
from .errors import InvalidInput
from .formation import Formation
from .leader import LeaderSystem
from .models import ConsistentPlanar, Model, PointMass, SeedPlanar
from .scenario import Controller, Initial, Scenario

#: Up to this many followers :func:`lattice_scenario` sets the observer gain from
#: ``lambda_min(L_ff)``; above it a fixed gain keeps the step size usable (the exact gain grows
#: like ``n``). ``lambda_min(L_ff)`` itself is cheap at any size (sparse Lanczos above 600 rows).
EXACT_GAIN_LIMIT = 1000

#: Observer gain of :func:`lattice_scenario` above :data:`EXACT_GAIN_LIMIT` followers.
LARGE_OBSERVER_GAIN = 10.0

#: ``2 lambda_min(L_ff) mu`` that :func:`lattice_scenario` aims at when it can compute
#: ``lambda_min(L_ff)`` (the paper needs more than 1).
GAIN_MARGIN = 1.5

_MAX_INDEX = 2**63 - 1


def _count(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInput(f"{name}: {value!r}; expected an integer >= {minimum}")
    v = int(value)
    if v < minimum or v > _MAX_INDEX:
        raise InvalidInput(f"{name}: {v}; expected an integer >= {minimum}")
    return v


def _seed(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InvalidInput(f"seed: {value!r}; expected an integer in [0, 2**64)")
    v = int(value)
    if not 0 <= v < 2**64:
        raise InvalidInput(f"seed: {v}; expected an integer in [0, 2**64)")
    return v


def _wrap(out: tuple[Any, np.ndarray]) -> tuple[Formation, np.ndarray]:
    core, positions = out
    return Formation._wrap(core), positions


def _leader_spacing(value: Any) -> int | None:
    return None if value is None else _count("leader_spacing", value, 2)


def lattice_2d(
    nx: int, ny: int, spacing: float = 1.0, leader_spacing: int | None = None
) -> tuple[Formation, np.ndarray]:
    """An ``nx x ny`` grid of side ``spacing`` with edges along both axes and the diagonal
    ``(x, y) - (x+1, y+1)`` of every cell: ``nx ny`` agents and
    ``(nx-1) ny + nx (ny-1) + (nx-1)(ny-1)`` edges, triangulated and hence bearing rigid.

    Agent ``y nx + x`` is at ``spacing * (x, y)`` (row-major). ``nx, ny >= 2``.

    Leaders, ``leader_spacing=None`` (default): the corners ``(0, 0)`` and ``(nx-1, ny-1)``,
    agents ``0`` and ``n-1``; two leaders at distinct positions make ``B_ff`` of a
    bearing-rigid formation nonsingular, but every follower is then far from a leader and
    ``lambda_min(B_ff)``, ``lambda_min(L_ff)`` fall like ``1/n`` (1.4e-7 and 1.1e-6 at
    1000 x 1000).

    ``leader_spacing=k`` (an integer >= 2): one leader per ``k x k`` block. The lattice is
    cut into blocks of ``k`` agents along each axis from ``(0, 0)``, the last block along an
    axis holding what remains, and each block's leader is at its centre, coordinate
    ``start + (side - 1) // 2`` per axis: ``ceil(nx/k) * ceil(ny/k)`` leaders, plus the
    corner ``n-1`` when one block covers the lattice (Assumption 1 needs two). Both
    eigenvalues are then bounded below in terms of ``k`` alone: measured on lattices of
    64 x 64 to 1000 x 1000, ``lambda_min(B_ff)`` is about 0.062 for ``k = 4``, 0.015 for
    ``k = 8`` and 0.003 for ``k = 16``, ``lambda_min(L_ff)`` about 0.33, 0.065 and 0.013
    (both rise slightly with the lattice towards these values); see
    :meth:`~bearingrs.Formation.laplacian_ff_cell_bound` for a proven bound on the latter.
    """
    return _wrap(
        _core.generate_lattice_2d(
            _count("nx", nx, 2),
            _count("ny", ny, 2),
            positive_scalar("spacing", spacing),
            _leader_spacing(leader_spacing),
        )
    )


def lattice_3d(
    nx: int, ny: int, nz: int, spacing: float = 1.0, leader_spacing: int | None = None
) -> tuple[Formation, np.ndarray]:
    """An ``nx x ny x nz`` grid of side ``spacing`` with edges along the three axes and one
    diagonal on every face (``(x,y,z)`` to ``(x+1,y+1,z)``, ``(x+1,y,z+1)``, ``(x,y+1,z+1)``):
    bearing rigid in 3-D.

    Agent ``(z ny + y) nx + x`` is at ``spacing * (x, y, z)``. ``nx, ny, nz >= 2``.

    Leaders, ``leader_spacing=None`` (default): the corners ``(0, 0, 0)`` and
    ``(nx-1, ny-1, nz-1)`` (two suffice in any dimension for a bearing-rigid formation).
    ``leader_spacing=k`` (an integer >= 2): one leader at the centre of each ``k x k x k``
    block, placed as in :func:`lattice_2d`: ``ceil(nx/k) * ceil(ny/k) * ceil(nz/k)``
    leaders (plus the far corner when one block covers the lattice).
    """
    return _wrap(
        _core.generate_lattice_3d(
            _count("nx", nx, 2),
            _count("ny", ny, 2),
            _count("nz", nz, 2),
            positive_scalar("spacing", spacing),
            _leader_spacing(leader_spacing),
        )
    )


def ring(n: int, radius: float = 1.0, chords: int = 2) -> tuple[Formation, np.ndarray]:
    """A regular ``n``-gon of circumradius ``radius`` (agent ``a`` at angle ``2 pi a / n``),
    each agent joined to its next ``chords`` neighbours: ``n chords`` edges (``n (chords-1)
    + n/2`` when ``2 chords = n``).

    With ``chords >= 2`` the ring is bearing rigid and the leaders are agents ``0`` and
    ``n // 2``. A plain cycle (``chords = 1``) is flexible; then every even agent is a
    leader, so that each follower is fixed by its two bearings. ``n >= 3``,
    ``1 <= chords <= n // 2``.
    """
    return _wrap(
        _core.generate_ring(
            _count("n", n, 3), positive_scalar("radius", radius), _count("chords", chords, 1)
        )
    )


def random_geometric(
    n: int, dim: int = 2, radius: float | None = None, seed: int = 0
) -> tuple[Formation, np.ndarray]:
    """``n`` points uniform in the unit cube ``[0, 1)^dim`` with an edge between every two
    closer than ``radius``, plus edges to the nearest non-neighbours so that every agent has
    at least 3 neighbours, plus edges joining the connected components (3 per join in 2-D,
    2 in higher dimensions, the fewest that fix two rigid parts to each other).

    ``radius=None`` gives on average 10 neighbours to a point away from the faces:
    ``(10 / ((n - 1) V_d))^(1/d)`` with ``V_d`` the volume of the unit ball. Agents are
    numbered in the order of a cell grid (neighbours close in numbering). The same ``seed``
    gives the same formation everywhere.

    Leaders: agents ``0`` and ``n-1`` (near opposite corners), plus every follower that a
    Cholesky factorisation of ``B_ff`` finds free to move, until ``B_ff`` is positive
    definite. **That check runs only while it is affordable** (up to about ``2 * 10^4``
    agents in 2-D and ``3 * 10^3`` in 3-D); for larger ``n`` Assumption 1 is *not verified*
    and random graphs have a few flexible spots per ``10^4`` agents, so ``B_ff`` is then
    usually singular: ``Formation.target`` and ``Scenario.check`` then raise or report the
    Assumption 1 failure (sparse Cholesky meets a pivot that is not positive). Use a lattice
    for large benchmarks.
    ``n >= 3``, ``2 <= dim <= 6``.
    """
    r = None if radius is None else positive_scalar("radius", radius)
    return _wrap(
        _core.generate_random_geometric(_count("n", n, 3), _count("dim", dim, 2), r, _seed(seed))
    )


def _leader_system(dim: int) -> LeaderSystem:
    data = _core.seed_example_data()
    if dim == 2:
        return LeaderSystem(data["S"], data["F"], data["eta0"])
    # the seed's exosystem with a third output: a vertical oscillation of amplitude 0.3
    F = np.vstack([data["F"], [0.0, 0.0, 0.3]])
    return LeaderSystem(data["S"], F, data["eta0"])


def _model(model: Any, dim: int) -> Model:
    if isinstance(model, Model):
        return model
    if model is None:
        model = "seed_planar" if dim == 2 else "point_mass"
    if model == "point_mass":
        return PointMass(dim, 1.0, 0.5)
    if model in ("seed_planar", "consistent_planar"):
        if dim != 2:
            raise InvalidInput(
                f"model: {model!r} is planar but the lattice is {dim}-D; expected 'point_mass'"
            )
        return SeedPlanar() if model == "seed_planar" else ConsistentPlanar()
    raise InvalidInput(
        f"model: {model!r}; expected 'seed_planar', 'consistent_planar', 'point_mass' or a "
        "bearingrs model"
    )


def lattice_scenario(
    nx: int,
    ny: int | None = None,
    nz: int | None = None,
    model: str | Model | None = None,
    seed: int = 0,
    spacing: float = 1.0,
    position_spread: float | None = None,
    observer_gain: float | None = None,
    k_s: Any = 2.0,
    k_theta: Any = 1.0,
    leader_spacing: int | None = None,
) -> Scenario:
    """A complete scenario on :func:`lattice_2d` (``nz=None``) or :func:`lattice_3d`, for
    benchmarks and scaling studies.

    - Lattice ``nx x ny (x nz)`` (``ny`` defaults to ``nx``) of side ``spacing``, leaders
      placed by ``leader_spacing`` (two corners by default, else one per block, see
      :func:`lattice_2d`) at their nominal positions, so the target is the nominal lattice.
    - Followers at the target plus independent offsets uniform in
      ``[-position_spread, position_spread)`` per coordinate (default ``0.1 * spacing``),
      drawn from ``numpy.random.default_rng(seed)``; ``s(0) = 0``, ``eta_hat(0) = eta0``,
      ``theta_hat(0) = 0`` (the defaults of :class:`~bearingrs.Initial`).
    - Leader system: the seed example's (``S`` with ``omega = pi/2``, ``F``,
      ``eta0 = (10, 1, 0)``) in 2-D; in 3-D the same ``S`` and ``eta0`` with ``F`` given a
      third row ``(0, 0, 0.3)`` (a vertical oscillation).
    - ``model``: ``'seed_planar'`` (default in 2-D), ``'consistent_planar'``,
      ``'point_mass'`` (default in 3-D; ``m = 1``, ``c = 0.5``) or any model instance,
      shared by every follower.
    - ``observer_gain=None``: with at most :data:`EXACT_GAIN_LIMIT` followers,
      ``mu = GAIN_MARGIN / (2 lambda_min(L_ff))``, so the paper's condition
      ``2 lambda_min(L_ff) mu > 1`` holds with margin 1.5. With two corner leaders
      ``lambda_min(L_ff)`` falls like ``1/n`` (0.0024 for 30 x 30), so ``mu`` grows like
      ``n`` and larger lattices would need ever smaller steps; above the limit ``mu`` is
      :data:`LARGE_OBSERVER_GAIN` and the condition is **not** guaranteed (the paper's
      condition is sufficient, not necessary). With ``leader_spacing`` given, above the
      limit ``mu = GAIN_MARGIN / (2 b)`` with ``b <= lambda_min(L_ff)`` the proven bound of
      :meth:`~bearingrs.Formation.laplacian_ff_cell_bound` (about a second at 10^6 agents),
      so the condition holds at any size: ``mu`` about 2.6 for ``k = 4``, 12.5 for
      ``k = 8``. RK4 is stable for the observer when
      ``dt < 2.8 / (mu lambda_max(L_ff) |P F^T F|)``, about ``0.27 / mu`` in 2-D and
      ``0.15 / mu`` in 3-D (``lambda_max(L_ff) <= 2 max degree``).
    - ``k_s``, ``k_theta`` as in :class:`~bearingrs.Controller`.
    """
    nx = _count("nx", nx, 2)
    ny = nx if ny is None else _count("ny", ny, 2)
    if nz is None:
        formation, positions = lattice_2d(nx, ny, spacing, leader_spacing)
    else:
        formation, positions = lattice_3d(nx, ny, _count("nz", nz, 2), spacing, leader_spacing)
    dim = formation.dim
    follower_model = _model(model, dim)
    spacing = positive_scalar("spacing", spacing)
    spread = 0.1 * spacing if position_spread is None else float(position_spread)
    if not np.isfinite(spread) or spread < 0:
        raise InvalidInput(f"position_spread: {spread}; expected a finite number >= 0")
    if observer_gain is None:
        bound = None
        if formation.n_followers <= EXACT_GAIN_LIMIT:
            # lambda_min alone (the core's extremes would also solve for lambda_max)
            bound = formation._core.lambda_min_laplacian_ff()
        elif leader_spacing is not None:
            # the cells of dense leaders are small at any size: a proven bound, cheaply
            bound = formation.laplacian_ff_cell_bound()
        observer_gain = LARGE_OBSERVER_GAIN if bound is None else GAIN_MARGIN / (2.0 * bound)
    rng = np.random.default_rng(_seed(seed))
    followers = positions[formation.followers]
    offsets = rng.uniform(-spread, spread, size=followers.shape)
    initial = Initial(positions[formation.leaders], followers + offsets)
    return Scenario(
        formation,
        _leader_system(dim),
        follower_model,
        Controller(observer_gain, k_s, k_theta),
        initial,
    )


__all__ = [
    "EXACT_GAIN_LIMIT",
    "GAIN_MARGIN",
    "LARGE_OBSERVER_GAIN",
    "lattice_2d",
    "lattice_3d",
    "lattice_scenario",
    "random_geometric",
    "ring",
]
