"""Formations: the graph, the desired bearings and the leaders."""

from __future__ import annotations

from typing import Any, Hashable, Iterable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._arrays import float_array, index_array, integer
from ._value import Value, read_only
from .errors import InvalidInput

#: A bearing whose length is within this of 1 is normalised; any other is refused.
BEARING_UNIT_TOLERANCE: float = _core.BEARING_UNIT_TOLERANCE

_PARTS = {
    "ff": ("followers", "followers"),
    "fl": ("followers", "leaders"),
    "lf": ("leaders", "followers"),
    "ll": ("leaders", "leaders"),
    None: ("all", "all"),
}


def _pairs(name: str, value: Any) -> Any:
    """Any iterable of pairs (a set, a generator, a networkx edge view) as a list; arrays and
    sequences pass as they are."""
    if isinstance(value, (np.ndarray, list, tuple)) or np.isscalar(value):
        return value
    if isinstance(value, (str, bytes, dict)):
        raise InvalidInput(f"{name}: {type(value).__name__}; expected pairs of agent indices")
    try:
        return [tuple(pair) for pair in value]
    except TypeError:
        raise InvalidInput(
            f"{name}: {type(value).__name__} is not an iterable of pairs of agent indices"
        ) from None


def _leaders(value: Any) -> list[int]:
    if isinstance(value, (set, frozenset)):
        # a set has no order, and leader_positions[k] belongs to leaders[k]
        raise InvalidInput(
            "leaders: a set has no order; give a list, since leader_positions[k] belongs to "
            "leaders[k]"
        )
    if not (isinstance(value, (np.ndarray, list, tuple, str, bytes)) or np.isscalar(value)):
        try:
            value = list(value)
        except TypeError:
            pass  # refused below with the type named
    arr = index_array("leaders", np.atleast_1d(np.asarray(value)), 1)
    return [int(a) for a in arr]


