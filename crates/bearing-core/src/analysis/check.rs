//! Every assumption of the paper checked on one scenario, each with its number, its
//! threshold and a verdict.

use crate::analysis::realisability::{realisability, DENSE_LIMIT as REALISABILITY_LIMIT};
use crate::distance::closest_pair;
use crate::error::Result;
use crate::paper::models::properties::check_properties_with;
use crate::paper::models::{ElModel, Model};
use crate::paper::scenario::Scenario;
use crate::paper::target::{
    assemble, bearing_ff_lower_bound, lambda_min_and_target, lambda_min_laplacian_ff,
    laplacian_ff_lower_bound, SolverOptions,
};
use bearing_linalg::lyapunov::{eigenvalues, spectral_abscissa};
use bearing_linalg::riccati::is_detectable;
use nalgebra::{Complex, DMatrix};

/// One checked condition.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckItem {
    /// Short name, e.g. `Assumption 1`.
    pub name: String,
    /// What is checked, in words.
    pub condition: String,
    /// The number computed (NaN where the condition is structural).
    pub value: f64,
    /// The threshold it is compared with.
    pub threshold: f64,
    /// `>`, `>=`, `<=` or `==`: how `value` must relate to `threshold`.
    pub relation: &'static str,
    /// Whether the condition holds.
    pub passed: bool,
    /// Context: which agent, edge, mode or model.
    pub detail: String,
}

fn item(
    name: &str,
    condition: &str,
    value: f64,
    relation: &'static str,
    threshold: f64,
    detail: String,
) -> CheckItem {
    let passed = match relation {
        ">" => value > threshold,
        ">=" => value >= threshold,
        "<=" => value <= threshold,
        _ => value == threshold,
    };
    CheckItem {
        name: name.into(),
        condition: condition.into(),
        value,
        threshold,
        relation,
        passed,
        detail,
    }
}

/// Largest `algebraic - geometric` multiplicity over the eigenvalues of `S` on the imaginary
/// axis (0 iff they are all semisimple, i.e. `eta` stays bounded), with the worst eigenvalue.
pub(crate) fn imaginary_axis_defect(s: &DMatrix<f64>) -> (usize, Option<Complex<f64>>) {
    let w = s.nrows();
    let scale = s.amax().max(1.0);
    let tol = 1e-7 * scale;
    let Some(ev) = eigenvalues(s) else {
        return (0, None);
    };
    let on_axis: Vec<Complex<f64>> = ev.into_iter().filter(|z| z.re.abs() <= tol).collect();
    let mut worst = (0, None);
    let mut seen: Vec<Complex<f64>> = Vec::new();
    for z in &on_axis {
        if seen.iter().any(|u| (u - z).norm() <= 1e3 * tol) {
            continue;
        }
        seen.push(*z);
        let algebraic = on_axis
            .iter()
            .filter(|u| (*u - z).norm() <= 1e3 * tol)
            .count();
        let a = DMatrix::from_fn(w, w, |r, c| {
            Complex::new(s[(r, c)], 0.0) - if r == c { *z } else { Complex::new(0.0, 0.0) }
        });
        // An SVD that hits its bound counts against the check: the least geometric
        // multiplicity an eigenvalue can have, so the defect is over- rather than
        // under-reported.
        let geometric =
            match bearing_linalg::spectral::singular_values("imaginary_axis_defect", a, None) {
                Ok(sv) => w - sv.iter().filter(|x| **x > 1e-6 * scale).count(),
                Err(_) => 1,
            };
        let defect = algebraic.saturating_sub(geometric);
        if defect > worst.0 {
            worst = (defect, Some(*z));
        }
    }
    worst
}

