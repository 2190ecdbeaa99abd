"""Ready-made scenarios: the seed paper's example and the core's canonical problems."""

from __future__ import annotations

import numpy as np

from . import _core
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
    pi/2``), ``F``, ``eta(0) = (10, 1, 0)``; the printed model (:class:`SeedPlanar`) for
    every follower.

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


def seed_example_corrected() -> Scenario:
    """The seed example with the four bearings at the paper's agent 5 corrected.

    The printed bearings force agent 5 onto agent 1. The eight bearings among the other
    agents describe five corners of a 2 x 3 rectangle of side 100 (leaders at ``(0, 0)`` and
    ``(0, -100)``); the corrected variant puts agent 5 on the sixth corner ``(200, 0)`` and
    replaces only its four bearings (:data:`CORRECTED_BEARINGS`). The graph, the leader
    system, the model, the gains and the random draws are those of :func:`seed_example`;
    the followers start at the same offsets from their (new) target. The least target
    distance is then the 100 the paper quotes; ``lambda_min(B_ff)`` becomes 0.0717.
    """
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
    formation = Formation(np.asarray(data["edges"]), bearings, data["leaders"], n=data["n"])
    target = formation.target(base.initial.leader_positions)
    data["follower_positions"] = target[formation.followers] + offsets
    return _from_data(data)


def heterogeneous_planar() -> Scenario:
    """The seed's formation with four different followers (seed, two consistent planar
    models, a point mass) and per-follower gains."""
    return Scenario._from_core(*_core.canonical_scenario("heterogeneous_planar"))


def lattice_3d() -> Scenario:
    """A bearing-rigid 3 x 3 x 2 lattice of point masses with face diagonals, four leaders."""
    return Scenario._from_core(*_core.canonical_scenario("lattice_3d"))


def planar_lattice(nx: int, ny: int, seed: int = 1) -> Scenario:
    """The benchmark problem: the seed's leader system and printed model on an ``nx x ny``
    braced lattice (spacing 10), followers at their nominal positions plus offsets in
    ``[-1, 1)``; the same problem as the Rust benches use."""
    core, parts = _core.canonical_scenario("planar_lattice", int(nx), int(ny), int(seed))
    return Scenario._from_core(core, parts)


__all__ = [
    "heterogeneous_planar",
    "lattice_3d",
    "planar_lattice",
    "seed_example",
    "seed_example_corrected",
]
