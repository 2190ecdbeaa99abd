//! How the target and the spectra are computed at each size: the dense path, the sparse
//! Cholesky factor while its predicted size fits the budget, smoothed-aggregation
//! multigrid beyond; the one options value that chooses, and the report of what ran.

use super::assumption1::{assumption1, describe_motion, singular_threshold};
use crate::error::{CoreError, Result};
use crate::paper::formation::Formation;
use crate::paper::laplacian::bearing_target_rhs;
use bearing_linalg::amg::{self, lobpcg_smallest, pcg, AmgOptions, Csr, Hierarchy, LobpcgOptions};
use bearing_linalg::cholesky::predicted_factor_entries;
use bearing_linalg::eigen::{basis_within, EigenPair, LanczosOptions};
use bearing_linalg::Rng;
use std::time::Instant;

/// Up to this size of `B_ff` or `L_ff` (rows) their eigenvalues come from the dense
/// symmetric eigen-solver; above it from shift-invert Lanczos on the sparse matrix, whose cost
/// follows the sparse factor rather than the cube of the rows.
pub const DENSE_LIMIT: usize = 600;
/// Up to this size the target is solved by dense Cholesky (where the null vector of a
/// singular `B_ff` is found by the dense eigen-solver); above it by sparse Cholesky.
pub const DENSE_SOLVE_LIMIT: usize = 800;
/// Memory the Lanczos basis may take (vectors of `n_f d` values): 256 MB keeps 16 vectors
/// at 10^6 planar followers.
pub const LANCZOS_BASIS_BYTES: usize = 256 << 20;

/// Memory the sparse Cholesky factor of `B_ff` or `L_ff` may take: above the dense limits the
/// factor's size is predicted from its symbolic analysis (no numeric work, see
/// [`predicted_factor_entries`]); a factor within 512 MiB is computed, a larger one is not
/// and the multigrid path runs instead, whose hierarchy fits where the factor does not (on
/// planar lattices the budget falls between 10^5 and 10^6 agents).
pub const FACTOR_BUDGET_BYTES: usize = 512 << 20;

/// Relative threshold below which `lambda_min(B_ff) / |B_ff|` counts as singular.
pub(super) const SINGULAR_RTOL: f64 = 1e-12;

pub(super) fn lanczos_for(rows: usize) -> LanczosOptions {
    LanczosOptions {
        basis: basis_within(LANCZOS_BASIS_BYTES, rows),
        ..Default::default()
    }
}

/// How the formation-scale solvers run above the dense limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Up to this many rows of `B_ff` (or `L_ff`) the dense path runs.
    pub dense_limit: usize,
    /// The sparse Cholesky factor is computed when its predicted size is within this many
    /// bytes; otherwise the multigrid path runs (0 forces it, `usize::MAX` forbids it).
    pub factor_budget_bytes: usize,
    /// The multigrid's parameters: by default Chebyshev smoothing of degree 1: a
    /// second degree saves fewer iterations than its extra products cost.
    pub amg: AmgOptions,
    /// LOBPCG's parameters on the multigrid path: one vector by default: one V-cycle an
    /// iteration instead of two, and a block of two saves only about one iteration.
    pub lobpcg: LobpcgOptions,
}

impl Default for SolverOptions {
    /// The spectra's choice: the dense path up to [`DENSE_LIMIT`] rows.
    fn default() -> Self {
        SolverOptions::with_dense_limit(DENSE_LIMIT)
    }
}

impl SolverOptions {
    /// The target's own choice: dense Cholesky up to [`DENSE_SOLVE_LIMIT`] rows (a solve
    /// stays cheap further up than an eigen-decomposition).
    pub fn for_target() -> Self {
        SolverOptions::with_dense_limit(DENSE_SOLVE_LIMIT)
    }

    /// The dense path up to `dense_limit` rows, the factor within [`FACTOR_BUDGET_BYTES`].
    pub fn with_dense_limit(dense_limit: usize) -> Self {
        SolverOptions {
            dense_limit,
            factor_budget_bytes: FACTOR_BUDGET_BYTES,
            amg: AmgOptions {
                degree: 1,
                ..AmgOptions::default()
            },
            lobpcg: LobpcgOptions {
                block: 1,
                ..LobpcgOptions::default()
            },
        }
    }
}

