"""The reference's closed loop as one ODE (:class:`ClosedLoopRef`) and the outputs recorded
along a run of it (:class:`Outputs`), shared by the ideal and the communicating reference."""

from __future__ import annotations

import numpy as np

from ._reference_parts import (
    _DENSE_TARGET_MAX,
    _DENSE_V2_MAX,
    _MODAL_V2_MAX,
    _apply,
    _cg,
    _directed,
    _gain_stack,
    _kind,
    _lyap,
    _min_distance,
    _model,
    _projectors,
    riccati,
)


class ClosedLoopRef:
    """The reference's closed loop (leader system, observer, adaptive EL followers) as one
    autonomous ODE ``y' = rhs(t, y)``, built by :func:`closed_loop`.

    ``y0`` is the flat initial state; ``rhs(t, y)`` has SciPy's signature (``t`` is unused)
    and is exactly the right-hand side :func:`simulate` integrates. The layout of ``y`` is
    the reference's own; read positions out of it with :meth:`positions` (all agents) or
    :meth:`follower_positions` (followers in ascending order), both in user numbering.
    """

    def __init__(
        self,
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
    ):
        d, n, mu = int(dim), int(n), float(observer_gain)
        S = np.asarray(S, dtype=float)
        w = S.shape[0]
        F = np.asarray(F, dtype=float).reshape(d, w)
        eta0 = np.asarray(eta0, dtype=float).reshape(w)
        lead = np.array(sorted({int(i) for i in leaders}), dtype=np.int64)
        if lead.size == 0:
            raise ValueError("leaders: at least one leader is required")
        foll = np.setdiff1d(np.arange(n), lead)
        nf = foll.size
        if len(models) != nf:
            raise ValueError(f"models: expected {nf} entries (one per follower), got {len(models)}")
        # Internal numbering: followers 0..nf-1, then leaders; perm[internal] = user index.
        # Internal arrays are component-first: positions (d, n), eta_hat (w, nf), ...
        perm = np.concatenate([foll, lead])
        inv = np.empty(n, dtype=np.int64)
        inv[perm] = np.arange(n)
        q0 = np.asarray(q0, dtype=float).reshape(n, d)

        # Directed edges leaving a follower, sorted by source: neighbour sums are segment sums.
        src, dst, g = _directed(edges, bearings)
        src, dst, g = inv[src], inv[dst], g.reshape(-1, d)
        order = np.argsort(src, kind="stable")
        order = order[src[order] < nf]
        e_src, e_dst, e_g = src[order], dst[order], np.ascontiguousarray(g[order].T)
        deg = np.bincount(e_src, minlength=nf)
        starts = np.concatenate([[0], np.cumsum(deg)[:-1]])

        def segsum(vals):  # (k, E) -> (k, nf)
            if np.all(deg > 0):
                return np.add.reduceat(vals, starts, axis=1)
            return np.array([np.bincount(e_src, weights=v, minlength=nf) for v in vals])

        def proj_sum(X):  # sum_j P(g_ij) (x_i - x_j) per follower, X (d, n) internal numbering
            diff = np.repeat(X[:, :nf], deg, axis=1) - np.take(X, e_dst, axis=1)
            return segsum(diff - e_g * np.einsum("ke,ke->e", e_g, diff))

        Lg = riccati(S, F) @ F.T

        # Model groups: followers sharing a kind are processed together.
        kinds = [str(m[0]) for m in models]
        o_qd = n * d
        o_eh = o_qd + nf * d
        o_eta = o_eh + nf * w
        th_off = o_eta + w
        groups = []
        for kind in dict.fromkeys(kinds):
            r = _kind(kind, d)
            idx = np.array([i for i, k in enumerate(kinds) if k == kind], dtype=np.int64)
            sel = slice(idx[0], idx[-1] + 1) if np.all(np.diff(idx) == 1) else idx
            cls = _model(kind, d)
            th_true = [cls._default_theta if models[i][1] is None else models[i][1] for i in idx]
            theta = np.array(th_true, dtype=float).reshape(-1, r).T
            _, ks, ks_diag = _gain_stack(k_s, idx, d)
            kt_g, kt, kt_diag = _gain_stack(k_theta, idx, r)
            th0 = np.array([np.asarray(theta_hat0[i], dtype=float).reshape(r) for i in idx]).T
            groups.append(
                {
                    "kind": kind,
                    "cls": cls,
                    "idx": idx,
                    "sel": sel,
                    "r": r,
                    "theta": theta,
                    "ks": ks,
                    "ks_diag": ks_diag,
                    "kt": kt,
                    "kt_diag": kt_diag,
                    "kt_inv": np.linalg.inv(kt_g),
                    "th0": th0,
                    "th": slice(th_off, th_off + idx.size * r),
                }
            )
            th_off += idx.size * r

        y = np.empty(th_off)
        y[:o_qd] = q0[perm].T.ravel()
        y[o_qd:o_eh] = np.asarray(qdot0, dtype=float).reshape(nf, d).T.ravel()
        y[o_eh:o_eta] = np.asarray(eta_hat0, dtype=float).reshape(nf, w).T.ravel()
        y[o_eta : o_eta + w] = eta0
        for gr in groups:
            y[gr["th"]] = gr["th0"].ravel()

        def unpack(y):
            return (
                y[:o_qd].reshape(d, n),
                y[o_qd:o_eh].reshape(d, nf),
                y[o_eh:o_eta].reshape(w, nf),
                y[o_eta : o_eta + w],
            )

        def rhs(y, extras=False, received=None, active=None):
            Q, qd, eh, eta = unpack(y)
            vc = F @ eta
            vhat = F @ eh
            if received is None:
                X = np.empty((3, d, n))  # positions, velocities, velocity estimates of all agents
                X[0] = Q
                X[1, :, :nf], X[1, :, nf:] = qd, vc[:, None]
                X[2, :, :nf], X[2, :, nf:] = vhat, vc[:, None]
                X2 = X.reshape(3 * d, n)
                diff = np.repeat(X2[:, :nf], deg, axis=1)
                diff -= np.take(X2, e_dst, axis=1)
            else:
                # what each follower has measured (r, v) and received (e) per directed edge
                # replaces the neighbour's exact values; its own states stay exact
                r, v, e = received
                diff = np.empty((3 * d, e_dst.size))
                diff[:d], diff[d : 2 * d] = r, v
                diff[2 * d :] = np.repeat(vhat, deg, axis=1) - F @ e
            if active is not None:
                diff[:, ~active] = 0.0  # a link that is down is out of every sum
            D3 = diff.reshape(3, d, -1)
            D3[:2] -= e_g * np.einsum("ke,bke->be", e_g, D3[:2])[:, None, :]
            sums = segsum(diff).reshape(3, d, nf)
            zeta = vhat - sums[0]
            eh_dot = S @ eh - mu * (Lg @ sums[2])
            zeta_dot = F @ eh_dot - sums[1]
            s = qd - zeta
            out = np.empty_like(y)
            Qdot = out[:o_qd].reshape(d, n)
            Qdot[:, :nf], Qdot[:, nf:] = qd, vc[:, None]
            out[o_eh:o_eta] = eh_dot.ravel()
            out[o_eta : o_eta + w] = S @ eta
            qdd = out[o_qd:o_eh].reshape(d, nf)
            tau = np.empty((d, nf))
            for gr in groups:
                sel = gr["sel"]
                q_i, qd_i, s_i = Q[:, :nf][:, sel], qd[:, sel], s[:, sel]
                Y = gr["cls"]._reference_regressor(q_i, qd_i, zeta[:, sel], zeta_dot[:, sel])
                th = y[gr["th"]].reshape(gr["r"], -1)
                tau_i = np.einsum("drg,rg->dg", Y, th) - _apply(gr["ks"], gr["ks_diag"], s_i)
                ys = np.einsum("drg,dg->rg", Y, s_i)
                out[gr["th"]] = -_apply(gr["kt"], gr["kt_diag"], ys).ravel()
                mdiag, hterm = gr["cls"]._reference_dynamics(gr["theta"], q_i, qd_i)
                qdd[:, sel] = (tau_i - hterm) / mdiag
                tau[:, sel] = tau_i
            return (out, s, tau) if extras else out

        self.n, self.dim, self.n_followers = n, d, nf
        self.leaders, self.followers = lead, foll
        # simulate's target, V2 and sampling read the rest
        self._w, self._mu, self._S, self._F, self._Lg = w, mu, S, F, Lg
        self._perm, self._q0 = perm, q0
        self._e_src, self._e_dst, self._e_g, self._deg = e_src, e_dst, e_g, deg
        self._groups, self._segsum, self._proj_sum = groups, segsum, proj_sum
        self._unpack, self._rhs, self._y0 = unpack, rhs, y

    @property
    def y0(self):
        """The flat initial state (a fresh copy)."""
        return self._y0.copy()

    def rhs(self, t, y):
        """``dy/dt`` at state ``y``; ``t`` is unused (the closed loop is autonomous)."""
        return self._rhs(y)

    def positions(self, y):
        """Positions of all agents at state ``y``, (n, d) in user numbering."""
        out = np.empty((self.n, self.dim))
        out[self._perm] = self._unpack(y)[0].T
        return out

    def follower_positions(self, y):
        """Positions of the followers at state ``y``, (n_f, d), followers ascending."""
        return self._unpack(y)[0][:, : self.n_followers].T.copy()


