//! Proposition 1: the collision certificate computed from the initial state, every term
//! exposed, in the paper's form and in a sharper form that is still valid.

use crate::analysis::energy::{V1, V2, V2_FOLLOWER_LIMIT};
use crate::analysis::observer_bounds::observer_bounds;
use crate::distance::min_pairwise_distance;
use crate::engine::closed_loop::ClosedLoop;
use crate::error::{CoreError, Result};
use crate::paper::models::properties::check_properties;
use crate::paper::models::ElModel;
use crate::paper::scenario::Scenario;
use crate::paper::target::{
    assemble, bearing_ff_lower_bound, lambda_min_and_target, lambda_min_laplacian_ff,
    laplacian_ff_lower_bound, laplacian_ff_upper_bound, SolverOptions, DENSE_LIMIT,
};
use bearing_linalg::eigen::LowerBound;

/// Tolerance under which a property violation found at random states counts as rounding.
pub const PROPERTY_TOLERANCE: f64 = 1e-9;

/// One premise of Proposition 1 and whether it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Premise {
    /// What is assumed.
    pub name: String,
    /// Whether it holds for this scenario.
    pub holds: bool,
    /// The number behind the verdict.
    pub detail: String,
}

/// Every term of Proposition 1 for one scenario and safety distance `gamma`.
#[derive(Debug, Clone, PartialEq)]
pub struct Certificate {
    /// The safety distance `gamma`.
    pub safety_distance: f64,
    /// Number of agents `n`.
    pub n: usize,
    /// The `lambda_min(B_ff)` every formula uses: the proven lower bound
    /// (`lambda_min_bff_bound`), never the estimate.
    pub lambda_min_bff: f64,
    /// The eigen-solver's `lambda_min(B_ff)` (dense, Lanczos or LOBPCG): a Rayleigh
    /// quotient, so at or above the true value up to rounding.
    pub lambda_min_bff_estimate: f64,
    /// A proven lower bound on `lambda_min(B_ff)`: the Cholesky factorisation of
    /// `B_ff - sigma I` completed, less its rounding allowance (0 where no factorisation is
    /// affordable; see docs/certificate.md, "Proven spectral bounds").
    pub lambda_min_bff_bound: f64,
    /// The `lambda_min(L_ff)` every formula uses: the proven lower bound.
    pub lambda_min_lff: f64,
    /// The eigen-solver's `lambda_min(L_ff)`.
    pub lambda_min_lff_estimate: f64,
    /// A proven lower bound on `lambda_min(L_ff)`, as for `B_ff`.
    pub lambda_min_lff_bound: f64,
    /// `lambda_min(P_f)` with `S_f^T P_f + P_f S_f = -I` (NaN when `S_f` is not Hurwitz).
    pub lambda_min_pf: f64,
    /// `V1(0) = s^T M s + theta_tilde^T Lambda_theta^{-1} theta_tilde` at `t = 0`.
    pub v1_0: f64,
    /// `V2(0) = eta_tilde^T P_f eta_tilde` at `t = 0`.
    pub v2_0: f64,
    /// `m_i = inf_q lambda_min(M_i(q))` of every follower.
    pub inertia_lower_bounds: Vec<f64>,
    /// `min_i m_i`.
    pub min_inertia_lower_bound: f64,
    /// Spectral norm `|F|`.
    pub f_norm: f64,
    /// `D_s = sqrt(V1(0) / min_i m_i)`, a bound on `|s_f(t)|`.
    pub d_s: f64,
    /// `D_v = |F| sqrt(V2(0) / lambda_min(P_f))`, a bound on `|v_tilde_f(t)|`.
    pub d_v: f64,
    /// `D_bar = D_s + D_v`.
    pub d_bar: f64,
    /// `|q_tilde_f(0)|`.
    pub q_tilde0: f64,
    /// Least inter-agent distance of the target (constant in time: it translates rigidly).
    pub target_min_distance: f64,
    /// The paper's right-hand side `sqrt(n) (|q_tilde_f(0)| + D_bar / lambda_min(B_ff)) + gamma`.
    pub paper_rhs: f64,
    /// The sharper right-hand side `c max(|q_tilde_f(0)|, D_bar / lambda_min(B_ff)) + gamma`
    /// with `c = sqrt(2)` (1 for a single follower); see docs/certificate.md.
    pub sharp_rhs: f64,
    /// Premises of the proposition: Assumptions 1, 3, 4 and 5 (Assumption 2 is what it
    /// proves), the gain condition of Lemma 3 and Theorem 1, S_f Hurwitz, Properties 2.1 to
    /// 2.3.
    pub premises: Vec<Premise>,
    /// Whether the observer terms are bounds rather than exact values: `lambda_min_pf` a
    /// lower bound, `v2_0` an upper bound, hence `d_v`, `d_bar` and both right-hand sides
    /// upper bounds (formations above the dense limit; see docs/certificate.md, "Large
    /// formations").
    pub observer_terms_bounded: bool,
}