def _agents(value: Any, n: int) -> tuple[Hashable, ...]:
    """Agent labels: ``n`` distinct hashable values."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        raise InvalidInput(f"agents: {type(value).__name__}; expected a sequence of {n} labels")
    labels = tuple(value)
    if len(labels) != n:
        raise InvalidInput(f"agents: {len(labels)} labels for {n} agents")
    try:
        distinct = len(set(labels)) == n
    except TypeError:
        raise InvalidInput("agents: every label must be hashable") from None
    if not distinct:
        seen: set[Hashable] = set()
        repeated = next(x for x in labels if x in seen or seen.add(x))  # type: ignore[func-returns-value]
        raise InvalidInput(f"agents: label {repeated!r} is given twice")
    return labels


def _edges(value: Any) -> np.ndarray:
    arr = index_array("edges", _pairs("edges", value), 2)
    if arr.shape[1] != 2:
        raise InvalidInput(
            f"edges: shape {arr.shape}; expected (n_edges, 2) pairs of agent indices"
        )
    return arr


class Formation(Value):
    """A formation ``(G, g*)``: undirected edges ``(i, j)`` with desired bearings ``g*_ij``
    (unit vectors, ``g*_ji = -g*_ij``) and a non-empty proper subset of leaders.

    Agents keep the user's numbering ``0 .. n-1``; followers are the other agents in
    ascending order. Leaders keep the order they were given in: wherever leader positions
    are given or returned (``target``, :class:`~bearingrs.Initial`, files), row ``k`` belongs to
    ``leaders[k]``.

    A formation is an immutable value: ``==`` compares it by value, pickling rebuilds it, and
    :meth:`replace` gives a changed, validated copy.

    Every input is checked here, before anything is computed, and a problem raises
    :class:`bearingrs.InvalidInput` whose message starts with the field and index, e.g.
    ``bearings[3]: bearing for edge (2, 5) has length 0.000000; ...``: wrong shapes, NaN or
    infinite entries, self-loops, edges given twice (a repeated ``(j, i)`` whose bearing is
    not ``-g*_ij`` is reported as inconsistent), agent indices out of range, an empty or
    complete set of leaders, and agents on no edge.

    **Bearing normalisation.** A bearing whose length differs from 1 by at most
    :data:`BEARING_UNIT_TOLERANCE` (``1e-6``) is divided by its length, so that rounded or
    single-precision unit vectors are accepted; any other length, zero included, is refused,
    since a bearing of length 0.9 is far more likely a wrong entry than a rounding error.
    ``bearings`` returns the normalised vectors.

    Parameters
    ----------
    edges : (m, 2) array-like of int, or any iterable of pairs
        Each undirected edge once (a list, an array, a set, a generator or a networkx edge
        view).
    bearings : (m, d) array-like of float
        ``g*_ij`` for each listed ``(i, j)``, with the paper's orientation
        ``g_ij = (q_i - q_j) / |q_i - q_j|``.
    leaders : sequence of int
        In any order; the order is kept.
    n : int, optional
        Number of agents (default: one more than the largest index in ``edges``).
    """

    def __init__(
        self,
        edges: ArrayLike | Iterable[tuple[int, int]],
        bearings: ArrayLike,
        leaders: Sequence[int],
        n: int | None = None,
        agents: Sequence[Hashable] | None = None,
    ) -> None:
        e = _edges(edges)
        g = float_array("bearings", bearings, 2, (e.shape[0], None), names=("n_edges", "d"))
        if g.shape[1] < 2:
            raise InvalidInput(
                f"bearings: shape {g.shape}; expected (n_edges, d) with dimension d >= 2"
            )
        if n is None:
            # a negative index is refused by the core with its edge named; max(.., 0) only
            # keeps it from turning into a negative n first
            n = max(int(e.max()), 0) + 1 if e.size else 0
        n = integer("n", n, 0)
        lead = _leaders(leaders)
        self._adopt(_core.Formation(n, e, g, lead), lead, agents)

    @classmethod
    def from_positions(
        cls,
        positions: ArrayLike,
        edges: ArrayLike | Iterable[tuple[int, int]],
        leaders: Sequence[int],
        agents: Sequence[Hashable] | None = None,
    ) -> Formation:
        """The formation whose bearings are those of the nominal ``positions`` ``(n, d)``
        (``edges`` any iterable of pairs, ``leaders`` in any order, which is kept)."""
        p = float_array("positions", positions, 2, names=("n", "d"))
        lead = _leaders(leaders)
        self = cls.__new__(cls)
        self._adopt(_core.Formation.from_positions(p, _edges(edges), lead), lead, agents)
        return self

    @classmethod
    def from_networkx(
        cls,
        graph: Any,
        leaders: Sequence[Hashable],
        positions: Any = "pos",
        bearing: str | None = None,
    ) -> Formation:
        """A formation from a networkx graph (optional dependency networkx).

        Nodes may carry any hashable labels: agent ``k`` is the ``k``-th node of
        ``graph.nodes``, and :attr:`agents` (also ``result.agents``) maps indices back to
        labels. ``leaders`` are node labels, in any order (the order is kept).

        The bearings come from nominal positions, ``positions``: the name of a node
        attribute (default ``"pos"``, networkx's layout convention), a mapping from label to
        position, or an ``(n, d)`` array in node order. Or, with ``bearing="attr"``, from
        that edge attribute: the unit vector ``g*_uv`` for each edge ``(u, v)`` as
        ``graph.edges`` lists it (:meth:`to_networkx` writes it so).
        """
        from ._interop import formation_parts

        parts = formation_parts(graph, leaders, positions, bearing)
        if "bearings" in parts:
            return cls(
                parts["edges"],
                parts["bearings"],
                parts["leaders"],
                n=parts["n"],
                agents=parts["agents"],
            )
        return cls.from_positions(
            parts["positions"], parts["edges"], parts["leaders"], agents=parts["agents"]
        )

    def to_networkx(self, positions: Any = None) -> Any:
        """The formation as a ``networkx.Graph``: nodes labelled by :attr:`agents`, with
        ``role`` (``"leader"`` or ``"follower"``) and, given ``positions`` ``(n, d)``, ``pos``;
        edges with ``bearing``, ``g*_uv`` for the ``(u, v)`` that ``graph.edges`` lists.
        :meth:`from_networkx` with ``bearing="bearing"`` reads it back."""
        from ._interop import formation_graph

        return formation_graph(self, positions)

    @classmethod
    def _wrap(cls, core: Any) -> Formation:
        self = cls.__new__(cls)
        self._adopt(core, list(core.leaders), None)
        return self

    def _adopt(self, core: Any, leaders: list[int], agents: Any) -> None:
        if agents is not None:
            agents = _agents(agents, core.n)
        self._set("_agents", agents)
        self._set("_core", core)
        self._set("_leaders", tuple(leaders))
        # the core keeps leaders ascending; row k of the user's leader positions is
        # leaders[k], which is row _to_core[k] of the core's
        order = np.argsort(np.asarray(leaders, dtype=np.int64), kind="stable")
        self._set("_core_rows", order)
        self._set("_edges", None)
        self._set("_bearings", None)

    def _arguments(self) -> dict[str, Any]:
        return {
            "edges": self.edges,
            "bearings": self.bearings,
            "leaders": list(self._leaders),
            "n": self.n,
            "agents": None if self._agents is None else list(self._agents),
        }

    @property
    def agents(self) -> list[Hashable]:
        """The agents' labels, by index (``0 .. n-1`` unless labels were given, e.g. the
        nodes of a networkx graph)."""
        return list(range(self.n)) if self._agents is None else list(self._agents)

    def agent_index(self, label: Hashable) -> int:
        """The index of the agent labelled ``label``."""
        agents = self.agents
        try:
            return agents.index(label)
        except ValueError:
            raise InvalidInput(f"agent: {label!r} is not an agent of this formation") from None

    def _leader_rows_to_core(self, rows: np.ndarray) -> np.ndarray:
        """Leader-indexed rows in the user's order, reordered to the core's (ascending)."""
        return np.ascontiguousarray(rows[self._core_rows])

    @property
    def n(self) -> int:
        """Number of agents."""
        return self._core.n

    @property
    def dim(self) -> int:
        """Dimension ``d``."""
        return self._core.dim

    @property
    def leaders(self) -> list[int]:
        """Leaders, in the order they were given."""
        return list(self._leaders)

    @property
    def followers(self) -> list[int]:
        """Followers, ascending."""
        return self._core.followers

    @property
    def n_followers(self) -> int:
        """Number of followers ``n_f``."""
        return len(self._core.followers)

    @property
    def edges(self) -> np.ndarray:
        """``(m, 2)`` edges as given (read-only)."""
        if self._edges is None:
            self._set("_edges", read_only(np.asarray(self._core.edges)))
        return self._edges

    @property
    def bearings(self) -> np.ndarray:
        """``(m, d)`` unit bearings ``g*_ij`` (read-only)."""
        if self._bearings is None:
            self._set("_bearings", read_only(np.asarray(self._core.bearings)))  # a new array
        return self._bearings

    def _matrix(self, kind: str, sparse: bool, part: str | None):
        if part not in _PARTS:
            raise InvalidInput(f"part: {part!r}; expected None, 'ff', 'fl', 'lf' or 'll'")
        rows, cols = _PARTS[part]
        scale = self.dim if kind == "bearing_laplacian" else 1
        # leader blocks in the user's leader order: the core's leader block j (ascending) is
        # the user's block position[j]
        position = self._core_rows
        ascending = bool(np.all(position == np.arange(len(position))))

        def remap(index: np.ndarray, axis: str) -> np.ndarray:
            if axis != "leaders" or ascending:
                return index
            return position[index // scale] * scale + index % scale

        if not sparse:
            dense = getattr(self._core, kind)(rows, cols)
            if not ascending and "leaders" in (rows, cols):
                out = np.empty_like(dense)
                r = remap(np.arange(dense.shape[0]), rows)
                c = remap(np.arange(dense.shape[1]), cols)
                out[np.ix_(r, c)] = dense
                dense = out
            return dense
        try:
            import scipy.sparse
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("sparse=True returns a scipy.sparse matrix; install scipy") from exc
        r, c, v = getattr(self._core, kind + "_triplets")(rows, cols)
        r, c = remap(np.asarray(r), rows), remap(np.asarray(c), cols)
        size = {"all": self.n, "followers": self.n_followers, "leaders": len(self.leaders)}
        shape = (size[rows] * scale, size[cols] * scale)
        return scipy.sparse.csr_array((v, (r, c)), shape=shape)

    def bearing_laplacian(self, sparse: bool = False, part: str | None = None):
        """The bearing Laplacian ``B`` (positive semidefinite): ``B_ij = -P(g*_ij)`` for an
        edge, ``B_ii = sum_j P(g*_ij)``; agents in the user's order, or the block ``part``
        (``'ff'``, ``'fl'``, ``'lf'``, ``'ll'``) with followers ascending and leaders in the
        order of :attr:`leaders`.
        ``sparse=True`` returns a ``scipy.sparse.csr_array``."""
        return self._matrix("bearing_laplacian", sparse, part)

    def laplacian(self, sparse: bool = False, part: str | None = None):
        """The graph Laplacian ``L`` (degree minus adjacency), as :meth:`bearing_laplacian`."""
        return self._matrix("laplacian", sparse, part)

    def target(self, leader_positions: ArrayLike) -> NDArray[np.float64]:
        """Target positions ``(n, d)``, in agent order: leaders where given (row ``k`` of
        ``leader_positions`` is agent ``leaders[k]``), followers at
        ``q*_f = -B_ff^{-1} B_fl q_l``."""
        lp = float_array(
            "leader_positions",
            leader_positions,
            2,
            (len(self._leaders), self.dim),
            names=("n_leaders", "d"),
        )
        return read_only(self._core.target(self._leader_rows_to_core(lp)))

    def lambda_min_bearing_ff(self) -> float:
        """``lambda_min(B_ff)``; Assumption 1 holds iff it is positive."""
        return self._core.lambda_min_bearing_ff()

    def lambda_min_laplacian_ff(self) -> float:
        """``lambda_min(L_ff)``, which sets the least admissible observer gain."""
        return self._core.lambda_min_laplacian_ff()

    def laplacian_ff_cell_bound(self) -> float | None:
        """A proven lower bound on ``lambda_min(L_ff)`` at any size, or ``None``.

        Each follower joins the cell of the leader a breadth-first search from all leaders
        reaches it from; dropping the edges between cells leaves a block-diagonal matrix
        below ``L_ff`` (the dropped terms are positive semidefinite), so ``lambda_min(L_ff)``
        is at least the least eigenvalue over the cells' grounded Laplacians, each proven by
        a dense Cholesky factorisation. Cells with equal matrices are solved once, so a
        lattice with leaders every few agents (``formations.lattice_2d(...,
        leader_spacing=k)``) needs a handful of small problems at any ``n``. ``None`` when
        a cell has more than 1000 followers (leaders too sparse for the bound to be useful)
        or a follower is reached from no leader.
        """
        return self._core.laplacian_ff_cell_bound()

    def __repr__(self) -> str:
        return (
            f"Formation(n={self.n}, dim={self.dim}, edges={len(self.edges)}, "
            f"leaders={self.leaders})"
        )
