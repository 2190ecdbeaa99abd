"""The ensemble benchmark's peers: the NumPy reference's closed loop batched over members,
the same loop in jax (``vmap`` over members, ``jit`` of the whole run), and their timing.

An ensemble is many initial conditions of one scenario (formation, leader system, models and
gains fixed) run side by side; every returned array has a leading member axis. Inputs are
those of :func:`bearingrs.reference.simulate` with ``q0``, ``qdot0``, ``eta_hat0`` and
``theta_hat0`` stacked over members (:func:`inputs_from_scenario` builds them from a
scenario). jax is optional: :func:`available` says whether it is installed, and only
:func:`jax_ensemble` imports it.
"""

from __future__ import annotations

import statistics
import time
from typing import Any, Callable, Sequence

import numpy as np

import bearingrs as br
from bearingrs import reference

__all__ = [
    "available",
    "draw_members",
    "inputs_from_scenario",
    "jax_ensemble",
    "numpy_ensemble",
    "time_peers",
]

_PAIR_CHUNK = 4_000_000  # pair-member entries of one min-distance block
_DENSE_SUM_MAX = 250_000  # n_f E up to which neighbour sums are a dense matrix product


# ----------------------------------------------------------------------------------------------
# Inputs
# ----------------------------------------------------------------------------------------------
def _member_fields(sc: br.Scenario, member: Any) -> br.Initial:
    """The ``Initial`` of one member: given, or the scenario's with other follower positions
    (no validation per member: an ensemble of 10^4 arrays should not build 10^4 values)."""
    if isinstance(member, br.Initial):
        return member
    fp = np.asarray(member, dtype=float)
    nf, d = sc.formation.n_followers, sc.formation.dim
    if fp.shape != (nf, d):
        raise ValueError(f"initials: follower positions of shape {fp.shape}; expected {(nf, d)}")
    return _Positions(sc.initial, fp)


class _Positions:
    """The scenario's initial state with the follower positions replaced (duck-types
    ``Initial`` for :func:`inputs_from_scenario`)."""

    def __init__(self, base: br.Initial, follower_positions: np.ndarray) -> None:
        self._base = base
        self.follower_positions = follower_positions

    def __getattr__(self, name: str) -> Any:
        return getattr(self._base, name)


def inputs_from_scenario(sc: br.Scenario, initials: Sequence[Any]) -> dict[str, Any]:
    """Keyword arguments of :func:`numpy_ensemble` / :func:`jax_ensemble` (all but the time
    grid) for the members ``initials``: each a :class:`bearingrs.Initial` or an ``(n_f, d)``
    array of follower positions (the rest of the scenario's initial state kept).

    Defaults as the scenario reads them: ``eta_hat = eta0``, ``theta_hat = 0``,
    ``qdot(0) = s(0) + zeta(0)`` with ``s(0) = 0`` and ``zeta(0) = F eta_hat(0) - (B q)_f``,
    the last computed edge by edge for all members at once.
    """
    f, leader = sc.formation, sc.leader
    n, d, nf = f.n, f.dim, f.n_followers
    members = [_member_fields(sc, m) for m in initials]
    if not members:
        raise ValueError("initials: at least one member is required")
    M = len(members)
    eta0 = np.asarray(leader.eta0, dtype=float)
    models = sc.model_list()
    q0 = np.zeros((M, n, d))
    q0[:, f.leaders] = np.array([m.leader_positions for m in members])
    q0[:, f.followers] = np.array([m.follower_positions for m in members])

    def eta_hat(m):
        if m.eta_hat is not None:
            return m.eta_hat
        if m.eta_tilde is not None:
            return m.eta_tilde + eta0
        return np.tile(eta0, (nf, 1))

    eta_hat0 = np.array([eta_hat(m) for m in members])

    def theta_hat(m, i):
        if m.theta_hat is not None:
            return m.theta_hat[i]
        if m.theta_tilde is not None:
            return m.theta_tilde[i] + models[i].theta
        return np.zeros(models[i].n_params)

    theta_hat0 = [np.array([theta_hat(m, i) for m in members]) for i in range(nf)]

    # (B q)_f of every member: projected edge differences summed onto both ends
    e, g = np.asarray(f.edges), np.asarray(f.bearings, dtype=float)
    diff = q0[:, e[:, 0]] - q0[:, e[:, 1]]
    proj = diff - g * np.sum(g * diff, axis=2, keepdims=True)
    Bq = np.zeros((M, n, d))
    np.add.at(Bq, (slice(None), e[:, 0]), proj)
    np.add.at(Bq, (slice(None), e[:, 1]), -proj)
    zeta = eta_hat0 @ np.asarray(leader.F, dtype=float).T - Bq[:, f.followers]
    qdot0 = np.empty((M, nf, d))
    for k, m in enumerate(members):
        if m.follower_velocities is not None:
            qdot0[k] = m.follower_velocities
        else:
            qdot0[k] = zeta[k] + (m.s if m.s is not None else 0.0)
    k_s, k_theta = sc.gains_per_follower()
    return {
        "n": n,
        "dim": d,
        "edges": f.edges,
        "bearings": f.bearings,
        "leaders": f.leaders,
        "S": leader.S,
        "F": leader.F,
        "eta0": eta0,
        "models": [(m.kind, m.theta) for m in models],
        "observer_gain": sc.controller.observer_gain,
        "k_s": k_s,
        "k_theta": k_theta,
        "q0": q0,
        "qdot0": qdot0,
        "eta_hat0": eta_hat0,
        "theta_hat0": theta_hat0,
    }