impl Certificate {
    /// Whether every premise holds, so that the bounds are theorems for this scenario.
    pub fn valid(&self) -> bool {
        self.premises.iter().all(|p| p.holds)
    }
    /// The paper's condition: `target_min_distance >= paper_rhs` (and the premises).
    pub fn paper_holds(&self) -> bool {
        self.valid() && self.target_min_distance >= self.paper_rhs
    }
    /// The sharper condition: `target_min_distance >= sharp_rhs` (and the premises).
    pub fn sharp_holds(&self) -> bool {
        self.valid() && self.target_min_distance >= self.sharp_rhs
    }
    /// `target_min_distance - paper_rhs`.
    pub fn paper_margin(&self) -> f64 {
        self.target_min_distance - self.paper_rhs
    }
    /// `target_min_distance - sharp_rhs`.
    pub fn sharp_margin(&self) -> f64 {
        self.target_min_distance - self.sharp_rhs
    }
    /// The paper's constant envelope `|q_tilde_f(t)| <= |q_tilde_f(0)| + D_bar / lambda`.
    pub fn envelope(&self) -> f64 {
        self.q_tilde0 + self.d_bar / self.lambda_min_bff
    }
    /// The time-dependent envelope the paper's proof gives before it is relaxed:
    /// `e^{-lambda t} |q_tilde_f(0)| + (1 - e^{-lambda t}) D_bar / lambda`.
    pub fn envelope_at(&self, t: f64) -> f64 {
        envelope_at(self.lambda_min_bff, self.q_tilde0, self.d_bar, t)
    }

    /// The same certificate for the safety distance `gamma`: the safety distance enters
    /// only the two right-hand sides, so a certificate computed once (a scenario keeps one,
    /// at `gamma = 0`) serves every `gamma`. From `gamma = 0` the result is to the bit the
    /// certificate computed for `gamma` (`x + 0` is `x`); from another it is within a
    /// rounding of it.
    pub fn at(&self, safety_distance: f64) -> Result<Certificate> {
        check_safety_distance(safety_distance)?;
        let shift = safety_distance - self.safety_distance;
        let mut c = self.clone();
        if self.safety_distance == 0.0 {
            c.paper_rhs = self.paper_rhs + safety_distance;
            c.sharp_rhs = self.sharp_rhs + safety_distance;
        } else {
            c.paper_rhs = self.paper_rhs + shift;
            c.sharp_rhs = self.sharp_rhs + shift;
        }
        c.safety_distance = safety_distance;
        Ok(c)
    }
}

/// Refuses a safety distance that is not a finite number >= 0, naming the field.
pub fn check_safety_distance(safety_distance: f64) -> Result<()> {
    if !(safety_distance.is_finite() && safety_distance >= 0.0) {
        return Err(CoreError::invalid(
            "safety_distance",
            format!("{safety_distance}; expected a finite number >= 0"),
        ));
    }
    Ok(())
}

