"""Ready-made scenarios: the seed paper's example and the core's canonical problems."""

from __future__ import annotations

import numpy as np

from . import _core
from ._arrays import integer
from .formation import Formation
from .leader import LeaderSystem
from .models import from_spec
from .scenario import Controller, Initial, Scenario


def _from_data(data: dict) -> Scenario:
    formation = Formation(np.asarray(data["edges"]), data["bearings"], data["leaders"], n=data["n"])
    leader = LeaderSystem(data["S"], data["F"], data["eta0"])
    models = [from_spec(kind, theta, formation.dim) for kind, theta in data["models"]]
    controller = Controller(data["observer_gain"], list(data["k_s"]), list(data["k_theta"]))
    initial = Initial(
        data["leader_positions"],
        data["follower_positions"],
        follower_velocities=data.get("follower_velocities"),
        s=data.get("s"),
        eta_hat=data.get("eta_hat"),
        eta_tilde=data.get("eta_tilde"),
        theta_hat=data.get("theta_hat"),
        theta_tilde=data.get("theta_tilde"),
    )
    return Scenario(formation, leader, models, controller, initial)


def seed_example() -> Scenario:
    """The seed paper's numerical example, with its data as printed.

    Agents are numbered from 0 (the paper's agent ``k`` is ``k - 1``): leaders 0 and 1,
    followers 2 to 5; the twelve printed bearings; the leader system ``S`` (``omega =
    pi/2``), ``F``, ``eta(0) = (10, 1, 0)``; the printed model
    (:class:`~bearingrs.models.SeedPlanar`) for every follower.

    The paper leaves out the gains, the leaders' positions and the followers' initial
    positions. Chosen here:

    - leaders at ``(0, 0)`` and ``(0, -100)``: the printed bearings force ``q_1 - q_2`` to
      be vertical (any other placement has no configuration meeting every bearing), and the
      paper quotes 100 as its least target distance;
    - ``observer_gain = 1`` (``2 lambda_min(L_ff) mu = 2.88 > 1``), ``k_s = 2 I``,
      ``k_theta = I``;
    - followers at the target plus a uniform offset in ``[-5, 5)^2``; the paper's random
      recipe for the rest: ``eta_tilde(0) ~ U(-5, 5)``, ``s(0) ~ U(-1, 1)`` (the paper
      prints 12 entries for the 8 of ``s_f``), ``theta_tilde(0) ~ U(-0.5, 0.5)``, all from
      the core's fixed-seed generator, so the example is the same everywhere.

    With these data the target puts follower 4 (the paper's agent 5) on leader 0 (agent 1):
    the printed bearings are not realisable with distinct positions (see
    docs/seed-errata.md).
    """
    return _from_data(_core.seed_example_data())


#: Bearings of the corrected variant for the four edges at the paper's agent 5 (our agent 4),
#: from the 2 x 3 rectangle q_0 = (0, 0), q_1 = (0, -a), q_2 = (a, 0), q_3 = (a, -a),
#: q_4 = (2a, 0), q_5 = (2a, -a).
CORRECTED_BEARINGS = {
    (3, 4): (-np.sqrt(0.5), -np.sqrt(0.5)),
    (2, 4): (-1.0, 0.0),
    (4, 1): (2 / np.sqrt(5), 1 / np.sqrt(5)),
    (4, 5): (0.0, 1.0),
}


#: The seed's parameters with its one misprint fixed: ``c11 = -b/2 = -0.08``, the
#: Christoffel value (the seed prints -0.16, twice that, which breaks Property 2.3), in the
#: seed's order ``(a, b, c11, c12, d1, m2, c21, d2)``.
CHRISTOFFEL_THETA = (2.35, 0.16, -0.08, -0.08, 0.3, 0.1, 0.08, 0.5)


def _corrected_data() -> dict:
    """The seed example's data with the bearings at agent 5 and ``C_11`` corrected; the
    followers at the seed's offsets from their (new) target."""
    data = _core.seed_example_data()
    base = _from_data(data)
    offsets = (
        base.initial.follower_positions
        - base.formation.target(base.initial.leader_positions)[base.formation.followers]
    )
    bearings = np.array(data["bearings"], dtype=float)
    for k, (i, j) in enumerate(data["edges"]):
        if (i, j) in CORRECTED_BEARINGS:
            bearings[k] = CORRECTED_BEARINGS[(i, j)]
    data["bearings"] = bearings
    data["models"] = [("seed_planar", list(CHRISTOFFEL_THETA)) for _ in data["models"]]
    formation = Formation(np.asarray(data["edges"]), bearings, data["leaders"], n=data["n"])
    target = formation.target(base.initial.leader_positions)
    data["target"] = target[formation.followers]
    data["follower_positions"] = data["target"] + offsets
    return data


def seed_example_corrected() -> Scenario:
    """The seed example with its two misprints in the example's data corrected: the four
    bearings at the paper's agent 5, and ``C_11`` of the model.

    The printed bearings force agent 5 onto agent 1. The eight bearings among the other
    agents describe five corners of a 2 x 3 rectangle of side 100 (leaders at ``(0, 0)`` and
    ``(0, -100)``); the corrected variant puts agent 5 on the sixth corner ``(200, 0)`` and
    replaces only its four bearings (:data:`CORRECTED_BEARINGS`). The least target distance
    is then the 100 the paper quotes; ``lambda_min(B_ff)`` becomes 0.0717.

    The printed ``C_11 = -0.16 sin(q2) qd2`` is twice the Christoffel value, so ``dM/dt -
    2C`` is not skew-symmetric and none of the paper's Lyapunov arguments applies; here the
    model is the seed's 8-parameter :class:`~bearingrs.models.SeedPlanar` with that one
    parameter fixed (:data:`CHRISTOFFEL_THETA`), so every assumption holds
    (``check().passed``).

    The graph, the leader system, the gains and the random draws are those of
    :func:`seed_example`; the followers start at the same offsets from their (new) target.
    Those are the paper's recipe (``eta_tilde(0) ~ U(-5, 5)`` and so on), too large for
    Proposition 1 to certify anything: see :func:`seed_example_certified`.
    """
    data = _corrected_data()
    del data["target"]
    return _from_data(data)