# ----------------------------------------------------------------------------------------------
# Set-up shared by both peers: numbering, graph, gains, target (the reference's, per member)
# ----------------------------------------------------------------------------------------------
def _grid(t_final: float, dt: float, sample_every: int) -> tuple[int, list[int]]:
    """The reference's time grid: step count and the sampled steps."""
    n_steps = int(np.ceil(t_final / dt - 1e-9))
    se = max(1, int(sample_every))
    samples = list(range(0, n_steps + 1, se))
    if samples[-1] != n_steps:
        samples.append(n_steps)
    return n_steps, samples


def _components_first(x: np.ndarray, M: int) -> np.ndarray:
    """(M, agents, k) -> (k agents, M): the reference's component-first flat layout."""
    return x.transpose(2, 1, 0).reshape(-1, M)


def _setup(
    *,
    n,
    dim,
    edges,
    bearings,
    leaders,
    S,
    F,
    eta0,
    models,
    observer_gain,
    k_s,
    k_theta,
    q0,
    qdot0,
    eta_hat0,
    theta_hat0,
) -> dict[str, Any]:
    """Everything the run needs, member axis last: the state ``y`` ``(L, M)`` laid out as
    the reference lays out its flat state, and the constants of the right-hand side."""
    d, n, mu = int(dim), int(n), float(observer_gain)
    S = np.asarray(S, dtype=float)
    w = S.shape[0]
    F = np.asarray(F, dtype=float).reshape(d, w)
    eta0 = np.asarray(eta0, dtype=float).reshape(w)
    q0 = np.asarray(q0, dtype=float)
    if q0.ndim != 3 or q0.shape[1:] != (n, d):
        raise ValueError(f"q0: shape {q0.shape}; expected (members, {n}, {d})")
    M = q0.shape[0]
    lead = np.array(sorted({int(i) for i in leaders}), dtype=np.int64)
    foll = np.setdiff1d(np.arange(n), lead)
    nf = foll.size
    if len(models) != nf:
        raise ValueError(f"models: expected {nf} entries (one per follower), got {len(models)}")
    perm = np.concatenate([foll, lead])
    inv = np.empty(n, dtype=np.int64)
    inv[perm] = np.arange(n)

    # directed edges leaving a follower, sorted by source (neighbour sums are segment sums)
    src, dst, g = reference._directed(edges, bearings)
    src, dst, g = inv[src], inv[dst], g.reshape(-1, d)
    order = np.argsort(src, kind="stable")
    order = order[src[order] < nf]
    e_src, e_dst, e_g = src[order], dst[order], np.ascontiguousarray(g[order].T)
    deg = np.bincount(e_src, minlength=nf)
    starts = np.concatenate([[0], np.cumsum(deg)[:-1]])

    Lg = reference.riccati(S, F) @ F.T

    kinds = [str(m[0]) for m in models]
    o_qd = n * d
    o_eh = o_qd + nf * d
    o_eta = o_eh + nf * w
    th_off = o_eta + w
    if isinstance(theta_hat0, np.ndarray) and theta_hat0.ndim == 3:
        theta_hat0 = [theta_hat0[:, i] for i in range(nf)]
    groups = []
    for kind in dict.fromkeys(kinds):
        r = reference._kind(kind, d)
        cls = reference._model(kind, d)
        idx = np.array([i for i, k in enumerate(kinds) if k == kind], dtype=np.int64)
        contiguous = bool(np.all(np.diff(idx) == 1))
        sel = slice(int(idx[0]), int(idx[-1]) + 1) if contiguous else idx
        # true parameters (r, g, M): one vector per follower, or one per follower and member
        theta = np.empty((r, idx.size, M))
        for col, i in enumerate(idx):
            t = cls._default_theta if models[i][1] is None else models[i][1]
            t = np.asarray(t, dtype=float)
            theta[:, col] = t.reshape(r, 1) if t.ndim == 1 else t.reshape(M, r).T
        K_s, ks, ks_diag = reference._gain_stack(k_s, idx, d)
        K_t, kt, kt_diag = reference._gain_stack(k_theta, idx, r)
        th0 = np.stack([np.asarray(theta_hat0[i], dtype=float).reshape(M, r).T for i in idx], 1)
        groups.append(
            {
                "kind": kind,
                "cls": cls,
                "idx": idx,
                "sel": sel,
                "r": r,
                "theta": theta,
                "K_s": K_s,
                "ks": ks,
                "ks_diag": ks_diag,
                "K_theta": K_t,
                "kt": kt,
                "kt_diag": kt_diag,
                "th0": th0,
                "th": slice(th_off, th_off + idx.size * r),
            }
        )
        th_off += idx.size * r

    y = np.empty((th_off, M))
    y[:o_qd] = _components_first(q0[:, perm], M)
    y[o_qd:o_eh] = _components_first(np.asarray(qdot0, dtype=float).reshape(M, nf, d), M)
    y[o_eh:o_eta] = _components_first(np.asarray(eta_hat0, dtype=float).reshape(M, nf, w), M)
    y[o_eta : o_eta + w] = eta0[:, None]
    for gr in groups:
        y[gr["th"]] = gr["th0"].reshape(-1, M)

    # target at t = 0 of every member: B_ff q*_f = -B_fl q_l, one factorisation for all
    P = reference._projectors(e_g.T)
    ff = e_dst < nf
    ql0 = q0[:, lead]  # (M, n_l, d)
    b = np.zeros((nf, d, M))
    fl = ~ff
    np.add.at(b, e_src[fl], np.einsum("eab,meb->eam", P[fl], ql0[:, e_dst[fl] - nf]))
    if nf * d > 4000:
        raise ValueError(f"n_f d = {nf * d}: the peers solve the target densely (up to 4000)")
    Bff = np.zeros((nf, nf, d, d))
    np.add.at(Bff, (e_src, e_src), P)
    np.add.at(Bff, (e_src[ff], e_dst[ff]), -P[ff])
    Bff = Bff.transpose(0, 2, 1, 3).reshape(nf * d, nf * d)
    qstar0 = np.linalg.solve(Bff, b.reshape(nf * d, M)).reshape(nf, d, M).transpose(1, 0, 2)
    return {
        "n": n,
        "d": d,
        "w": w,
        "nf": nf,
        "M": M,
        "mu": mu,
        "S": S,
        "F": F,
        "Lg": Lg,
        "perm": perm,
        "inv": inv,
        "e_src": e_src,
        "e_dst": e_dst,
        "e_g": e_g,
        "deg": deg,
        "starts": starts,
        "offsets": (o_qd, o_eh, o_eta),
        "groups": groups,
        "y0": y,
        "qstar0": np.ascontiguousarray(qstar0),  # (d, n_f, M)
        "ql_ref": np.ascontiguousarray(q0[:, lead[0]].T),  # (d, M)
    }