/// `e^{-lambda t} q_tilde0 + (1 - e^{-lambda t}) d_bar / lambda`: the bound on `|q_tilde_f(t)|`
/// of the proof of Proposition 1 before it is relaxed to a constant (the one definition,
/// which the Python certificate reads for its figures too).
pub fn envelope_at(lambda: f64, q_tilde0: f64, d_bar: f64, t: f64) -> f64 {
    let e = (-lambda * t).exp();
    e * q_tilde0 + (1.0 - e) * d_bar / lambda
}

/// How a proven bound on `lambda_min(matrix)` came about, for a premise's detail.
fn bound_detail(matrix: &str, b: &LowerBound) -> String {
    if b.proven() {
        format!(
            "lambda_min({matrix}) >= {:.6e} proven (Cholesky of {matrix} - sigma I, sigma = \
             {:.6e}, less rounding {:.1e}); estimate {:.6e}",
            b.bound, b.shift, b.rounding, b.estimate
        )
    } else if b.attempts > 0 {
        format!(
            "lambda_min({matrix}) >= 0 only: no Cholesky of {matrix} - sigma I completed for \
             sigma down to half the estimate {:.6e}",
            b.estimate
        )
    } else {
        format!(
            "lambda_min({matrix}) >= 0 only: estimate {:.6e} not proven (the Cholesky proof \
             needs the sparse factor, beyond the factor budget at this size)",
            b.estimate
        )
    }
}

/// The largest singular value, within the bounded SVD of [`bearing_linalg::spectral`].
fn spectral_norm(routine: &str, m: &nalgebra::DMatrix<f64>) -> Result<f64> {
    Ok(bearing_linalg::spectral::singular_values(routine, m.clone(), None)?.max())
}

/// Computes Proposition 1 for `scenario` with safety distance `gamma`.
pub fn certificate(sc: &Scenario, safety_distance: f64) -> Result<Certificate> {
    certificate_with(sc, safety_distance, DENSE_LIMIT, V2_FOLLOWER_LIMIT)
}