def closed_loop(**arguments) -> ClosedLoopRef:
    """The closed loop of :func:`simulate`'s arguments less ``t_final``, ``dt`` and
    ``sample_every``, for integrating with another method (e.g. ``scipy.integrate.solve_ivp``
    on ``.rhs`` from ``.y0``)."""
    return ClosedLoopRef(**arguments)


def sample_steps(t_final, dt, sample_every):
    """The run's number of steps, ``ceil(t_final/dt - 1e-9)``, and the steps it records:
    every ``sample_every``-th and the last."""
    n_steps = int(np.ceil(t_final / float(dt) - 1e-9))
    se = max(1, int(sample_every))
    ks_list = list(range(0, n_steps + 1, se))
    if ks_list[-1] != n_steps:
        ks_list.append(n_steps)
    return n_steps, ks_list


class Outputs:
    """The arrays :func:`bearingrs.reference.simulate` returns, filled one recorded step at a
    time by :meth:`record` (state ``y`` and the ``s``, ``tau`` the followers use there)."""

    def __init__(self, loop: ClosedLoopRef, ks_list, dt):
        d, n, nf, h = loop.dim, loop.n, loop.n_followers, float(dt)
        lead = loop.leaders
        w, mu, S, F, Lg = loop._w, loop._mu, loop._S, loop._F, loop._Lg
        q0 = loop._q0
        e_src, e_dst, e_g, deg = loop._e_src, loop._e_dst, loop._e_g, loop._deg
        segsum, proj_sum = loop._segsum, loop._proj_sum

        # Target at t = 0: B_ff q*_f = -B_fl q_l.
        Xl = np.zeros((d, n))
        Xl[:, nf:] = q0[lead].T
        b = -proj_sum(Xl)  # (d, nf)
        if nf * d <= _DENSE_TARGET_MAX:
            ff = e_dst < nf
            P = _projectors(e_g.T)
            Bff = np.zeros((nf, nf, d, d))
            np.add.at(Bff, (e_src, e_src), P)
            np.add.at(Bff, (e_src[ff], e_dst[ff]), -P[ff])
            Bff = Bff.transpose(0, 2, 1, 3).reshape(nf * d, nf * d)
            self._qstar0 = np.linalg.solve(Bff, b.T.ravel()).reshape(nf, d).T
        else:

            def bff_matvec(x):
                X = np.zeros((d, n))
                X[:, :nf] = x.reshape(d, nf)
                return proj_sum(X).ravel()

            diag = segsum(1.0 - e_g * e_g).ravel()
            self._qstar0 = _cg(bff_matvec, b.ravel(), diag).reshape(d, nf)
        self._ql_ref = q0[lead[0]].copy()

        # P_f for V2.
        self._v2_mode = None
        if nf <= _MODAL_V2_MAX:
            Lff = np.zeros((nf, nf))
            ff = e_dst < nf
            np.add.at(Lff, (e_src[ff], e_dst[ff]), -1.0)
            Lff[np.diag_indices(nf)] += deg
            LgF = Lg @ F
            if w * nf <= _DENSE_V2_MAX:
                Sf = np.kron(np.eye(nf), S) - mu * np.kron(Lff, LgF)
                self._Pf, self._v2_mode = _lyap(Sf, np.eye(w * nf)), "dense"
            else:
                lam, T = np.linalg.eigh(Lff)
                Ak = S[None] - mu * lam[:, None, None] * LgF[None]
                eye = np.eye(w)
                Kk = np.einsum("kba,cd->kacbd", Ak, eye) + np.einsum("ab,kdc->kacbd", eye, Ak)
                rk = np.broadcast_to(-eye.ravel(), (nf, w * w))[..., None]
                Xk = np.linalg.solve(Kk.reshape(nf, w * w, w * w), rk).reshape(nf, w, w)
                self._T, self._Xk, self._v2_mode = T, Xk, "modal"

        K = len(ks_list)
        self.res = {
            "t": np.array(ks_list, dtype=float) * h,
            "q": np.empty((K, n, d)),
            "qdot": np.empty((K, n, d)),
            "eta": np.empty((K, w)),
            "eta_hat": np.empty((K, nf, w)),
            "s": np.empty((K, nf, d)),
            "tau": np.empty((K, nf, d)),
            "target": np.empty((K, n, d)),
            "position_error": np.empty((K, nf)),
            "min_distance": np.empty(K),
            "V1": np.empty(K),
            "V2": np.empty(K),
        }
        self._theta_hist = [None] * nf
        for gr in loop._groups:
            for i in gr["idx"]:
                self._theta_hist[i] = np.empty((K, gr["r"]))
        self._loop = loop

    def record(self, j, y, s, tau):
        """Record sample ``j``: state ``y``, with ``s`` and ``tau`` (both (d, n_f))."""
        loop, res, theta_hist = self._loop, self.res, self._theta_hist
        nf, perm, F = loop.n_followers, loop._perm, loop._F
        Q, qd, eh, eta = loop._unpack(y)
        qf, ql = Q[:, :nf], Q[:, nf:]
        res["q"][j][perm] = Q.T
        res["qdot"][j][loop.followers], res["qdot"][j][loop.leaders] = qd.T, F @ eta
        res["eta"][j], res["eta_hat"][j], res["s"][j], res["tau"][j] = eta, eh.T, s.T, tau.T
        qstar = self._qstar0 + (ql[:, 0] - self._ql_ref)[:, None]
        res["target"][j][loop.followers], res["target"][j][loop.leaders] = qstar.T, ql.T
        res["position_error"][j] = np.sqrt(((qf - qstar) ** 2).sum(axis=0))
        res["min_distance"][j] = _min_distance(np.ascontiguousarray(Q.T))
        v1 = 0.0
        for gr in loop._groups:
            sel = gr["sel"]
            th = y[gr["th"]].reshape(gr["r"], -1)
            M = gr["cls"]._reference_matrices(gr["theta"], qf[:, sel], qd[:, sel])[0]
            tt = th - gr["theta"]
            v1 += np.einsum("ag,abg,bg->", s[:, sel], M, s[:, sel])
            v1 += np.einsum("ag,gab,bg->", tt, gr["kt_inv"], tt)
            for col, i in enumerate(gr["idx"]):
                theta_hist[i][j] = th[:, col]
        res["V1"][j] = v1
        et = (eh - eta[:, None]).T  # (nf, w), row i = eta_hat_i - eta
        if self._v2_mode == "dense":
            res["V2"][j] = et.ravel() @ self._Pf @ et.ravel()
        elif self._v2_mode == "modal":
            E = self._T.T @ et
            res["V2"][j] = np.einsum("ka,kab,kb->", E, self._Xk, E)
        else:
            res["V2"][j] = np.nan

    def result(self):
        """The filled arrays, with ``theta_hat`` (one (K, r_i) array per follower)."""
        self.res["theta_hat"] = self._theta_hist
        return self.res