# ----------------------------------------------------------------------------------------------
# The NumPy peer
# ----------------------------------------------------------------------------------------------
def _numpy_rhs(plan: dict[str, Any]) -> Callable[[np.ndarray], np.ndarray]:
    """The reference's right-hand side with a trailing member axis on every array."""
    n, d, w, nf, M = plan["n"], plan["d"], plan["w"], plan["nf"], plan["M"]
    S, F, Lg, mu = plan["S"], plan["F"], plan["Lg"], plan["mu"]
    e_dst, deg, starts = plan["e_dst"], plan["deg"], plan["starts"]
    e_src = plan["e_src"]
    e_g = plan["e_g"][:, :, None]
    o_qd, o_eh, o_eta = plan["offsets"]
    groups = plan["groups"]
    every_has_edge = bool(np.all(deg > 0))
    for gr in groups:
        g = gr["idx"].size
        gr["theta_flat"] = np.ascontiguousarray(gr["theta"].reshape(gr["r"], g * M))
        gr["ks_b"] = None if gr["ks_diag"] is None else gr["ks_diag"][:, :, None]
        gr["kt_b"] = None if gr["kt_diag"] is None else gr["kt_diag"][:, :, None]

    # Small graphs sum neighbours by a dense 0/1 matrix product (BLAS over the member axis
    # beats reduceat along a middle axis); large ones by reduceat over the sorted edges.
    summing = None
    if nf * e_src.size <= _DENSE_SUM_MAX:
        summing = np.zeros((nf, e_src.size))
        summing[e_src, np.arange(e_src.size)] = 1.0

    def segsum(vals):  # (k, E, M) -> (k, nf, M)
        if summing is not None:
            return summing @ vals
        if every_has_edge:
            return np.add.reduceat(vals, starts, axis=1)
        out = np.zeros((vals.shape[0], nf, M))
        np.add.at(out, (slice(None), e_src), vals)
        return out

    def apply(Kc, Kb, x):  # K_i x_i for each follower and member, x (k, g, M)
        return Kb * x if Kb is not None else np.einsum("abg,bgm->agm", Kc, x)

    def mat(A, X):  # A (a, b) times X (b, ...) over the leading axis
        return (A @ X.reshape(X.shape[0], -1)).reshape(A.shape[0], *X.shape[1:])

    def rhs(y):
        Q = y[:o_qd].reshape(d, n, M)
        qd = y[o_qd:o_eh].reshape(d, nf, M)
        eh = y[o_eh:o_eta].reshape(w, nf, M)
        eta = y[o_eta : o_eta + w]
        vc = F @ eta  # (d, M)
        vhat = mat(F, eh)
        X = np.empty((3, d, n, M))  # positions, velocities, velocity estimates of all agents
        X[0] = Q
        X[1, :, :nf], X[1, :, nf:] = qd, vc[:, None]
        X[2, :, :nf], X[2, :, nf:] = vhat, vc[:, None]
        X2 = X.reshape(3 * d, n, M)
        diff = np.repeat(X2[:, :nf], deg, axis=1)
        diff -= np.take(X2, e_dst, axis=1)
        D3 = diff.reshape(3, d, -1, M)
        D3[:2] -= e_g * np.einsum("kem,bkem->bem", e_g, D3[:2])[:, None]
        sums = segsum(diff).reshape(3, d, nf, M)
        zeta = vhat - sums[0]
        eh_dot = mat(S, eh) - mu * mat(Lg, sums[2])
        zeta_dot = mat(F, eh_dot) - sums[1]
        s = qd - zeta
        out = np.empty_like(y)
        Qdot = out[:o_qd].reshape(d, n, M)
        Qdot[:, :nf], Qdot[:, nf:] = qd, vc[:, None]
        out[o_eh:o_eta] = eh_dot.reshape(-1, M)
        out[o_eta : o_eta + w] = S @ eta
        qdd = out[o_qd:o_eh].reshape(d, nf, M)
        for gr in groups:
            sel, r, cls = gr["sel"], gr["r"], gr["cls"]
            g = gr["idx"].size
            # the model's NumPy code is batched over its last axis: followers times members
            flat = [x[:, sel].reshape(d, g * M) for x in (Q[:, :nf], qd, zeta, zeta_dot)]
            Y = cls._reference_regressor(*flat).reshape(d, r, g, M)
            th = y[gr["th"]].reshape(r, g, M)
            s_i = s[:, sel]
            tau_i = np.einsum("drgm,rgm->dgm", Y, th) - apply(gr["ks"], gr["ks_b"], s_i)
            ys = np.einsum("drgm,dgm->rgm", Y, s_i)
            out[gr["th"]] = -apply(gr["kt"], gr["kt_b"], ys).reshape(-1, M)
            mdiag, hterm = cls._reference_dynamics(gr["theta_flat"], flat[0], flat[1])
            qdd[:, sel] = (tau_i - hterm.reshape(d, g, M)) / mdiag.reshape(d, g, M)
        return out

    return rhs