/// [`certificate`] with the dense paths used up to `dense_limit` rows (`lambda_min(B_ff)`
/// and the target while `n_f d <= dense_limit`, `lambda_min(L_ff)` while
/// `n_f <= dense_limit`) and the exact observer terms (eigenbasis of `L_ff`) while
/// `n_f <= observer_limit`; above, the large-formation paths, which hold no matrix of size
/// `n_f x n_f` or larger.
pub fn certificate_with(
    sc: &Scenario,
    safety_distance: f64,
    dense_limit: usize,
    observer_limit: usize,
) -> Result<Certificate> {
    check_safety_distance(safety_distance)?;
    let fm = &sc.formation;
    let (n, d, nf, w) = (fm.n(), fm.dim(), fm.n_followers(), sc.leader.w());
    let opts = SolverOptions::with_dense_limit(dense_limit);
    let (lambda_b_estimate, target_f, _) =
        lambda_min_and_target(fm, &sc.initial.leader_positions, &opts)?;
    let bound_b = bearing_ff_lower_bound(fm, lambda_b_estimate, &opts)?;
    let bound_l = laplacian_ff_lower_bound(fm, lambda_min_laplacian_ff(fm, &opts)?.0, &opts)?;
    // every formula and verdict below uses the proven bounds, never the estimates
    let (lambda_b, lambda_l) = (bound_b.bound, bound_l.bound);
    let mut premises = Vec::new();
    let scale_b = crate::paper::target::singular_threshold(fm);
    premises.push(Premise {
        name: "Assumption 1 (localizability): B_ff nonsingular".into(),
        holds: lambda_b > scale_b,
        detail: bound_detail("B_ff", &bound_b),
    });
    let ric = sc.leader.riccati()?;
    premises.push(Premise {
        name: "Assumption 3 (detectability): (S, F) detectable".into(),
        holds: true,
        detail: format!("Riccati residual {:.2e}", ric.residual),
    });
    let abscissa = bearing_linalg::lyapunov::spectral_abscissa(sc.leader.s());
    let s_norm = spectral_norm("certificate (|S|)", sc.leader.s())?.max(1.0);
    let (defect, _) = crate::analysis::check::imaginary_axis_defect(sc.leader.s());
    premises.push(Premise {
        name: "Assumption 4 (leader boundedness): no eigenvalue of S with positive real part, \
               those on the imaginary axis semisimple"
            .into(),
        holds: abscissa <= 1e-9 * s_norm && defect == 0,
        detail: format!("max Re eig(S) = {abscissa:.3e}; Jordan defect on the axis {defect}"),
    });
    premises.push(Premise {
        name: "Assumption 5 (boundedness for the regressor)".into(),
        holds: true,
        detail: "structural, not computed: holds for the built-in models (C_i and Y_i \
                 polynomial in (qdot, zeta, zeta_dot) with coefficients bounded in q)"
            .into(),
    });
    let mu = sc.controller.observer_gain();
    let observer: (f64, f64);
    premises.push(Premise {
        name: "Lemma 3 and Theorem 1: observer gain 2 lambda_min(L_ff) mu > 1".into(),
        holds: 2.0 * lambda_l * mu > 1.0,
        detail: format!(
            "2 lambda_min(L_ff) mu >= {:.6}; {}",
            2.0 * lambda_l * mu,
            bound_detail("L_ff", &bound_l)
        ),
    });
    for (k, (m, members)) in crate::analysis::check::model_groups(sc)
        .into_iter()
        .enumerate()
    {
        let rep = check_properties(&m, 200, 10.0, 10.0, 0x5eed + k as u64);
        premises.push(Premise {
            name: format!(
                "Properties 2.1 to 2.3 of followers {} ({})",
                crate::analysis::check::agent_list(&members),
                m.kind()
            ),
            holds: rep.max_regressor_residual <= PROPERTY_TOLERANCE
                && rep.max_skew_violation <= PROPERTY_TOLERANCE
                && rep.min_inertia_eigenvalue > 0.0,
            detail: format!(
                "least eigenvalue of M found {:.3e}, max Property 2.2 residual {:.2e}, max \
                 |N + N^T| {:.2e} (relative)",
                rep.min_inertia_eigenvalue, rep.max_regressor_residual, rep.max_skew_violation
            ),
        });
    }
    // Observer Lyapunov function V2 and lambda_min(P_f): exact in the eigenbasis of L_ff,
    // or bounded through I (x) P^{-1} when that basis is too large.
    let eta0 = sc.leader.eta0();
    let eta_hat0 = sc.eta_hat0();
    let eta_tilde: Vec<f64> = (0..nf * w).map(|k| eta_hat0[k] - eta0[k % w]).collect();
    let bounded = nf > observer_limit.min(V2_FOLLOWER_LIMIT);
    if !bounded {
        let (v2_0, lambda_pf) = match V2::new(sc, &ric.p)? {
            Some(v) => (v.evaluate(&eta_tilde), v.lambda_min_pf()?),
            None => (f64::NAN, f64::NAN),
        };
        observer = (v2_0, lambda_pf);
        premises.push(Premise {
            name: "Lemma 3: S_f Hurwitz (V2 non-increasing)".into(),
            holds: lambda_pf.is_finite() && lambda_pf > 0.0,
            detail: format!("lambda_min(P_f) = {lambda_pf:.6e}"),
        });
    } else {
        let l_hi = laplacian_ff_upper_bound(fm);
        let b = observer_bounds(
            &ric.p,
            sc.leader.s(),
            sc.leader.f(),
            mu,
            lambda_l,
            l_hi,
            &eta_tilde,
        )?;
        let (v2_0, lambda_pf, detail) = match b {
            Some(b) => (
                b.v2_upper,
                b.lambda_min_pf_lower,
                format!(
                    "large formation: Q = P^-1 gives A_k^T Q + Q A_k <= -{:.6e} I for every \
                     eigenvalue of L_ff in [{lambda_l:.6e}, {l_hi}]; lambda_min(P_f) >= {:.6e}",
                    b.c_lo, b.lambda_min_pf_lower
                ),
            ),
            None => (
                f64::NAN,
                f64::NAN,
                "large formation: Q^2 + (2 mu lambda_min(L_ff) - 1) F^T F is not positive \
                 definite, so S_f Hurwitz is not established without the eigenbasis of L_ff"
                    .to_string(),
            ),
        };
        observer = (v2_0, lambda_pf);
        premises.push(Premise {
            name: "Lemma 3: S_f Hurwitz (V2 non-increasing)".into(),
            holds: lambda_pf.is_finite() && lambda_pf > 0.0,
            detail,
        });
    }
    let (v2_0, lambda_pf) = observer;
    // V1(0) from s(0), q_f(0) and theta_hat(0).
    let w_p = ric.p.nrows();
    let p_flat: Vec<f64> = (0..w_p * w_p).map(|k| ric.p[(k / w_p, k % w_p)]).collect();
    let mut sys = ClosedLoop::new(sc, &p_flat);
    let y0 = sys.initial_state(sc)?;
    let s0 = sys.diagnostics(&y0).s.clone();
    let th0 = sc.theta_hat0().concat();
    let v1_0 = V1::new(sc).evaluate(&sc.models, &sc.initial.follower_positions, &s0, &th0);
    let bounds: Vec<f64> = sc.models.iter().map(|m| m.inertia_lower_bound()).collect();
    let m_min = bounds.iter().cloned().fold(f64::INFINITY, f64::min);
    let f_norm = spectral_norm("certificate (|F|)", sc.leader.f())?;
    let d_s = (v1_0 / m_min).sqrt();
    let d_v = f_norm * (v2_0 / lambda_pf).sqrt();
    let d_bar = d_s + d_v;
    let target_f = target_f?;
    let q_tilde0 = sc
        .initial
        .follower_positions
        .iter()
        .zip(&target_f)
        .map(|(a, b)| (a - b) * (a - b))
        .sum::<f64>()
        .sqrt();
    let target_all = assemble(fm, &sc.initial.leader_positions, &target_f);
    let target_min_distance = min_pairwise_distance(&target_all, d, &mut Vec::new());
    let ratio = if lambda_b > 0.0 {
        d_bar / lambda_b
    } else {
        f64::INFINITY
    };
    let paper_rhs = (n as f64).sqrt() * (q_tilde0 + ratio) + safety_distance;
    let c = if nf >= 2 { 2f64.sqrt() } else { 1.0 };
    let sharp_rhs = c * q_tilde0.max(ratio) + safety_distance;
    Ok(Certificate {
        safety_distance,
        n,
        lambda_min_bff: lambda_b,
        lambda_min_bff_estimate: bound_b.estimate,
        lambda_min_bff_bound: bound_b.bound,
        lambda_min_lff: lambda_l,
        lambda_min_lff_estimate: bound_l.estimate,
        lambda_min_lff_bound: bound_l.bound,
        lambda_min_pf: lambda_pf,
        v1_0,
        v2_0,
        inertia_lower_bounds: bounds,
        min_inertia_lower_bound: m_min,
        f_norm,
        d_s,
        d_v,
        d_bar,
        q_tilde0,
        target_min_distance,
        paper_rhs,
        sharp_rhs,
        premises,
        observer_terms_bounded: bounded,
    })
}

#[cfg(test)]
#[path = "certificate/tests.rs"]
mod tests;
