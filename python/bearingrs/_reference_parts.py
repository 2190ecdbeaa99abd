"""The NumPy reference's parts: the models' matrices and regressors, the bearing Laplacian,
the Riccati solution, the least distance, conjugate gradients and the gain stacks that
:mod:`bearingrs.reference` assembles into the closed loop."""

from __future__ import annotations

import itertools

import numpy as np

_DENSE_TARGET_MAX = 4000  # n_f * d up to which the target is solved densely
_DENSE_V2_MAX = 60  # w * n_f up to which P_f comes from the dense Kronecker system
_MODAL_V2_MAX = 2000  # n_f up to which P_f comes from the eigen-decomposition of L_ff
_PAIRWISE_MAX = 5000  # n up to which min_distance is the O(n^2) chunked scan


def _model(kind: str, dim: int):
    """The registered model class of ``kind``, checked for dimension ``dim``. The reference
    of each model is its class's NumPy code (``_reference_*``), never the Rust core's."""
    from .models import _REGISTRY

    if kind not in _REGISTRY:
        raise ValueError(f"unknown model kind {kind!r}; expected one of {sorted(_REGISTRY)}")
    cls = _REGISTRY[kind]
    if cls._dim is not None and cls._dim != dim:
        raise ValueError(f"model {kind!r} needs dim = {cls._dim}, got {dim}")
    return cls


def _kind(kind: str, dim: int) -> int:
    """Validate a model kind for dimension ``dim``; return its number of parameters."""
    cls = _model(kind, dim)
    return 2 if cls._n_params is None else cls._n_params


def model_matrices(kind, theta, q, qdot, restoring=False):
    """(M, C, D) of one agent of model ``kind`` with true parameters ``theta`` at (q, qdot);
    (M, C, D, g) with the restoring force ``g`` when ``restoring``."""
    q = np.asarray(q, dtype=float).reshape(-1, 1)
    theta = np.asarray(theta, dtype=float)
    r = _kind(kind, q.shape[0])
    if theta.shape != (r,):
        raise ValueError(f"theta for {kind!r} must have {r} entries")
    qd = np.asarray(qdot, dtype=float).reshape(-1, 1)
    M, C, D, g = _model(kind, q.shape[0])._reference_matrices(theta[:, None], q, qd)
    out = (M[:, :, 0], C[:, :, 0], D[:, :, 0])
    return (*out, g[:, 0]) if restoring else out


def regressor(kind, theta_len_or_dim, q, qdot, zeta, zeta_dot):
    """Regressor Y (d x r) of one agent: Y theta = M(q) zeta_dot + C(q, qdot) zeta + D qdot + g.

    The dimension is taken from ``q``; ``theta_len_or_dim`` is accepted for API compatibility
    and, unless None, must equal either r or d of the model (it is otherwise unused).
    """
    q = np.asarray(q, dtype=float)
    r = _kind(kind, q.size)
    if theta_len_or_dim is not None and int(theta_len_or_dim) not in (r, q.size):
        raise ValueError(f"theta_len_or_dim = {theta_len_or_dim} is neither r = {r} nor d")
    args = [np.asarray(x, dtype=float).reshape(-1, 1) for x in (q, qdot, zeta, zeta_dot)]
    return _model(kind, q.size)._reference_regressor(*args)[:, :, 0]


# ----------------------------------------------------------------------------------------------
# Graph matrices, Riccati and Lyapunov equations
# ----------------------------------------------------------------------------------------------
def _directed(edges, bearings):
    """Both directions of each undirected edge: (src, dst, g) with g_ji = -g_ij."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    g = np.asarray(bearings, dtype=float).reshape(len(e), -1)
    src, dst = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
    return src, dst, np.vstack([g, -g])


def _projectors(g):
    """P(g) = I - g g^T for each row of g: (m, d) -> (m, d, d)."""
    return np.eye(g.shape[1]) - g[:, :, None] * g[:, None, :]


def bearing_laplacian(n, dim, edges, bearings):
    """Dense bearing Laplacian (n dim x n dim), PSD convention, agents in the user's order."""
    src, dst, g = _directed(edges, bearings)
    P = _projectors(g.reshape(-1, dim))
    B = np.zeros((n, n, dim, dim))
    np.add.at(B, (src, src), P)
    np.add.at(B, (src, dst), -P)
    return B.transpose(0, 2, 1, 3).reshape(n * dim, n * dim)