#: How much smaller than the seed's draws the certified example's initial errors are.
CERTIFIED_SCALE = 0.1


def seed_example_certified() -> Scenario:
    """The corrected seed example (:func:`seed_example_corrected`) from initial data that
    Proposition 1 certifies: both forms hold for the paper's safety distance ``gamma = 2``.

    Everything is the corrected example's (bearings, graph, leader system, the seed's model
    with ``C_11`` fixed, ``observer_gain = 1``, ``k_s = 2 I``, ``k_theta = I``) except the
    initial errors: the seed's own draws scaled by :data:`CERTIFIED_SCALE` = 1/10, i.e. the
    paper's recipe with every range shrunk tenfold: followers at their targets plus offsets
    in ``[-0.5, 0.5)^2``, ``s(0)`` in ``[-0.1, 0.1)``, ``eta_tilde(0)`` in ``[-0.5, 0.5)``,
    ``theta_tilde(0)`` in ``[-0.05, 0.05)``. A search over the scale of each error, ``mu``
    and ``k_theta`` showed every premise holding throughout (``check()`` passes) and the
    paper's form, the stricter one, as what limits: ``100 >= sqrt(6) (|q~_f(0)| + D_bar /
    0.0717) + 2`` needs ``D_bar <= 2.82`` at this ``|q~_f(0)|``, the sharper form ``D_bar <=
    4.97``. Here ``|q~_f(0)| = 0.705``, ``D_s = 0.739``, ``D_v = 1.913``; the paper's
    right-hand side is 94.38 (the paper quotes 95.59 for its own, unpublished draws), the
    sharper 54.34: margins 5.62 and 45.66. The gains stay the seed example's: ``mu = 2``
    would make ``P_f`` worse conditioned (``lambda_min(P_f)`` 0.105 -> 0.052), raise ``D_v``
    to 2.36 and fail the paper's form (right-hand side 109.8).

    ``theta_tilde(0)`` is given, and small: the estimator starts near the true parameters.
    With the default ``theta_hat(0) = 0`` instead, ``theta_tilde(0) = -theta`` and ``D_s =
    sqrt((s^T M s + sum_i theta_tilde_i^T Lambda_theta^{-1} theta_tilde_i) / min_i m_i)``
    takes ``4 |theta|^2 / k_theta = 23.6`` under the root, divided by the least inertia
    ``m2 = 0.1``: ``D_s`` about 15, ``D_bar / lambda_min(B_ff)`` about 240, and neither form
    certifies anything. A larger ``k_theta`` (``Lambda_theta^{-1}`` weighs the parameter
    error) or ``theta_hat(0)`` near ``theta`` shrinks it: ``k_theta = 100`` with
    ``theta_hat(0) = 0`` gives ``D_s = 1.61``, enough for the sharper form (71.6 <= 100)
    but not for the paper's (124.3).
    """
    data = _corrected_data()
    target = data.pop("target")
    scale = CERTIFIED_SCALE
    data["follower_positions"] = target + scale * (data["follower_positions"] - target)
    data["s"] = scale * np.asarray(data["s"])
    data["eta_tilde"] = scale * np.asarray(data["eta_tilde"])
    data["theta_tilde"] = [scale * np.asarray(t, dtype=float) for t in data["theta_tilde"]]
    return _from_data(data)


def heterogeneous_planar() -> Scenario:
    """The seed's formation with four different followers (seed, two consistent planar
    models, a point mass) and per-follower gains."""
    return Scenario._from_core(*_core.canonical_scenario("heterogeneous_planar"))


def lattice_3d() -> Scenario:
    """A bearing-rigid 3 x 3 x 2 lattice of point masses with face diagonals, four leaders."""
    return Scenario._from_core(*_core.canonical_scenario("lattice_3d"))


#: ``leader_spacing`` of the benchmarks' lattices (``bearing_core::problems::
#: BENCH_LEADER_SPACING``): one leader per 4 x 4 block.
BENCH_LEADER_SPACING = 4


def planar_lattice(nx: int, ny: int, seed: int = 1, leader_spacing: int | None = None) -> Scenario:
    """The benchmark problem: the seed's leader system and printed model on an ``nx x ny``
    braced lattice (spacing 10), followers at their nominal positions plus offsets in
    ``[-1, 1)``, observer gain 2; the same problem as the Rust benches use.

    Leaders as in :func:`bearingrs.formations.lattice_2d`: two corners
    (``leader_spacing=None``) or one per ``leader_spacing x leader_spacing`` block. The
    benchmarks pass :data:`BENCH_LEADER_SPACING`, with which ``lambda_min(L_ff) >= 0.28`` at
    every size (the leaders' cell bound), so the gain 2 meets ``2 lambda_min(L_ff) mu > 1``;
    with two corners it does not beyond a few agents.
    """
    spacing = None if leader_spacing is None else integer("leader_spacing", leader_spacing, 2)
    core, parts = _core.canonical_scenario("planar_lattice", int(nx), int(ny), int(seed), spacing)
    return Scenario._from_core(core, parts)


__all__ = [
    "BENCH_LEADER_SPACING",
    "heterogeneous_planar",
    "lattice_3d",
    "planar_lattice",
    "seed_example",
    "seed_example_certified",
    "seed_example_corrected",
]