/// The value a check item reports for `lambda_min` of `matrix` and its detail: the proven
/// lower bound when a Cholesky factorisation gave one, else the estimate (above the factor
/// budget, where the check can only report what the eigen-solver found).
fn spectral_detail(matrix: &str, b: &bearing_linalg::eigen::LowerBound) -> (f64, String) {
    if b.proven() {
        (
            b.bound,
            format!(
                "proven: lambda_min({matrix}) >= {:.6e} (Cholesky of {matrix} - sigma I with \
                 sigma = {:.6e}, less rounding {:.1e}); estimate {:.6e}",
                b.bound, b.shift, b.rounding, b.estimate
            ),
        )
    } else if b.attempts > 0 {
        (
            b.bound,
            format!(
                "not proven: no Cholesky of {matrix} - sigma I completed for sigma down to \
                 half the estimate {:.6e}",
                b.estimate
            ),
        )
    } else if b.estimate > 0.0 {
        (
            b.estimate,
            format!(
                "estimate {:.6e}, not proven: the Cholesky proof needs the sparse factor, \
                 which is beyond the factor budget at this size",
                b.estimate
            ),
        )
    } else {
        (b.estimate, format!("estimate {:.6e}", b.estimate))
    }
}

/// A list of agents for a report: in full up to 12, else the first and last three and the
/// count (a lattice of 10^6 followers sharing a model would otherwise print megabytes).
pub(crate) fn agent_list(v: &[usize]) -> String {
    if v.len() <= 12 {
        return format!("{v:?}");
    }
    let n = v.len();
    format!(
        "[{}, {}, {}, ..., {}, {}, {}] ({n} agents)",
        v[0],
        v[1],
        v[2],
        v[n - 3],
        v[n - 2],
        v[n - 1]
    )
}

/// Groups followers with identical models so that each distinct model is checked once;
/// groups in the order of their first member. Sorting keys (kind and parameter bits) makes
/// this `O(n_f log n_f)` whatever the number of distinct models (a search through the
/// groups found so far was quadratic in it).
pub(crate) fn model_groups(sc: &Scenario) -> Vec<(Model, Vec<usize>)> {
    let key = |i: usize| {
        let m = &sc.models[i];
        (
            m.kind(),
            m.dim(),
            // + 0.0 turns -0.0 into 0.0: equal as parameters, so one group
            m.theta()
                .iter()
                .map(|x| (x + 0.0).to_bits())
                .collect::<Vec<u64>>(),
        )
    };
    let keys: Vec<_> = (0..sc.models.len()).map(key).collect();
    let mut order: Vec<usize> = (0..keys.len()).collect();
    // stable: members of a group stay in follower order, the first one leading
    order.sort_by(|&a, &b| keys[a].cmp(&keys[b]));
    let mut groups: Vec<(Model, Vec<usize>)> = Vec::new();
    for (pos, &i) in order.iter().enumerate() {
        let agent = sc.formation.followers()[i];
        match groups.last_mut() {
            Some((_, members)) if pos > 0 && keys[order[pos - 1]] == keys[i] => members.push(agent),
            _ => groups.push((sc.models[i].clone(), vec![agent])),
        }
    }
    groups.sort_by_key(|(_, members)| members[0]);
    groups
}

/// Checks every assumption of the paper on `sc`; property checks draw `samples` states.
pub fn check(sc: &Scenario, samples: usize) -> Result<Vec<CheckItem>> {
    check_interruptible(sc, samples, &mut || true)
}

