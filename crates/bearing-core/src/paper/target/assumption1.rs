//! Assumption 1's failure: the level under which `lambda_min(B_ff)` counts as zero, and the
//! error that names a motion the bearings leave free.

use crate::error::CoreError;
use crate::paper::formation::Formation;
use bearing_linalg::cholesky::norm;

pub(super) fn assumption1(message: String) -> CoreError {
    CoreError::AssumptionViolated {
        assumption: "Assumption 1 (B_ff nonsingular)".into(),
        message,
    }
}

/// Names a motion that `B_ff` does not see: the follower that moves most along `v`.
pub(super) fn describe_motion(f: &Formation, lambda: f64, v: &[f64]) -> String {
    let d = f.dim();
    let (slot, _) = (0..f.n_followers())
        .map(|s| (s, (0..d).map(|p| v[s * d + p].powi(2)).sum::<f64>()))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("at least one follower");
    let scale = norm(&v[slot * d..(slot + 1) * d]).max(f64::MIN_POSITIVE);
    let dir: Vec<String> = (0..d)
        .map(|p| format!("{:.3}", v[slot * d + p] / scale))
        .collect();
    format!(
        "lambda_min(B_ff) = {lambda:.3e}: B_ff is singular, so the bearings do not fix the \
         followers; e.g. follower {} can move along ({}) without changing any bearing",
        f.followers()[slot],
        dir.join(", ")
    )
}

/// The level under which a computed `lambda_min(B_ff)` counts as zero: `1e-12` times
/// Gershgorin's bound `2 max_i deg_i >= |B_ff|` (each projection has norm 1). Eigenvalue
/// solvers are accurate to rounding relative to `|B_ff|`, which does not grow with the
/// number of agents, while `lambda_min(B_ff)` itself falls like `1/n` on a lattice (1.4e-7
/// at 10^6 agents): a threshold growing with the edge count would call it zero.
pub fn singular_threshold(f: &Formation) -> f64 {
    let mut degree = vec![0usize; f.n()];
    for &(i, j) in f.edges() {
        degree[i] += 1;
        degree[j] += 1;
    }
    1e-12 * 2.0 * degree.into_iter().max().unwrap_or(0) as f64
}