def laplacian(n, edges):
    """Graph Laplacian (degree minus adjacency), n x n."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    L = np.zeros((n, n))
    np.add.at(L, (e[:, 0], e[:, 1]), -1.0)
    np.add.at(L, (e[:, 1], e[:, 0]), -1.0)
    L[np.diag_indices(n)] -= L.sum(axis=1)
    return L


def _lyap(A, Q):
    """Solve A^T X + X A = -Q via the dense Kronecker system (row-major vec)."""
    k = A.shape[0]
    eye = np.eye(k)
    K = np.kron(A.T, eye) + np.kron(eye, A.T)
    X = np.linalg.solve(K, -np.asarray(Q, dtype=float).ravel()).reshape(k, k)
    return 0.5 * (X + X.T)


def riccati(S, F):
    """SPD solution P of P S^T + S P - P F^T F P + I = 0 (the observer's Riccati equation).

    Stable invariant subspace of the Hamiltonian [[S^T, -F^T F], [-I, -S]], then two Newton
    (Kleinman) refinement steps. Raises ValueError if no stabilising solution exists.
    """
    S = np.asarray(S, dtype=float)
    F = np.asarray(F, dtype=float)
    w = S.shape[0]
    A, G, eye = S.T, F.T @ F, np.eye(w)
    H = np.block([[A, -G], [-eye, -A.T]])
    lam, U = np.linalg.eig(H)
    stable = np.argsort(lam.real)[:w]
    if np.any(lam.real[stable] >= -1e-12 * max(1.0, np.abs(lam).max())):
        raise ValueError(
            "riccati: Hamiltonian has eigenvalues on the imaginary axis ((S, F) not detectable?)"
        )
    U = U[:, stable]
    X = np.linalg.solve(U[:w].T, U[w:].T).T.real  # U2 U1^{-1}
    X = 0.5 * (X + X.T)
    for _ in range(2):
        X = _lyap(A - G @ X, eye + X @ G @ X)
    if np.linalg.eigvalsh(X).min() <= 0:
        raise ValueError("riccati: solution is not positive definite")
    return X


# ----------------------------------------------------------------------------------------------
# Geometry at samples
# ----------------------------------------------------------------------------------------------
def _min_distance(Q):
    """Least distance over all pairs of rows of Q (exact for every n)."""
    n, d = Q.shape
    if n < 2:
        return np.inf
    if n <= _PAIRWISE_MAX:
        best, chunk = np.inf, max(1, 2_000_000 // (n * d))
        cols = np.arange(n)
        for a in range(0, n - 1, chunk):
            diff = Q[a : a + chunk, None, :] - Q[None, :, :]
            d2 = np.einsum("ijk,ijk->ij", diff, diff)
            d2[cols[a : a + chunk, None] >= cols[None, :]] = np.inf
            best = min(best, d2.min())
        return float(np.sqrt(best))
    # Large n: an upper bound h from neighbours in x order, then an exact uniform-grid search
    # with cell size h (any pair closer than h lies in the same or an adjacent cell).
    Qs = Q[np.argsort(Q[:, 0], kind="stable")]
    h = min(np.sqrt(((Qs[k:] - Qs[:-k]) ** 2).sum(axis=1)).min() for k in (1, 2, 3))
    if h == 0.0:
        return 0.0
    cell = np.floor((Q - Q.min(axis=0)) / h).astype(np.int64) + 1
    ext = cell.max(axis=0) + 2
    if float(np.prod(ext.astype(float))) > 2.0**62:
        return float("nan")  # grid keys would overflow int64 (absurd spread of positions)
    strides = np.concatenate([[1], np.cumprod(ext[:-1])])
    key = cell @ strides
    perm = np.argsort(key, kind="stable")
    ks, Qp = key[perm], Q[perm]
    best, rows = h * h, np.arange(n)
    for off in itertools.product((-1, 0, 1), repeat=d):
        target = ks + int(np.dot(off, strides))
        lo = np.searchsorted(ks, target, side="left")
        cnt = np.searchsorted(ks, target, side="right") - lo
        tot = int(cnt.sum())
        if tot == 0:
            continue
        i = np.repeat(rows, cnt)
        j = np.arange(tot) + np.repeat(lo - (np.cumsum(cnt) - cnt), cnt)
        keep = i != j
        diff = Qp[i[keep]] - Qp[j[keep]]
        if len(diff):
            best = min(best, np.einsum("ij,ij->i", diff, diff).min())
    return float(np.sqrt(best))


def _cg(matvec, b, diag):
    """Jacobi-preconditioned conjugate gradients for an SPD operator (tolerance 1e-14 |b|)."""
    x = np.zeros_like(b)
    r = b.copy()
    minv = np.where(diag > 1e-12 * diag.max(), 1.0 / np.where(diag > 0, diag, 1.0), 1.0)
    z = minv * r
    p = z.copy()
    rz = r @ z
    tol = 1e-14 * np.linalg.norm(b)
    for _ in range(20 * b.size + 100):
        if np.linalg.norm(r) <= tol:
            break
        Ap = matvec(p)
        alpha = rz / (p @ Ap)
        x += alpha * p
        r -= alpha * Ap
        z = minv * r
        rz, rz_old = r @ z, rz
        p = z + (rz / rz_old) * p
    return x


# ----------------------------------------------------------------------------------------------
# Closed-loop simulation
# ----------------------------------------------------------------------------------------------
def _gain_stack(gains, idx, k):
    """Per-follower gains (scalar or k x k) -> (g, k, k), (k, k, g) and, if diagonal, (k, g)."""
    eye = np.eye(k)
    K = np.array(
        [
            np.asarray(gains[i], dtype=float) * eye if np.ndim(gains[i]) == 0 else gains[i]
            for i in idx
        ],
        dtype=float,
    ).reshape(-1, k, k)
    diag = np.diagonal(K, axis1=1, axis2=2)
    is_diag = np.array_equal(K, diag[:, :, None] * eye)
    return K, np.ascontiguousarray(K.transpose(1, 2, 0)), (diag.T.copy() if is_diag else None)


def _apply(Kc, Kdiag, x):
    """K_i x_i for a stack of gains, x is (k, g)."""
    return Kdiag * x if Kdiag is not None else np.einsum("abg,bg->ag", Kc, x)
