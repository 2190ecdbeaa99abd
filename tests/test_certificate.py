"""Proposition 1: every term against an independent computation, and the certificate
validated on simulated trajectories of randomly drawn scenarios."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from scipy.spatial.distance import pdist

import bearingrs as br
from bearingrs import reference
from bearingrs.reference import initial_state


def independent_terms(sc: br.Scenario, gamma: float) -> dict:
    f = sc.formation
    n, d = f.n, f.dim
    fol, lead = f.followers, f.leaders
    B = reference.bearing_laplacian(n, d, f.edges, f.bearings)
    L = reference.laplacian(n, f.edges)
    idx_f = [a * d + k for a in fol for k in range(d)]
    idx_l = [a * d + k for a in lead for k in range(d)]
    Bff, Bfl = B[np.ix_(idx_f, idx_f)], B[np.ix_(idx_f, idx_l)]
    Lff = L[np.ix_(fol, fol)]
    lam_b = scipy.linalg.eigh(Bff, eigvals_only=True)[0]
    S, F = sc.leader.S, sc.leader.F
    w, nf = S.shape[0], len(fol)
    P = scipy.linalg.solve_continuous_are(S.T, F.T, np.eye(w), np.eye(d))
    Sf = np.kron(np.eye(nf), S) - sc.controller.observer_gain * np.kron(Lff, P @ F.T @ F)
    Pf = scipy.linalg.solve_continuous_lyapunov(Sf.T, -np.eye(w * nf))
    q0, qdot0, eta_hat0, theta_hat0 = initial_state(sc)
    eta_tilde = (eta_hat0 - sc.leader.eta0).ravel()
    V2 = eta_tilde @ Pf @ eta_tilde
    zeta = eta_hat0 @ F.T - (B @ q0.ravel()).reshape(n, d)[fol]
    s0 = qdot0 - zeta
    models = sc.model_list()
    _, k_theta = sc.gains_per_follower()
    V1 = 0.0
    m_lower = []
    grid = np.linspace(-np.pi, np.pi, 2001)
    for i, m in enumerate(models):
        M, _, _ = reference.model_matrices(m.kind, m.theta, q0[fol[i]], qdot0[i])
        tt = theta_hat0[i] - m.theta
        V1 += s0[i] @ M @ s0[i] + tt @ np.linalg.solve(k_theta[i], tt)
        # inf over configurations of lambda_min(M): M depends on q only through q_2 (planar)
        lows = []
        for q2 in grid:
            q = np.zeros(d)
            q[min(1, d - 1)] = q2
            Mq, _, _ = reference.model_matrices(m.kind, m.theta, q, np.zeros(d))
            lows.append(np.linalg.eigvalsh(Mq)[0])
        m_lower.append(min(lows))
    qstar_f = -np.linalg.solve(Bff, Bfl @ q0[lead].ravel())
    q_tilde0 = np.linalg.norm(q0[fol].ravel() - qstar_f)
    target = q0.copy()
    target[fol] = qstar_f.reshape(nf, d)
    lam_pf = np.linalg.eigvalsh(Pf)[0]
    D_s = np.sqrt(V1 / min(m_lower))
    D_v = np.linalg.norm(F, 2) * np.sqrt(V2 / lam_pf)
    D_bar = D_s + D_v
    return {
        "lambda_min_bff": lam_b,
        "lambda_min_lff": np.linalg.eigvalsh(Lff)[0],
        "lambda_min_pf": lam_pf,
        "V1_0": V1,
        "V2_0": V2,
        "min_inertia_lower_bound": min(m_lower),
        "F_norm": np.linalg.norm(F, 2),
        "D_s": D_s,
        "D_v": D_v,
        "D_bar": D_bar,
        "q_tilde0": q_tilde0,
        "target_min_distance": pdist(target).min(),
        "paper_rhs": np.sqrt(n) * (q_tilde0 + D_bar / lam_b) + gamma,
        "sharp_rhs": np.sqrt(2) * max(q_tilde0, D_bar / lam_b) + gamma,
    }


@pytest.mark.parametrize(
    "make", [br.scenarios.seed_example, br.scenarios.heterogeneous_planar, br.scenarios.lattice_3d]
)
def test_every_term_equals_an_independent_computation(make):
    sc = make()
    cert = sc.certificate(2.0)
    ref = independent_terms(sc, 2.0)
    for name, value in ref.items():
        got = getattr(cert, name)
        assert got == pytest.approx(value, rel=1e-8, abs=1e-10), name
    assert cert.envelope == pytest.approx(ref["q_tilde0"] + ref["D_bar"] / ref["lambda_min_bff"])


def test_seed_certificate_report(seed):
    cert = seed.certificate(2.0)
    text = str(cert)
    for word in ("lambda_min(B_ff)", "D_bar", "paper", "sharper", "Property"):
        assert word in text
    # the printed model breaks Property 2.3, so the certificate is no guarantee here
    assert not cert.valid
    assert not cert.paper_holds
    # and with the printed bearings the target puts agents 0 and 4 on one point
    assert cert.target_min_distance < 1e-9


def random_scenario(rng: np.random.Generator):
    d = int(rng.choice([2, 3]))
    n = int(rng.integers(4, 8))
    while True:
        nominal = rng.uniform(-1, 1, (n, d))
        if pdist(nominal).min() < 0.3:
            continue
        dist = np.linalg.norm(nominal[:, None] - nominal[None], axis=-1)
        edges = set()
        for i in range(n):
            for j in np.argsort(dist[i])[1:4]:
                edges.add((min(i, int(j)), max(i, int(j))))
        leaders = sorted(rng.choice(n, size=d, replace=False).tolist())
        f = br.Formation.from_positions(nominal, sorted(edges), leaders)
        if f.lambda_min_bearing_ff() > 0.05:
            break
    scale = rng.uniform(5, 30)
    nf = len(f.followers)
    w = float(rng.uniform(0.2, 1.0))
    S = np.zeros((3, 3))
    S[1, 2], S[2, 1] = w, -w
    F = rng.uniform(-0.5, 0.5, (d, 3))
    leader = br.LeaderSystem(S, F, rng.uniform(-1, 1, 3))
    if d == 2 and rng.uniform() < 0.5:
        models = [
            br.models.ConsistentPlanar(
                [
                    rng.uniform(1, 3),
                    rng.uniform(-0.5, 0.5),
                    rng.uniform(0, 1),
                    rng.uniform(0.2, 1),
                    rng.uniform(0, 1),
                ]
            )
            for _ in range(nf)
        ]
    else:
        models = [br.models.PointMass(d, rng.uniform(0.3, 2), rng.uniform(0, 1)) for _ in range(nf)]
    mu = rng.uniform(1.1, 3) / (2 * f.lambda_min_laplacian_ff())
    ctrl = br.Controller(mu, rng.uniform(1, 5), rng.uniform(0.2, 2))
    spread = scale * 10 ** rng.uniform(-3, -0.5)
    leader_pos = scale * nominal[f.leaders]
    target = f.target(leader_pos)
    ini = br.Initial(
        leader_pos,
        target[f.followers] + rng.uniform(-spread, spread, (nf, d)),
        s=rng.uniform(-1, 1, (nf, d)) * spread / scale,
        eta_tilde=rng.uniform(-1, 1, (nf, 3)) * spread / scale,
        theta_tilde=[rng.uniform(-0.1, 0.1, m.n_params) for m in models],
    )
    gamma = float(rng.uniform(0.05, 0.6)) * pdist(target).min()
    return br.Scenario(f, leader, models, ctrl, ini), gamma


def test_certificate_holds_along_trajectories_of_random_scenarios():
    rng = np.random.default_rng(2025)
    counts = {"paper": 0, "sharp": 0, "runs": 0}
    for _ in range(60):
        sc, gamma = random_scenario(rng)
        cert = sc.certificate(gamma)
        assert cert.valid, cert
        res = sc.simulate(15.0, 2e-3, 25, progress=False)
        counts["runs"] += 1
        q_tilde = np.sqrt(np.sum(res.position_error**2, axis=1))
        env_t = cert.envelope_at(res.t)
        assert np.all(q_tilde <= env_t * (1 + 1e-9) + 1e-12)
        assert np.all(env_t <= cert.envelope * (1 + 1e-12))
        for v in (res.V1, res.V2):
            assert np.max(np.diff(v)) <= 1e-8 * v.max()
        if cert.sharp_holds:
            counts["sharp"] += 1
            assert res.min_distance.min() >= gamma
        if cert.paper_holds:
            counts["paper"] += 1
            assert cert.sharp_holds
    # the draws must exercise both verdicts, or the test proves nothing
    assert counts["paper"] >= 3 and counts["sharp"] > counts["paper"], counts
    assert counts["sharp"] < counts["runs"], counts


def test_check_report_of_the_seed(seed):
    report = seed.check(samples=300)
    text = str(report)
    names = {i.name for i in report.items}
    assert {
        "Assumption 1",
        "Assumption 2",
        "Assumption 3",
        "Assumption 4",
        "Assumption 5",
        "Lemma 2",
        "Lemma 3, Theorem 1",
        "Property 2.1",
        "Property 2.2",
        "Property 2.3",
        "Realisability",
        "Riccati",
    } <= names
    by = {(i.name, i.condition): i for i in report.items}
    (a1,) = report["Assumption 1"]
    bff = seed.formation.bearing_laplacian(part="ff")
    # the proven bound: below the true value, and close to it
    true = np.linalg.eigvalsh(bff)[0]
    assert a1.passed and true * (1 - 1e-8) <= a1.value <= true
    # Assumption 2 before a run: the seed's printed bearings put agents 0 and 4 together
    (a2,) = report["Assumption 2"]
    assert not a2.passed and "agents 0 and 4" in a2.detail
    (gain,) = report["Lemma 3, Theorem 1"]
    # L_ff of the seed graph has lambda_min = (7 - sqrt(17)) / 2
    least = 1 / (7 - np.sqrt(17))
    assert gain.passed and f"least admissible observer_gain {least:.6f}" in gain.detail
    (p23,) = report["Property 2.3"]
    assert not p23.passed and p23.value > 0.01
    assert not report.passed and "FAIL" in text and "Assumption 1" in text
    assert report.to_dict()["passed"] is False
    assert len(by) == len(report.items)


def test_check_of_a_consistent_scenario_passes():
    report = br.scenarios.lattice_3d().check(samples=200)
    assert report.passed, str(report)


def test_check_reports_violated_assumptions():
    # S with a Jordan block on the imaginary axis (eta grows like t) and an unstable mode.
    f = br.scenarios.lattice_3d()
    sc = f
    jordan = br.LeaderSystem(
        [[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0.2, 0], [0, 0, 0, -1]], np.eye(3, 4), np.ones(4)
    )
    bad = br.Scenario(sc.formation, jordan, sc.models, br.Controller(0.01, 1.0, 1.0), sc.initial)
    report = bad.check(samples=50)
    fails = {(i.name, i.condition.split(":")[0]) for i in report.failures}
    assert any(n == "Assumption 4" for n, _ in fails)
    assert ("Lemma 3, Theorem 1", "observer gain: 2 lambda_min(L_ff) observer_gain > 1") in {
        (i.name, i.condition) for i in report.failures
    }
    defect = next(i for i in report["Assumption 4"] if "Jordan" in i.condition)
    assert not defect.passed and defect.value == 1
