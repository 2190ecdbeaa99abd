"""Design helpers: which agents to make leaders so that ``lambda_min(B_ff)`` is large, and
which gains and initial errors the certificate admits.

``lambda_min(B_ff)`` is the rate at which the formation error decays and the divisor of
``D_bar`` in Proposition 1, so the leaders chosen here are the ones that make the
certificate least conservative; :func:`gains` turns the certificate around, from a check of
one initial state into the largest sets of initial errors it certifies.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

from ._arrays import finite_scalar, integer
from ._observer_blocks import observer_blocks
from .errors import InvalidInput
from .formation import Formation
from .scenario import Scenario

__all__ = ["GainDesign", "LeaderChoice", "gains", "select_leaders"]

#: The most agents times dimensions :func:`select_leaders` works on (dense eigen-solves).
DENSE_LIMIT = 4000


@dataclass(frozen=True)
class LeaderChoice:
    """The leaders :func:`select_leaders` chose. Unpacks as ``leaders, lambda_min``.

    Attributes
    ----------
    leaders : tuple of int
        The chosen agents, ascending.
    lambda_min : float
        ``lambda_min(B_ff)`` with these leaders.
    upper_bound : float
        A number no choice of ``k`` leaders can exceed (``lambda_{dk+1}(B)``, see
        :func:`select_leaders`); ``lambda_min / upper_bound`` says how far from it the
        choice can be at most.
    method : str
        ``"exhaustive"`` (every ``k``-subset: the optimum) or ``"greedy"``.
    evaluations : int
        How many leader sets were evaluated exactly.
    """

    leaders: tuple[int, ...]
    lambda_min: float
    upper_bound: float
    method: str
    evaluations: int

    def __iter__(self) -> Iterator[Any]:
        return iter((self.leaders, self.lambda_min))


def _bearing_laplacian(positions: Any, edges: Any) -> tuple[np.ndarray, int, int]:
    pos = np.asarray(positions, dtype=float) if _numeric(positions) else None
    if pos is None or pos.ndim != 2 or pos.shape[0] < 2 or pos.shape[1] < 2:
        raise InvalidInput(
            f"positions: {np.shape(positions) if pos is not None else positions!r}; expected "
            "an (n, d) array of numbers with n >= 2 and d >= 2"
        )
    if not np.all(np.isfinite(pos)):
        raise InvalidInput("positions: not finite")
    n, d = pos.shape
    if n * d > DENSE_LIMIT:
        raise InvalidInput(
            f"positions: {n} agents in {d}-D; select_leaders works on at most "
            f"{DENSE_LIMIT} agent-coordinates (dense eigen-solves)"
        )
    formation = Formation.from_positions(pos, edges, [0])
    return np.asarray(formation.bearing_laplacian(), dtype=float), n, d


def _numeric(value: Any) -> bool:
    try:
        np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return False
    return True


def _rows(agents: Any, d: int) -> np.ndarray:
    return (np.asarray(agents, dtype=int)[:, None] * d + np.arange(d)).reshape(-1)


class _Objective:
    """``lambda_min(B_ff)`` of leader sets, counted."""

    def __init__(self, laplacian: np.ndarray, n: int, d: int):
        self.B, self.n, self.d = laplacian, n, d
        self.count = 0

    def followers(self, leaders: Any) -> np.ndarray:
        return np.setdiff1d(np.arange(self.n), np.asarray(leaders, dtype=int))

    def block(self, leaders: Any) -> np.ndarray:
        rows = _rows(self.followers(leaders), self.d)
        return self.B[np.ix_(rows, rows)]

    def __call__(self, leaders: Any) -> float:
        self.count += 1
        return float(np.linalg.eigvalsh(self.block(leaders))[0])


def _greedy(obj: _Objective, k: int) -> tuple[list[int], float]:
    """Greedy with lazy evaluation: a candidate is evaluated only while the Rayleigh bound of
    the current least eigenvector restricted to the other followers could beat the best."""
    leaders: list[int] = []
    value = 0.0
    scale = max(1.0, float(np.max(np.abs(np.diag(obj.B)))))
    for _ in range(k):
        A = obj.block(leaders)
        lam, vec = np.linalg.eigh(A)
        x = vec[:, 0]
        candidates = obj.followers(leaders)
        bounds = []
        for j in range(len(candidates)):
            rows = slice(j * obj.d, (j + 1) * obj.d)
            xv = x[rows]
            weight = float(xv @ xv)
            if weight >= 1 - 1e-12:
                bounds.append(math.inf)
                continue
            quotient = lam[0] * (1 - 2 * weight) + float(xv @ A[rows, rows] @ xv)
            # lambda_min(A without v) <= the Rayleigh quotient of x without v, and
            # <= lambda_{d+1}(A) (Cauchy interlacing)
            bounds.append(min(quotient / (1 - weight), lam[min(obj.d, len(lam) - 1)]))
        order = np.argsort(-np.asarray(bounds), kind="stable")
        best, best_v = -math.inf, int(candidates[order[0]])
        for j in order:
            if best > bounds[j] + 1e-12 * scale:
                break
            v = int(candidates[j])
            f = obj([*leaders, v])
            if f > best + 1e-12 * scale:
                best, best_v = f, v
        leaders.append(best_v)
        value = best
    return leaders, value


def _swaps(obj: _Objective, leaders: list[int], value: float) -> tuple[list[int], float]:
    """Exchanges of one leader for one follower while one improves ``lambda_min``."""
    scale = max(1.0, float(np.max(np.abs(np.diag(obj.B)))))
    improved = True
    passes = 0
    while improved and passes < 10:
        improved, passes = False, passes + 1
        for i in range(len(leaders)):
            for v in obj.followers(leaders):
                trial = [*leaders[:i], int(v), *leaders[i + 1 :]]
                f = obj(trial)
                if f > value + 1e-9 * scale:
                    leaders, value, improved = trial, f, True
                    break
            if improved:
                break
    return leaders, value


def select_leaders(
    positions: Any, edges: Any, k: int, exhaustive_limit: int = 2000
) -> LeaderChoice:
    """Chooses ``k`` of the agents as leaders to maximise ``lambda_min(B_ff)``, the least
    eigenvalue of the bearing Laplacian grounded at the leaders (its follower block).

    Parameters
    ----------
    positions : array_like, shape (n, d)
        The nominal configuration; the bearings are those of
        :meth:`~bearingrs.Formation.from_positions`.
    edges : array_like, shape (m, 2)
        The undirected edges.
    k : int
        The number of leaders, ``1 <= k < n``.
    exhaustive_limit : int
        With at most this many ``k``-subsets every one is evaluated (the optimum); with more,
        greedy selection with lazy evaluation, then exchanges of one leader for one follower
        while one improves the value.

    Returns
    -------
    LeaderChoice
        The leaders, ``lambda_min(B_ff)``, an upper bound over every choice of ``k`` leaders
        and how it was found; ``leaders, lam = select_leaders(...)`` unpacks the first two.

    Notes
    -----
    **The upper bound.** For any set of ``k`` leaders, ``B_ff`` is the principal submatrix
    of the bearing Laplacian ``B`` (``n d x n d``, symmetric) left when the ``d k`` rows and
    columns of the leaders are deleted. Cauchy's interlacing theorem for a principal
    submatrix of order ``n d - d k`` of a symmetric matrix of order ``n d`` gives
    ``lambda_j(B_ff) <= lambda_{j + d k}(B)`` for every ``j``; with ``j = 1``,
    ``lambda_min(B_ff) <= lambda_{d k + 1}(B)`` (eigenvalues ascending, from 1), whichever
    ``k`` leaders are chosen. So ``upper_bound = lambda_{d k + 1}(B)`` bounds the optimum
    and ``lambda_min / upper_bound`` is a certified fraction of it.

    **The lazy evaluation.** In a greedy step with followers' block ``A`` and least
    eigenpair ``(lambda, x)``, making follower ``v`` a leader deletes its rows; ``x``
    without its block ``x_v``, normalised, is a unit vector of the smaller space, so
    ``lambda_min(A_{-v}) <= (lambda (1 - 2 |x_v|^2) + x_v^T A_vv x_v) / (1 - |x_v|^2)`` (its
    Rayleigh quotient, using ``A x = lambda x``), and by interlacing
    ``lambda_min(A_{-v}) <= lambda_{d+1}(A)``. Candidates are evaluated in decreasing order
    of this bound and the step stops as soon as the best value found exceeds the next
    bound: the candidate chosen is the one a full greedy step would choose.
    """
    B, n, d = _bearing_laplacian(positions, edges)
    k = integer("k", k, 1, n - 1)
    exhaustive_limit = integer("exhaustive_limit", exhaustive_limit, 0)
    obj = _Objective(B, n, d)
    upper = float(np.linalg.eigvalsh(B)[d * k])
    if math.comb(n, k) <= exhaustive_limit:
        best, chosen = -math.inf, None
        for subset in itertools.combinations(range(n), k):
            f = obj(subset)
            if f > best:
                best, chosen = f, list(subset)
        assert chosen is not None
        leaders, value, method = chosen, best, "exhaustive"
    else:
        leaders, value = _greedy(obj, k)
        leaders, value = _swaps(obj, leaders, value)
        method = "greedy"
    return LeaderChoice(tuple(sorted(leaders)), float(value), upper, method, obj.count)


@dataclass(frozen=True)
class GainDesign:
    """What :func:`gains` found.

    Attributes
    ----------
    observer_gain : float
        The least observer gain with ``2 lambda_min(L_ff) mu >= 1 + margin``.
    margin : float
        The margin asked for.
    lambda_min_lff : float
        The proven lower bound on ``lambda_min(L_ff)`` used.
    q_tilde_radius : float
        The largest ``r`` such that every ``q~_f(0)`` with ``|q~_f(0)| <= r`` (the other
        initial errors as in the scenario) satisfies the sharper condition for the given
        gains; 0 when none does, NaN when a premise fails.
    eta_tilde_radius : float
        The largest ``rho`` such that every ``eta_tilde(0)`` with ``|eta_tilde(0)| <= rho``
        (the other initial errors as in the scenario) satisfies the sharper condition; 0
        when none does, NaN when a premise fails.
    lambda_min_pf, lambda_max_pf : float
        The extreme eigenvalues of ``P_f`` (``V2 = eta_tilde^T P_f eta_tilde``) for the
        scenario's observer gain.
    """

    observer_gain: float
    margin: float
    lambda_min_lff: float
    q_tilde_radius: float
    eta_tilde_radius: float
    lambda_min_pf: float
    lambda_max_pf: float


def gains(sc: Scenario, safety_distance: float, margin: float = 0.1) -> GainDesign:
    """The least observer gain the paper's condition admits with a margin, and the largest
    balls of initial errors the sharper form of Proposition 1 certifies for the scenario's
    gains.

    Parameters
    ----------
    sc : Scenario
        The formation, models, gains and initial state.
    safety_distance : float
        ``gamma`` of Proposition 1.
    margin : float
        ``> 0``: the gain returned has ``2 lambda_min(L_ff) mu = 1 + margin`` with the proven
        lower bound on ``lambda_min(L_ff)`` (so the true product is at least that).

    Notes
    -----
    With ``T`` the least target distance, ``lambda = lambda_min(B_ff)`` and ``c = sqrt(2)``
    (1 with one follower), the sharper condition reads
    ``T >= c max(|q~_f(0)|, D_bar / lambda) + gamma``.

    **The ball in q~_f(0).** The positions enter ``D_bar`` only through ``s^T M(q) s`` in
    ``V1(0)``; over any positions it is at most ``sum_i |s_i|^2 sup_q lambda_max(M_i(q))``
    (:attr:`~bearingrs.models.Model.inertia_upper_bound`), which gives ``D_s^+ >= D_s``
    for every ``q~_f(0)``. If ``D_bar^+ / lambda <= (T - gamma) / c``, the condition holds
    exactly when ``|q~_f(0)| <= (T - gamma) / c``: that is the radius; otherwise it is 0.

    **The ball in eta_tilde(0).** ``V2(0) = eta_tilde^T P_f eta_tilde <= lambda_max(P_f)
    rho^2``, with equality along the top eigenvector, so ``D_v <= |F| rho sqrt(lambda_max(P_f)
    / lambda_min(P_f))`` is attained. If ``c |q~_f(0)| + gamma <= T``, the radius is
    ``((T - gamma) lambda / c - D_s) / (|F| sqrt(lambda_max(P_f) / lambda_min(P_f)))``
    (0 if negative). ``P_f`` is computed blockwise in the eigenbasis of ``L_ff``, where
    ``S_f`` has blocks ``S - mu lambda_k P F^T F``.
    """
    if not isinstance(sc, Scenario):
        raise InvalidInput(f"sc: {type(sc).__name__}; expected a Scenario")
    gamma = finite_scalar("safety_distance", safety_distance)
    if gamma < 0:
        raise InvalidInput(f"safety_distance: {gamma:.6g}; expected a number >= 0")
    margin = finite_scalar("margin", margin)
    if not margin > 0:
        raise InvalidInput(f"margin: {margin:.6g}; expected a number > 0")
    cert = sc.certificate(gamma)
    lam_l = float(cert.lambda_min_lff)
    mu = (1.0 + margin) / (2.0 * lam_l) if lam_l > 0 else math.inf
    lam_min_pf, lam_max_pf = observer_blocks(sc)
    nan = float("nan")
    if not cert.valid:
        return GainDesign(mu, margin, lam_l, nan, nan, lam_min_pf, lam_max_pf)
    T, lam = float(cert.target_min_distance), float(cert.lambda_min_bff)
    c = math.sqrt(2.0) if sc.formation.n_followers >= 2 else 1.0
    room = (T - gamma) / c
    # q~ ball: D_s over every position, from the models' inertia upper bounds
    ini = sc.initial
    s_now = _sliding(sc)
    models = sc.model_list()
    uppers = [m.inertia_upper_bound for m in models]
    if any(u is None for u in uppers) and np.any(s_now != 0):
        q_radius = nan
    else:
        q0 = ini.follower_positions
        at_now = sum(float(si @ m.inertia(qi) @ si) for si, m, qi in zip(s_now, models, q0))
        at_most = sum(float(si @ si) * (u or 0.0) for si, u in zip(s_now, uppers))
        v1_plus = cert.V1_0 - at_now + at_most
        d_s_plus = math.sqrt(max(v1_plus, 0.0) / cert.min_inertia_lower_bound)
        q_radius = room if room >= 0 and (d_s_plus + cert.D_v) / lam <= room else 0.0
    # eta~ ball
    f_norm = float(cert.F_norm)
    gain = f_norm * math.sqrt(lam_max_pf / lam_min_pf)
    if c * cert.q_tilde0 + gamma > T or gain == 0:
        eta_radius = 0.0 if gain else (math.inf if c * cert.q_tilde0 + gamma <= T else 0.0)
    else:
        eta_radius = max(0.0, (room * lam - cert.D_s) / gain)
    return GainDesign(mu, margin, lam_l, float(q_radius), float(eta_radius), lam_min_pf, lam_max_pf)


def _sliding(sc: Scenario) -> np.ndarray:
    """``s(0)`` of every follower, ``(n_f, d)``, as the scenario defines it."""
    ini = sc.initial
    if ini.s is not None:
        return np.asarray(ini.s, dtype=float)
    if ini.follower_velocities is None:
        return np.zeros_like(np.asarray(ini.follower_positions, dtype=float))
    # the first sample of a run is the initial state itself
    res = sc.simulate(t_final=1e-3, dt=1e-3, sample_every=1, progress=False)
    return np.asarray(res.s[0], dtype=float)