def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def _numpy_min_distance(Q: np.ndarray, pairs) -> np.ndarray:
    """Least distance between agents of each member, Q (d, n, M) -> (M,): every pair, in
    blocks of pairs so that memory stays bounded."""
    iu, ju = pairs
    d, _, M = Q.shape
    if iu.size == 0:
        return np.full(M, np.inf)
    best = np.full(M, np.inf)
    step = max(1, _PAIR_CHUNK // (d * M))
    for a in range(0, iu.size, step):
        diff = Q[:, iu[a : a + step]] - Q[:, ju[a : a + step]]
        best = np.minimum(best, np.einsum("kpm,kpm->pm", diff, diff).min(axis=0))
    return np.sqrt(best)


def _numpy_run(plan, t_final, dt, sample_every, metrics_only):
    """RK4 of the batch; samples (or running metrics) as the reference samples."""
    n, d, nf, M = plan["n"], plan["d"], plan["nf"], plan["M"]
    o_qd = plan["offsets"][0]
    inv, qstar0, ql_ref = plan["inv"], plan["qstar0"], plan["ql_ref"]
    rhs = _numpy_rhs(plan)
    pairs = _pairs(n)
    h = float(dt)
    n_steps, samples = _grid(t_final, h, sample_every)
    K = len(samples)
    if metrics_only:
        res = {
            "least_distance": np.full(M, np.inf),
            "max_position_error": np.zeros((M, nf)),
            "final_position_error": np.zeros((M, nf)),
        }
    else:
        res = {
            "q": np.empty((M, K, n, d)),
            "position_error": np.empty((M, K, nf)),
            "min_distance": np.empty((M, K)),
        }

    def record(j, y):
        Q = y[:o_qd].reshape(d, n, M)
        qstar = qstar0 + (Q[:, nf] - ql_ref)[:, None]
        err = np.sqrt(((Q[:, :nf] - qstar) ** 2).sum(axis=0)).T  # (M, n_f)
        dist = _numpy_min_distance(Q, pairs)
        if metrics_only:
            np.minimum(res["least_distance"], dist, out=res["least_distance"])
            np.maximum(res["max_position_error"], err, out=res["max_position_error"])
            res["final_position_error"][...] = err
        else:
            res["q"][:, j] = Q.transpose(2, 1, 0)[:, inv]
            res["position_error"][:, j] = err
            res["min_distance"][:, j] = dist

    y = plan["y0"]
    record(0, y)
    j = 1
    for k in range(1, n_steps + 1):
        k1 = rhs(y)
        k2 = rhs(y + (0.5 * h) * k1)
        k3 = rhs(y + (0.5 * h) * k2)
        k4 = rhs(y + h * k3)
        y = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if j < K and samples[j] == k:
            record(j, y)
            j += 1
    res["t"] = np.array(samples, dtype=float) * h
    return res


def numpy_ensemble(
    *, t_final, dt, sample_every=1, metrics_only=False, **inputs
) -> dict[str, np.ndarray]:
    """The NumPy reference's closed loop for ``M`` members at once: one RK4 over the batch,
    every stage evaluated for all agents of all members before the next.

    ``inputs`` are :func:`bearingrs.reference.simulate`'s with ``q0`` ``(M, n, d)``,
    ``qdot0`` ``(M, n_f, d)``, ``eta_hat0`` ``(M, n_f, w)`` and ``theta_hat0`` (a list over
    followers of ``(M, r_i)``, or ``(M, n_f, r)``) stacked over members; a model's ``theta``
    may be ``(M, r)``, one per member. Returns ``t`` ``(K,)``, ``q`` ``(M, K, n, d)``,
    ``position_error`` ``(M, K, n_f)`` and ``min_distance`` ``(M, K)``; with
    ``metrics_only`` instead, at constant memory, ``least_distance`` ``(M,)`` (over the
    samples), ``max_position_error`` and ``final_position_error`` ``(M, n_f)``.
    """
    plan = _setup(**inputs)
    return _numpy_run(plan, t_final, dt, sample_every, metrics_only)


# ----------------------------------------------------------------------------------------------
# The jax peer
# ----------------------------------------------------------------------------------------------
def available() -> bool:
    """Whether jax is installed (the jax peer is optional)."""
    import importlib.util

    return importlib.util.find_spec("jax") is not None


def _jax():
    """jax and jax.numpy in double precision (the peers are compared to 1e-10)."""
    import jax

    # process-wide, and needed before the first array is made: the closed loop runs in float64
    jax.config.update("jax_enable_x64", True)
    return jax, jax.numpy


def _jax_planar_coefficients(kind, theta):
    """``(a, b, k1, k2, k3, d1, m2, d2)`` of the planar kinds, as the reference reads them."""
    if kind == "seed_planar":
        a, b, k1, k2, d1, m2, k3, d2 = theta
        return a, b, k1, k2, k3, d1, m2, d2
    a, b, d1, m2, d2 = theta
    return a, b, -0.5 * b, -0.5 * b, 0.5 * b, d1, m2, d2


def _jax_model(kind: str):
    """``(regressor, dynamics)`` of one model kind in jax, for ``g`` followers of one member:
    ``regressor(q, qd, z, zd)`` ``(d, r, g)`` and ``dynamics(theta, q, qd)`` giving
    ``diag(M)`` and ``C qd + D qd + g``, each the model class's ``_reference_*`` rewritten
    without in-place writes."""
    _, jnp = _jax()

    if kind in ("seed_planar", "consistent_planar"):

        def dynamics(theta, q, qd):
            a, b, k1, k2, k3, d1, m2, d2 = _jax_planar_coefficients(kind, theta)
            s2 = jnp.sin(q[1])
            mdiag = jnp.stack([a + b * jnp.cos(q[1]), jnp.broadcast_to(m2, q[1].shape)])
            h = jnp.stack(
                [(k1 + k2) * s2 * qd[0] * qd[1] + d1 * qd[0], k3 * s2 * qd[0] * qd[0] + d2 * qd[1]]
            )
            return mdiag, h

        if kind == "seed_planar":

            def regressor(q, qd, z, zd):
                s2, c2 = jnp.sin(q[1]), jnp.cos(q[1])
                o = jnp.zeros_like(q[0])
                row0 = [zd[0], c2 * zd[0], s2 * qd[1] * z[0], s2 * qd[0] * z[1], qd[0], o, o, o]
                row1 = [o, o, o, o, o, zd[1], s2 * qd[0] * z[0], qd[1]]
                return jnp.stack([jnp.stack(row0), jnp.stack(row1)])

        else:

            def regressor(q, qd, z, zd):
                s2, c2 = jnp.sin(q[1]), jnp.cos(q[1])
                o = jnp.zeros_like(q[0])
                y01 = c2 * zd[0] - 0.5 * s2 * (qd[1] * z[0] + qd[0] * z[1])
                row0 = [zd[0], y01, qd[0], o, o]
                row1 = [o, 0.5 * s2 * qd[0] * z[0], o, zd[1], qd[1]]
                return jnp.stack([jnp.stack(row0), jnp.stack(row1)])

        return regressor, dynamics
    if kind == "point_mass":

        def regressor(q, qd, z, zd):
            return jnp.stack([zd, qd], axis=1)

        def dynamics(theta, q, qd):
            return jnp.broadcast_to(theta[0], q.shape), theta[1] * qd

        return regressor, dynamics
    if kind == "marine_vehicle":

        def regressor(q, qd, z, zd):
            Y = jnp.zeros((3, 10, q.shape[1]))
            for i in range(3):
                Y = Y.at[i, i].set(zd[i]).at[i, 3 + i].set(qd[i])
                Y = Y.at[i, 6 + i].set(jnp.abs(qd[i]) * qd[i])
            return Y.at[2, 9].set(1.0)

        def dynamics(theta, q, qd):
            damping = theta[3:6] + theta[6:9] * jnp.abs(qd)
            restoring = jnp.zeros_like(qd).at[2].set(theta[9])
            return theta[0:3], damping * qd + restoring

        return regressor, dynamics
    raise NotImplementedError(f"the jax peer has no model of kind {kind!r}")


_JAX_RUNS: dict[tuple, Any] = {}


def _jax_program(plan, t_final, dt, sample_every, metrics_only):
    """``(run, arguments)``: ``run(*arguments)`` is the jitted ensemble (``vmap`` of one
    member's run over the members), ``arguments`` its inputs on the device."""
    jax, jnp = _jax()
    lax = jax.lax
    n, d, w, nf = plan["n"], plan["d"], plan["w"], plan["nf"]
    mu = plan["mu"]
    o_qd, o_eh, o_eta = plan["offsets"]
    e_src, e_dst = plan["e_src"], plan["e_dst"]
    E = e_src.size
    inv = plan["inv"]
    iu, ju = _pairs(n)
    h = float(dt)
    n_steps, samples = _grid(t_final, h, sample_every)
    se = max(1, int(sample_every))
    n_full, rest = n_steps // se, n_steps % se
    dense_sum = nf * E <= _DENSE_SUM_MAX
    groups = []
    for gr in plan["groups"]:
        regressor, dynamics = _jax_model(gr["kind"])
        groups.append((gr, regressor, dynamics))

    shared = {
        "S": plan["S"],
        "F": plan["F"],
        "Lg": plan["Lg"],
        "e_g": plan["e_g"],
        "summing": np.eye(nf)[e_src].T if dense_sum else np.zeros((0, 0)),
        "incidence": np.eye(n)[e_src] - np.eye(n)[e_dst] if dense_sum else np.zeros((0, 0)),
        "gains": [
            (
                gr["ks"] if gr["ks_diag"] is None else gr["ks_diag"],
                gr["kt"] if gr["kt_diag"] is None else gr["kt_diag"],
            )
            for gr in plan["groups"]
        ],
    }
    member = {
        "y0": plan["y0"],
        "qstar0": plan["qstar0"],
        "ql_ref": plan["ql_ref"],
        "theta": [gr["theta"] for gr in plan["groups"]],
    }

    def apply(K, diagonal, x):
        return K * x if diagonal else jnp.einsum("abg,bg->ag", K, x)

    def rhs(y, theta, c):
        Q = y[:o_qd].reshape(d, n)
        qd = y[o_qd:o_eh].reshape(d, nf)
        eh = y[o_eh:o_eta].reshape(w, nf)
        eta = y[o_eta : o_eta + w]
        vc = c["F"] @ eta
        vhat = c["F"] @ eh
        lead_v = jnp.broadcast_to(vc[:, None], (d, n - nf))
        X = jnp.concatenate(
            [Q, jnp.concatenate([qd, lead_v], 1), jnp.concatenate([vhat, lead_v], 1)], 0
        )
        diff = X @ c["incidence"].T if dense_sum else X[:, e_src] - X[:, e_dst]  # (3d, E)
        pv = diff[: 2 * d].reshape(2, d, E)
        e_g = c["e_g"]
        pv = pv - e_g * jnp.einsum("ke,bke->be", e_g, pv)[:, None]
        diff = jnp.concatenate([pv.reshape(2 * d, E), diff[2 * d :]], 0)
        if dense_sum:
            sums = diff @ c["summing"].T
        else:
            sums = jax.ops.segment_sum(diff.T, e_src, nf, indices_are_sorted=True).T
        sums = sums.reshape(3, d, nf)
        zeta = vhat - sums[0]
        eh_dot = c["S"] @ eh - mu * (c["Lg"] @ sums[2])
        zeta_dot = c["F"] @ eh_dot - sums[1]
        s = qd - zeta
        qdd = jnp.zeros((d, nf))
        theta_dots = []
        for (gr, regressor, dynamics), th_true, (ks, kt) in zip(groups, theta, c["gains"]):
            sel, r = gr["sel"], gr["r"]
            q_i, qd_i, s_i = Q[:, :nf][:, sel], qd[:, sel], s[:, sel]
            Y = regressor(q_i, qd_i, zeta[:, sel], zeta_dot[:, sel])
            th = y[gr["th"]].reshape(r, -1)
            tau = jnp.einsum("drg,rg->dg", Y, th) - apply(ks, gr["ks_diag"] is not None, s_i)
            ys = jnp.einsum("drg,dg->rg", Y, s_i)
            theta_dots.append(-apply(kt, gr["kt_diag"] is not None, ys).ravel())
            mdiag, hterm = dynamics(th_true, q_i, qd_i)
            qdd = qdd.at[:, sel].set((tau - hterm) / mdiag)
        Qdot = jnp.concatenate([qd, jnp.broadcast_to(vc[:, None], (d, n - nf))], 1)
        parts = [Qdot.ravel(), qdd.ravel(), eh_dot.ravel(), c["S"] @ eta, *theta_dots]
        return jnp.concatenate(parts)

    def step(y, theta, c):
        k1 = rhs(y, theta, c)
        k2 = rhs(y + (0.5 * h) * k1, theta, c)
        k3 = rhs(y + (0.5 * h) * k2, theta, c)
        k4 = rhs(y + h * k3, theta, c)
        return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def sample(y, m):
        Q = y[:o_qd].reshape(d, n)
        qstar = m["qstar0"] + (Q[:, nf] - m["ql_ref"])[:, None]
        err = jnp.sqrt(jnp.sum((Q[:, :nf] - qstar) ** 2, axis=0))
        if iu.size:
            pair = Q[:, iu] - Q[:, ju]
            dist = jnp.sqrt(jnp.min(jnp.sum(pair * pair, axis=0)))
        else:
            dist = jnp.inf
        return Q.T[inv], err, dist

    # one member's step and sample, mapped over the trailing member axis of the state
    # (L, M): the loop carries the batch, members-last as the NumPy peer lays it out
    batch_step = jax.vmap(step, in_axes=(-1, -1, None), out_axes=-1)
    batch_sample = jax.vmap(sample, in_axes=(-1, -1), out_axes=0)

    def ensemble(m, c):
        targets = {"qstar0": m["qstar0"], "ql_ref": m["ql_ref"]}

        def advance(y, count):
            return lax.fori_loop(0, count, lambda _, y: batch_step(y, m["theta"], c), y)

        y = m["y0"]
        q, err, dist = batch_sample(y, targets)
        if metrics_only:

            def interval(carry, count):
                y, least, largest, _final = carry
                y = advance(y, count)
                _, err, dist = batch_sample(y, targets)
                return (y, jnp.minimum(least, dist), jnp.maximum(largest, err), err), None

            carry = (y, dist, err, err)
            carry, _ = lax.scan(lambda carry, _: interval(carry, se), carry, None, length=n_full)
            if rest:
                carry, _ = interval(carry, rest)
            _, least, largest, final = carry
            return {
                "least_distance": least,
                "max_position_error": largest,
                "final_position_error": final,
            }

        def interval(y, _):
            y = advance(y, se)
            return y, batch_sample(y, targets)

        y, (qs, errs, dists) = lax.scan(interval, y, None, length=n_full)
        parts = [(q[None], err[None], dist[None]), (qs, errs, dists)]
        if rest:
            parts.append(tuple(x[None] for x in batch_sample(advance(y, rest), targets)))
        qs, errs, dists = (jnp.concatenate(x) for x in zip(*parts))
        return {  # samples first in the loop, members first in the result
            "q": jnp.swapaxes(qs, 0, 1),
            "position_error": jnp.swapaxes(errs, 0, 1),
            "min_distance": jnp.swapaxes(dists, 0, 1),
        }

    # what the traced program closes over: equal keys run the same program, so a second
    # call of the same shapes reuses jax's compilation instead of tracing a new closure
    key = (
        n,
        d,
        w,
        nf,
        mu,
        h,
        n_steps,
        se,
        metrics_only,
        e_src.tobytes(),
        e_dst.tobytes(),
        inv.tobytes(),
        tuple(
            (gr["kind"], str(gr["sel"]), gr["r"], gr["ks_diag"] is None, gr["kt_diag"] is None)
            for gr, _, _ in groups
        ),
    )
    if key not in _JAX_RUNS:
        _JAX_RUNS[key] = jax.jit(ensemble)
    arguments = jax.device_put((member, shared))
    return _JAX_RUNS[key], arguments, np.array(samples, dtype=float) * h


def jax_ensemble(
    *, t_final, dt, sample_every=1, metrics_only=False, **inputs
) -> dict[str, np.ndarray]:
    """:func:`numpy_ensemble` in jax: one member's closed loop (the same RK4, sampling and
    metrics) under ``jax.vmap`` over the members, the whole run one ``jax.jit`` of a
    ``lax.scan`` over samples of a ``lax.fori_loop`` over steps, in float64. Same inputs and
    outputs (NumPy arrays)."""
    plan = _setup(**inputs)
    run, arguments, t = _jax_program(plan, t_final, dt, sample_every, metrics_only)
    out = {k: np.asarray(v) for k, v in run(*arguments).items()}
    out["t"] = t
    return out


# ----------------------------------------------------------------------------------------------
# Timing
# ----------------------------------------------------------------------------------------------
def draw_members(sc: br.Scenario, count: int, spread: float = 1.0, seed: int = 0) -> list:
    """``count`` members: the scenario's follower positions plus offsets in
    ``[-spread, spread)`` from a fixed-seed generator."""
    fp = np.asarray(sc.initial.follower_positions)
    rng = np.random.default_rng(seed)
    return list(fp + rng.uniform(-spread, spread, (int(count), *fp.shape)))


def _spread(times: list[float]) -> tuple[float, float, float]:
    return min(times), statistics.median(times), max(times)


def time_peers(
    sc: br.Scenario,
    members: int | Sequence[Any],
    t_final: float,
    dt: float,
    *,
    sample_every: int = 1,
    metrics_only: bool = True,
    repeats: int = 3,
    peers: Sequence[str] | None = None,
) -> dict[str, dict[str, Any]]:
    """Seconds per call and follower-steps per second of each peer on ``members`` (a count,
    drawn by :func:`draw_members`, or the initials themselves), repeats interleaved.

    Per peer: ``call`` (inputs, set-up and run: what a user waits for) and ``step`` (the
    stepping loop with its sampling alone), each as ``(min, median, max)`` seconds, with
    ``call_rate`` and ``step_rate`` the follower-steps per second of those, also ``(min,
    median, max)``. The jax peer also reports ``compile`` (seconds to trace and compile,
    paid once per shape and left out of ``call``). ``peers`` defaults to ``numpy`` and, when
    installed, ``jax``.
    """
    initials = draw_members(sc, members) if isinstance(members, int) else list(members)
    nf = sc.formation.n_followers
    n_steps, _ = _grid(t_final, dt, sample_every)
    work = len(initials) * nf * n_steps
    names = list(peers) if peers is not None else ["numpy", *(["jax"] if available() else [])]
    kw = {"t_final": t_final, "dt": dt, "sample_every": sample_every}

    def numpy_call():
        t0 = time.perf_counter()
        plan = _setup(**inputs_from_scenario(sc, initials))
        t1 = time.perf_counter()
        _numpy_run(plan, metrics_only=metrics_only, **kw)
        t2 = time.perf_counter()
        return t2 - t0, t2 - t1

    def jax_call():
        t0 = time.perf_counter()
        plan = _setup(**inputs_from_scenario(sc, initials))
        run, arguments, _ = _jax_program(plan, metrics_only=metrics_only, **kw)
        t1 = time.perf_counter()
        out = run(*arguments)
        for v in out.values():
            v.block_until_ready()
        t2 = time.perf_counter()
        _ = {k: np.asarray(v) for k, v in out.items()}  # a user's call ends in NumPy arrays
        t3 = time.perf_counter()
        return t3 - t0, t2 - t1

    calls = {"numpy": numpy_call, "jax": jax_call}
    report: dict[str, dict[str, Any]] = {}
    for name in names:
        report[name] = {"members": len(initials), "followers": nf, "steps": n_steps}
    if "jax" in names:
        plan = _setup(**inputs_from_scenario(sc, initials))
        run, arguments, _ = _jax_program(plan, metrics_only=metrics_only, **kw)
        t0 = time.perf_counter()
        run.lower(*arguments).compile()
        report["jax"]["compile"] = time.perf_counter() - t0
        jax_call()  # fills jit's own cache, so that no repeat below compiles
    samples: dict[str, list[tuple[float, float]]] = {name: [] for name in names}
    for _ in range(repeats):
        for name in names:
            samples[name].append(calls[name]())
    for name in names:
        call = _spread([c for c, _ in samples[name]])
        step = _spread([s for _, s in samples[name]])
        report[name].update(
            call=call,
            step=step,
            call_rate=tuple(work / t for t in reversed(call)),
            step_rate=tuple(work / t for t in reversed(step)),
        )
    return report


def main() -> int:
    import argparse
    import os
    import platform

    parser = argparse.ArgumentParser(description="Times the ensemble peers on the seed example.")
    parser.add_argument("--members", type=int, nargs="+", default=[1000])
    parser.add_argument("--t-final", type=float, default=1.0)
    parser.add_argument("--dt", type=float, default=1e-3)
    parser.add_argument("--sample-every", type=int, default=1)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--full", action="store_true", help="keep every sample, not metrics")
    args = parser.parse_args()
    sc = br.scenarios.seed_example()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
        f"load {os.getloadavg()[0]:.1f}, numpy {np.__version__}"
        + (f", jax {__import__('jax').__version__}" if available() else ", no jax")
    )
    header = f"{'peer':<7}{'members':>9}{'call s (min/med/max)':>26}{'step fs/s (med)':>17}"
    print(header + f"{'compile s':>11}")
    for m in args.members:
        rep = time_peers(
            sc,
            m,
            args.t_final,
            args.dt,
            sample_every=args.sample_every,
            metrics_only=not args.full,
            repeats=args.repeats,
        )
        for name, r in rep.items():
            call = "/".join(f"{t:.3g}" for t in r["call"])
            compile_s = f"{r['compile']:.3g}" if "compile" in r else "-"
            print(f"{name:<7}{m:>9}{call:>26}{r['step_rate'][1]:>17.3g}{compile_s:>11}")
    print("fs/s = follower-steps per second of the stepping loop alone")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
