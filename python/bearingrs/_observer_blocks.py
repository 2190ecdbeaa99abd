"""The extreme eigenvalues of ``P_f``, the observer's Lyapunov matrix
(``S_f^T P_f + P_f S_f = -I``), blockwise in the eigenbasis of ``L_ff``.

``S_f = I (x) S - mu L_ff (x) P F^T F``; with ``L_ff = U diag(lambda_k) U^T``, ``(U (x) I)``
makes it block diagonal with blocks ``A_k = S - mu lambda_k P F^T F``, and ``P_f`` with the
blocks ``P_k`` that solve ``A_k^T P_k + P_k A_k = -I`` (each ``w x w``, solved through its
Kronecker form). Only the spectrum of ``L_ff`` is needed, never ``P_f`` itself."""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import InvalidInput

#: The most followers whose ``L_ff`` spectrum is computed densely.
FOLLOWER_LIMIT = 2000


def lyapunov_block(A: np.ndarray) -> np.ndarray:
    """``X`` with ``A^T X + X A = -I``."""
    w = A.shape[0]
    eye = np.eye(w)
    # vec(A^T X) + vec(X A) = (I (x) A^T + A^T (x) I) vec(X), column-major vec
    K = np.kron(eye, A.T) + np.kron(A.T, eye)
    x = np.linalg.solve(K, -eye.reshape(-1, order="F"))
    X = x.reshape(w, w, order="F")
    return 0.5 * (X + X.T)


def observer_blocks(sc: Any, observer_gain: float | None = None) -> tuple[float, float]:
    """``(lambda_min(P_f), lambda_max(P_f))`` for the scenario (or another observer gain);
    NaN when some block is not Hurwitz (the observer gain condition fails)."""
    nf = sc.formation.n_followers
    if nf > FOLLOWER_LIMIT:
        raise InvalidInput(
            f"sc: {nf} followers; P_f's spectrum is computed densely up to {FOLLOWER_LIMIT}"
        )
    mu = float(sc.controller.observer_gain if observer_gain is None else observer_gain)
    L_ff = np.asarray(sc.formation.laplacian(part="ff"), dtype=float)
    eigs = np.unique(np.round(np.linalg.eigvalsh(L_ff), 13))
    S, F = np.asarray(sc.leader.S, dtype=float), np.asarray(sc.leader.F, dtype=float)
    P = np.asarray(sc.leader.riccati(), dtype=float)
    G = P @ F.T @ F
    lo, hi = np.inf, -np.inf
    for lam in eigs:
        A = S - mu * lam * G
        if np.max(np.linalg.eigvals(A).real) >= 0:
            return float("nan"), float("nan")
        ev = np.linalg.eigvalsh(lyapunov_block(A))
        lo, hi = min(lo, float(ev[0])), max(hi, float(ev[-1]))
    return lo, hi