/// The path a computation took.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolverPath {
    /// Dense factorisation or eigen-solver.
    Dense,
    /// Sparse Cholesky (with Lanczos for eigenvalues).
    Factor,
    /// Smoothed-aggregation multigrid (conjugate gradients, LOBPCG).
    Multigrid,
}

/// What a formation-scale computation did: the path chosen and, on the multigrid path, the
/// hierarchy and the iterations; the time of each phase.
#[derive(Debug, Clone, PartialEq)]
pub struct SolverReport {
    /// The path chosen.
    pub path: SolverPath,
    /// Predicted entries of the sparse Cholesky factor (8 bytes each), when predicted.
    pub predicted_factor_entries: Option<usize>,
    /// Levels of the (last) multigrid hierarchy, finest first.
    pub levels: Vec<amg::LevelInfo>,
    /// Its operator complexity.
    pub operator_complexity: f64,
    /// Its bytes.
    pub hierarchy_bytes: usize,
    /// Conjugate-gradient iterations of each solve, in order.
    pub pcg_iterations: Vec<usize>,
    /// LOBPCG iterations.
    pub lobpcg_iterations: Option<usize>,
    /// `(phase, seconds)` in order.
    pub phases: Vec<(&'static str, f64)>,
}

impl SolverReport {
    pub(super) fn new() -> Self {
        SolverReport {
            path: SolverPath::Dense,
            predicted_factor_entries: None,
            levels: Vec::new(),
            operator_complexity: 0.0,
            hierarchy_bytes: 0,
            pcg_iterations: Vec::new(),
            lobpcg_iterations: None,
            phases: Vec::new(),
        }
    }

    pub(super) fn phase(&mut self, name: &'static str, since: Instant) {
        self.phases.push((name, since.elapsed().as_secs_f64()));
    }