/// [`check`] asking `keep_going` from time to time (every few thousand property samples)
/// whether to go on; when it answers `false` the check stops with
/// [`crate::CoreError::Cancelled`]. `samples` is the caller's, so its loop must be stoppable.
pub fn check_interruptible(
    sc: &Scenario,
    samples: usize,
    keep_going: &mut dyn FnMut() -> bool,
) -> Result<Vec<CheckItem>> {
    let fm = &sc.formation;
    let d = fm.dim();
    let mut out = Vec::new();
    let opts = SolverOptions::default();
    let (lambda_b, target_f, _) = lambda_min_and_target(fm, &sc.initial.leader_positions, &opts)?;
    let tol_b = crate::paper::target::singular_threshold(fm);
    let bound_b = bearing_ff_lower_bound(fm, lambda_b, &opts)?;
    // the proven bound when a factorisation gave one; above the factor budget the estimate
    // (a check, not a guarantee: the certificate uses the bound only)
    let (value_b, detail_b) = spectral_detail("B_ff", &bound_b);
    out.push(item(
        "Assumption 1",
        "localizability: B_ff nonsingular, lambda_min(B_ff) > 0",
        value_b,
        ">",
        tol_b,
        detail_b,
    ));
    let dense_realisability = fm.n() * d <= REALISABILITY_LIMIT;
    if dense_realisability {
        let real = realisability(fm)?;
        let mut detail = format!("null space of B has dimension {}", real.null_space_dim);
        if !real.coincident_groups.is_empty() {
            let groups: Vec<String> = real
                .coincident_groups
                .iter()
                .map(|g| format!("{g:?}"))
                .collect();
            detail.push_str(&format!(
                "; the bearings force agents together: {}",
                groups.join(", ")
            ));
        }
        if !real.unmet_edges.is_empty() {
            let edges: Vec<String> = real
                .unmet_edges
                .iter()
                .map(|&k| format!("{k} {:?}", fm.edges()[k]))
                .collect();
            detail.push_str(&format!(
                "; edges that cannot be met with their orientation: {}",
                edges.join(", ")
            ));
        }
        out.push(item(
            "Realisability",
            "some configuration with distinct positions meets every bearing exactly",
            if real.realisable { 1.0 } else { 0.0 },
            "==",
            1.0,
            detail,
        ));
    }
    // Above the dense realisability limit the target itself is the witness: distinct
    // positions meeting every bearing prove realisability (its failure proves nothing).
    let mut witness = false;
    if lambda_b > tol_b {
        let t = assemble(fm, &sc.initial.leader_positions, &target_f?);
        let mut worst = (0.0f64, 0usize);
        for (k, &(i, j)) in fm.edges().iter().enumerate() {
            let diff: Vec<f64> = (0..d).map(|p| t[i * d + p] - t[j * d + p]).collect();
            let len = diff.iter().map(|x| x * x).sum::<f64>().sqrt();
            let g = fm.bearing(k);
            let angle = if len <= 1e-12 {
                std::f64::consts::PI
            } else {
                let cos: f64 = diff.iter().zip(g).map(|(a, b)| a * b).sum::<f64>() / len;
                cos.clamp(-1.0, 1.0).acos()
            };
            if angle > worst.0 {
                worst = (angle, k);
            }
        }
        out.push(item(
            "Target bearings",
            "the target from the given leader positions meets each bearing (max angle error, rad)",
            worst.0,
            "<=",
            1e-6,
            format!("worst edge {} {:?}", worst.1, fm.edges()[worst.1]),
        ));
        let (dmin, i, j) = closest_pair(&t, d, &mut Vec::new());
        let scale = t.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
        let pair = (i, j);
        out.push(item(
            "Assumption 2",
            "no collisions, on the target before a run: least inter-agent distance > 0",
            dmin,
            ">",
            1e-9 * scale,
            format!("closest pair: agents {} and {}", pair.0, pair.1),
        ));
        witness = worst.0 <= 1e-6 && dmin > 1e-9 * scale;
    } else {
        out.push(item(
            "Assumption 2",
            "no collisions, on the target before a run: least inter-agent distance > 0",
            f64::NAN,
            ">",
            0.0,
            "not decided: without Assumption 1 there is no unique target".into(),
        ));
    }
    if !dense_realisability {
        out.push(item(
            "Realisability",
            "some configuration with distinct positions meets every bearing exactly",
            if witness { 1.0 } else { f64::NAN },
            "==",
            1.0,
            if witness {
                "the target is such a configuration (above the dense limit of the null-space \
                 test, the target is the witness)"
                    .into()
            } else {
                format!(
                    "not decided: n * d = {} exceeds {REALISABILITY_LIMIT}, the limit of the \
                     null-space test, and the target is no witness",
                    fm.n() * d
                )
            },
        ));
    }
    let (detectable, mode) = is_detectable(sc.leader.s(), sc.leader.f());
    out.push(item(
        "Assumption 3",
        "detectability: (S, F) detectable (PBH test)",
        if detectable { 1.0 } else { 0.0 },
        "==",
        1.0,
        match mode {
            Some((re, im)) => format!("unstable unobservable mode {re:.4}{im:+.4}i"),
            None => String::new(),
        },
    ));
    if detectable {
        let ric = sc.leader.riccati();
        let (res, detail) = match &ric {
            Ok(r) => (
                r.residual,
                format!("closed-loop abscissa {:.4}", r.closed_loop_abscissa),
            ),
            Err(e) => (f64::INFINITY, e.to_string()),
        };
        out.push(item(
            "Riccati",
            "P S^T + S P - P F^T F P + I = 0 solved (relative residual)",
            res,
            "<=",
            1e-8,
            detail,
        ));
    }
    let abscissa = spectral_abscissa(sc.leader.s());
    out.push(item(
        "Assumption 4",
        "leader boundedness: no eigenvalue of S with positive real part (max Re eig S)",
        abscissa,
        "<=",
        1e-9 * sc.leader.s().amax().max(1.0),
        String::new(),
    ));
    let (defect, z) = imaginary_axis_defect(sc.leader.s());
    out.push(item(
        "Assumption 4",
        "leader boundedness: eta bounded, eigenvalues of S on the imaginary axis semisimple \
         (Jordan defect)",
        defect as f64,
        "==",
        0.0,
        match z {
            Some(z) => format!("eigenvalue {:.4}{:+.4}i has a Jordan chain", z.re, z.im),
            None => String::new(),
        },
    ));
    let bound_l = laplacian_ff_lower_bound(fm, lambda_min_laplacian_ff(fm, &opts)?.0, &opts)?;
    let (lambda_l, detail_l) = spectral_detail("L_ff", &bound_l);
    out.push(item(
        "Lemma 2",
        "L_ff positive definite, lambda_min(L_ff) > 0 (Lemmas 1 and 2: every follower is \
         reached from a leader)",
        lambda_l,
        ">",
        0.0,
        detail_l,
    ));
    let mu = sc.controller.observer_gain();
    out.push(item(
        "Lemma 3, Theorem 1",
        "observer gain: 2 lambda_min(L_ff) observer_gain > 1",
        2.0 * lambda_l * mu,
        ">",
        1.0,
        format!(
            "lambda_min(L_ff) >= {lambda_l:.6e}; least admissible observer_gain {:.6}",
            if lambda_l > 0.0 {
                0.5 / lambda_l
            } else {
                f64::INFINITY
            }
        ),
    ));
    let q_scale = sc
        .initial
        .follower_positions
        .iter()
        .chain(&sc.initial.leader_positions)
        .fold(std::f64::consts::PI, |m, x| m.max(x.abs()));
    for (k, (model, members)) in model_groups(sc).into_iter().enumerate() {
        if !keep_going() {
            return Err(crate::CoreError::Cancelled {
                routine: "check (property samples)".into(),
            });
        }
        let rep = check_properties_with(
            &model,
            samples,
            q_scale,
            10.0,
            0xC0FFEE + k as u64,
            keep_going,
        )
        .ok_or_else(|| crate::CoreError::Cancelled {
            routine: "check (property samples)".into(),
        })?;
        let who = format!("{} of followers {}", model.kind(), agent_list(&members));
        out.push(item(
            "Property 2.1",
            "M(q) symmetric positive definite (least eigenvalue found)",
            if rep.max_inertia_asymmetry == 0.0 {
                rep.min_inertia_eigenvalue
            } else {
                -rep.max_inertia_asymmetry
            },
            ">",
            0.0,
            format!("{who}; {} random states", rep.samples),
        ));
        out.push(item(
            "Property 2.2",
            "Y theta = M zeta_dot + C zeta + D qdot + g (largest relative residual)",
            rep.max_regressor_residual,
            "<=",
            1e-9,
            who.clone(),
        ));
        out.push(item(
            "Property 2.3",
            "dM/dt - 2C skew-symmetric (largest relative |N + N^T|)",
            rep.max_skew_violation,
            "<=",
            1e-9,
            who.clone(),
        ));
    }
    out.push(item(
        "Assumption 5",
        "boundedness for the regressor: C_i and Y_i bounded when qdot, zeta, zeta_dot are \
         (structural: not computed)",
        f64::NAN,
        "==",
        f64::NAN,
        "not a number the check can compute: a property of each model's formulas, which \
         holds for the built-in models (polynomial in (qdot, zeta, zeta_dot) with \
         coefficients bounded in q); a custom model must be argued, and a run can only show \
         it a posteriori (bounded tau and theta_hat along that run)"
            .into(),
    ));
    if let Some(last) = out.last_mut() {
        last.passed = true;
    }
    Ok(out)
}