    pub(super) fn hierarchy(&mut self, h: &Hierarchy) {
        self.levels = h.levels().to_vec();
        self.operator_complexity = h.operator_complexity();
        self.hierarchy_bytes = h.bytes();
    }
}

/// Whether the factor of the symmetric `a` (blocks of `block` rows) fits the budget; the
/// prediction is recorded.
pub(super) fn factor_fits(
    a: &Csr,
    block: usize,
    budget: usize,
    report: &mut SolverReport,
) -> Result<bool> {
    if budget == usize::MAX {
        return Ok(true);
    }
    let t = Instant::now();
    let entries = predicted_factor_entries(a.nrows, &a.indptr, &a.indices, block)
        .map_err(|e| CoreError::numerical("symbolic Cholesky", format!("{e:?}")))?;
    report.phase("symbolic factor size", t);
    report.predicted_factor_entries = Some(entries);
    Ok(entries.saturating_mul(8) <= budget)
}

/// Conjugate-gradient solve of the loose target equation (the scaling candidate): relative
/// residual and iteration bound.
pub(super) const LOOSE_RTOL: f64 = 1e-3;
pub(super) const LOOSE_MAX_ITER: usize = 200;

/// Seed of the pseudo-random leader vector whose harmonic extension is the scaling candidate
/// when no leader positions are given.
pub(super) const CANDIDATE_SEED: u64 = 0x3c6e_f372;

/// `B_ff` through the multigrid: `lambda_min(B_ff)` by LOBPCG and, given the right-hand side,
/// the target by conjugate gradients.
///
/// The candidates of the hierarchy are the `d` translations and a *scaling candidate*:
/// a bearing Laplacian's local near-null space is the translations and the scaling of the
/// nominal configuration, which the formation does not store. A first hierarchy on the
/// translations alone solves `B_ff x = rhs` loosely (relative residual [`LOOSE_RTOL`]); `x`
/// approximates the target, a translated and scaled copy of the nominal configuration on a
/// bearing-rigid formation, and joins the candidates of the second hierarchy (built on the
/// first one's aggregates), which preconditions LOBPCG and the accurate solve warm-started
/// from `x`. Without leader positions (`lambda_min` alone) `rhs = -B_fl q_l` for a fixed
/// pseudo-random `q_l`: its `B_ff`-harmonic extension.
///
/// A `lambda_min` at or under [`singular_threshold`] is the Assumption 1 error naming the
/// free motion (the LOBPCG vector); otherwise the target's conjugate gradients must reach a
/// relative residual of `1e-12`.
pub(super) fn bff_multigrid(
    f: &Formation,
    bff: Csr,
    rhs: Option<&[f64]>,
    opts: &AmgOptions,
    lobpcg: &LobpcgOptions,
    report: &mut SolverReport,
) -> Result<(EigenPair, Option<Result<Vec<f64>>>)> {
    report.path = SolverPath::Multigrid;
    let d = f.dim();
    let n = bff.nrows;
    // the target's own equation when it has a nonzero right-hand side (then the loose
    // solution is also the accurate solve's start)
    let warm = matches!(rhs, Some(b) if b.iter().any(|&v| v != 0.0));
    let random_rhs;
    let rhs_for_candidate = match rhs {
        Some(b) if warm => b,
        _ => {
            let q = Rng::new(CANDIDATE_SEED).vec(f.n_leaders() * d, 1.0);
            random_rhs = bearing_target_rhs(f, &q);
            &random_rhs
        }
    };
    let mut cands = amg::translations(n / d, d);
    let t = Instant::now();
    let h0 = Hierarchy::new(bff, d, &cands, opts)?;
    report.phase("hierarchy (translations)", t);
    let t = Instant::now();
    let mut x = vec![0.0; n];
    let loose = amg::PcgOptions {
        max_iter: LOOSE_MAX_ITER,
        rtol: LOOSE_RTOL,
    };
    // a failure (a singular B_ff) still leaves a usable iterate in x
    let its = match pcg(&h0, rhs_for_candidate, &mut x, &loose, "target (loose)") {
        Ok(rep) => rep.iterations,
        Err(_) => LOOSE_MAX_ITER,
    };
    report.pcg_iterations.push(its);
    report.phase("loose solve (scaling candidate)", t);
    let t = Instant::now();
    let usable = x.iter().all(|v| v.is_finite()) && x.iter().any(|&v| v != 0.0);
    if usable {
        cands.push(x);
    }
    let h = h0.rebuild(&cands, opts)?;
    x = if usable {
        cands.pop().expect("the scaling candidate")
    } else {
        vec![0.0; n]
    };
    drop(cands);
    report.phase("hierarchy (with scaling)", t);
    report.hierarchy(&h);
    let t = Instant::now();
    let pair = lobpcg_smallest(&h, lobpcg, "lambda_min(B_ff)")?;
    report.lobpcg_iterations = Some(pair.iterations);
    report.phase("LOBPCG lambda_min(B_ff)", t);
    let Some(rhs) = rhs else {
        return Ok((pair, None));
    };
    if pair.value.is_nan() || pair.value <= singular_threshold(f) {
        let err = assumption1(describe_motion(f, pair.value, &pair.vector));
        return Ok((pair, Some(Err(err))));
    }
    // the eigenvector is not needed any more: its memory goes to the solve
    let pair = EigenPair {
        vector: Vec::new(),
        ..pair
    };
    let t = Instant::now();
    if !warm {
        x.iter_mut().for_each(|v| *v = 0.0);
    }
    let accurate = amg::PcgOptions::default();
    let target = match pcg(&h, rhs, &mut x, &accurate, "target") {
        Ok(rep) => {
            report.pcg_iterations.push(rep.iterations);
            Ok(x)
        }
        Err(e) => Err(assumption1(format!(
            "the sparse solve for the target is inaccurate ({e}); B_ff is singular or \
             nearly so"
        ))),
    };
    report.phase("accurate solve (target)", t);
    Ok((pair, Some(target)))
}
