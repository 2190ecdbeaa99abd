//! The target formation `q*_f = -B_ff^{-1} B_fl q_l` and the spectral quantities of
//! Assumption 1 and of the observer gain condition: dense for small formations; above the
//! dense limits sparse Cholesky and Lanczos (cholesky.rs, eigen.rs) while the predicted
//! Cholesky factor fits [`FACTOR_BUDGET_BYTES`], smoothed-aggregation multigrid with
//! conjugate gradients and LOBPCG (amg/) beyond.

use crate::error::{CoreError, Result};
use crate::paper::formation::Formation;
use crate::paper::laplacian::{
    bearing_laplacian_dense, bearing_laplacian_ff, bearing_target_rhs, laplacian_dense,
    laplacian_ff, Block,
};
use bearing_linalg::amg::{self, lobpcg_smallest, pcg, AmgOptions, Csr, Hierarchy, LobpcgOptions};
use bearing_linalg::cholesky::{norm, predicted_factor_entries, FactorError, SparseCholesky};
use bearing_linalg::eigen::{
    basis_within, lambda_max, lambda_min_factored, lambda_min_psd, proven_lower_bound,
    proven_lower_bound_dense, EigenPair, LanczosOptions, LowerBound,
};
use bearing_linalg::sparse::CsrMatrix;
use bearing_linalg::Rng;
use nalgebra::DMatrix;
use std::time::Instant;

/// Up to this size of `B_ff` or `L_ff` (rows) their eigenvalues come from the dense
/// symmetric eigen-solver; above it from Lanczos on the sparse matrix (at 2000 rows the dense
/// solver takes ~3 s, shift-invert Lanczos a few milliseconds).
pub const DENSE_LIMIT: usize = 600;
/// Up to this size the target is solved by dense Cholesky (where the null vector of a
/// singular `B_ff` is found by the dense eigen-solver); above it by sparse Cholesky.
pub const DENSE_SOLVE_LIMIT: usize = 800;
/// Memory the Lanczos basis may take (vectors of `n_f d` values): 256 MB keeps 16 vectors
/// at 10^6 planar followers.
pub const LANCZOS_BASIS_BYTES: usize = 256 << 20;

/// Memory the sparse Cholesky factor of `B_ff` or `L_ff` may take: above the dense limits the
/// factor's size is predicted from its symbolic analysis (no numeric work, see
/// [`predicted_factor_entries`]); a factor within 512 MiB is computed (10^5 planar agents:
/// ~140 MB), a larger one is not and the multigrid path runs instead (10^6 planar agents: a
/// 2.45 GB factor; the multigrid hierarchy takes about a fifth of that).
pub const FACTOR_BUDGET_BYTES: usize = 512 << 20;

/// Relative threshold below which `lambda_min(B_ff) / |B_ff|` counts as singular.
const SINGULAR_RTOL: f64 = 1e-12;

/// Relative Ritz residual at which `lambda_max(L_ff)` is accepted: the top of a large
/// lattice's spectrum is as clustered as its bottom (eigenvalues `1e-7` apart, relative, at
/// 600 x 600 agents) and, without a shift to invert near it, Lanczos resolves it to `1e-10`
/// only in thousands of products. The Ritz value is a Rayleigh quotient, so at or below
/// `lambda_max`, and within this of an eigenvalue; nothing in a verdict uses it (bounds on
/// `lambda_max(L_ff)` come from [`laplacian_ff_upper_bound`]).
pub const LAMBDA_MAX_TOL: f64 = 1e-8;

fn lanczos_for(rows: usize) -> LanczosOptions {
    LanczosOptions {
        basis: basis_within(LANCZOS_BASIS_BYTES, rows),
        ..Default::default()
    }
}

/// Names a motion that `B_ff` does not see: the follower that moves most along `v`.
fn describe_motion(f: &Formation, lambda: f64, v: &[f64]) -> String {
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

/// Explains a singular `B_ff` (dense): the least eigenpair.
fn unconstrained_motion(f: &Formation, bff: &DMatrix<f64>) -> String {
    let eig = bff.clone().symmetric_eigen();
    let (k, _) = eig
        .eigenvalues
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .expect("B_ff is not empty");
    let v: Vec<f64> = eig.eigenvectors.column(k).iter().copied().collect();
    describe_motion(f, eig.eigenvalues[k], &v)
}

/// Explains a singular `B_ff` (sparse): shift-invert Lanczos on `B_ff + sigma I`.
fn unconstrained_motion_sparse(f: &Formation, bff: &bearing_linalg::sparse::CsrMatrix) -> String {
    match lambda_min_psd(bff, f.dim(), &lanczos_for(bff.nrows), "lambda_min(B_ff)") {
        Ok(pair) => describe_motion(f, pair.value, &pair.vector),
        Err(e) => format!(
            "B_ff is not positive definite (its sparse Cholesky factorisation met a \
             non-positive pivot), so the bearings do not fix the followers; the free motion \
             could not be named: {e}"
        ),
    }
}

fn assumption1(message: String) -> CoreError {
    CoreError::AssumptionViolated {
        assumption: "Assumption 1 (B_ff nonsingular)".into(),
        message,
    }
}

/// Checks the shape and finiteness of a `n_l x d` row-major array of leader positions.
pub fn check_leader_positions(f: &Formation, leader_positions: &[f64]) -> Result<()> {
    let d = f.dim();
    if leader_positions.len() != f.n_leaders() * d {
        return Err(CoreError::invalid(
            "leader_positions",
            format!(
                "{} values; expected shape ({}, {d}) for the leaders {:?}",
                leader_positions.len(),
                f.n_leaders(),
                f.leaders()
            ),
        ));
    }
    if let Some(k) = leader_positions.iter().position(|x| !x.is_finite()) {
        return Err(CoreError::invalid(
            format!("leader_positions[{}]", k / d),
            "position is not finite",
        ));
    }
    Ok(())
}

/// Sparse Cholesky of `B_ff`, or the Assumption 1 error naming the free motion.
fn factor_bff(f: &Formation, bff: &bearing_linalg::sparse::CsrMatrix) -> Result<SparseCholesky> {
    match SparseCholesky::new(bff, f.dim()) {
        Ok(c) => Ok(c),
        Err(FactorError::NotPositiveDefinite) => {
            Err(assumption1(unconstrained_motion_sparse(f, bff)))
        }
        Err(FactorError::Other(m)) => {
            Err(CoreError::numerical("target (sparse Cholesky of B_ff)", m))
        }
    }
}

/// Solves the target equation with the factor of `B_ff` and refuses a nearly singular one.
///
/// A factorisation that succeeds may still belong to a matrix singular to rounding (a tiny
/// positive pivot); its solution is then dominated by the null direction. Two steps of
/// inverse iteration from a fixed vector give a Rayleigh quotient, an upper bound on
/// `lambda_min(B_ff)` that is already within a small factor of it; a quotient under
/// `1e-12 |B_ff|` means a singular `B_ff` and no unique target.
fn solve_target(
    f: &Formation,
    bff: &bearing_linalg::sparse::CsrMatrix,
    chol: &SparseCholesky,
    rhs: &[f64],
    lambda_min: Option<f64>,
) -> Result<Vec<f64>> {
    if let Some(lambda) = lambda_min {
        // Known from Lanczos on the same factor: no need for the two-step estimate.
        if lambda.is_nan() || lambda <= SINGULAR_RTOL * chol.norm1() {
            return Err(assumption1(format!(
                "lambda_min(B_ff) = {lambda:.3e}: B_ff is singular or nearly so, so the \
                 bearings do not fix the followers"
            )));
        }
        return solve_accurately(bff, chol, rhs);
    }
    let mut rng = Rng::new(0x7a29);
    let z = rng.vec(chol.size(), 1.0);
    let mut v1 = z.clone();
    chol.solve_in_place(&mut v1);
    let mut v2 = v1.clone();
    chol.solve_in_place(&mut v2);
    // v2^T B v2 / |v2|^2 = v2.v1 / |v2|^2 since B v2 = v1.
    let v2n = norm(&v2);
    let rayleigh = v2.iter().zip(&v1).map(|(a, b)| a * b).sum::<f64>() / (v2n * v2n);
    if !(rayleigh.is_finite() && rayleigh > SINGULAR_RTOL * chol.norm1()) {
        let v: Vec<f64> = v2.iter().map(|x| x / v2n).collect();
        return Err(assumption1(describe_motion(f, rayleigh, &v)));
    }
    solve_accurately(bff, chol, rhs)
}

fn solve_accurately(
    bff: &bearing_linalg::sparse::CsrMatrix,
    chol: &SparseCholesky,
    rhs: &[f64],
) -> Result<Vec<f64>> {
    chol.solve_checked(bff, rhs, "target").map_err(|e| {
        assumption1(format!(
            "the sparse solve for the target is inaccurate ({e}); B_ff is singular or \
             nearly so"
        ))
    })
}

/// How the formation-scale solvers run above the dense limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverOptions {
    /// Up to this many rows of `B_ff` (or `L_ff`) the dense path runs.
    pub dense_limit: usize,
    /// The sparse Cholesky factor is computed when its predicted size is within this many
    /// bytes; otherwise the multigrid path runs (0 forces it, `usize::MAX` forbids it).
    pub factor_budget_bytes: usize,
    /// The multigrid's parameters: by default Chebyshev smoothing of degree 1 (on the
    /// 10^6-agent lattice 14 + 19 conjugate-gradient and 21 LOBPCG iterations, 14.6 s for the
    /// target and `lambda_min(B_ff)`, against 13 + 15 and 19 iterations, 17.7 s, at degree 2).
    pub amg: AmgOptions,
    /// LOBPCG's parameters on the multigrid path: one vector by default (on the 10^6-agent
    /// lattice 19 iterations, 8 s, against 18 iterations and 18 s for a block of two; one
    /// V-cycle an iteration instead of two).
    pub lobpcg: LobpcgOptions,
}

impl SolverOptions {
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
    fn new() -> Self {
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

    fn phase(&mut self, name: &'static str, since: Instant) {
        self.phases.push((name, since.elapsed().as_secs_f64()));
    }

    fn hierarchy(&mut self, h: &Hierarchy) {
        self.levels = h.levels().to_vec();
        self.operator_complexity = h.operator_complexity();
        self.hierarchy_bytes = h.bytes();
    }
}

/// Whether the factor of the symmetric `a` (blocks of `block` rows) fits the budget; the
/// prediction is recorded.
fn factor_fits(a: &Csr, block: usize, budget: usize, report: &mut SolverReport) -> Result<bool> {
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
const LOOSE_RTOL: f64 = 1e-3;
const LOOSE_MAX_ITER: usize = 200;

/// Seed of the pseudo-random leader vector whose harmonic extension is the scaling candidate
/// when no leader positions are given.
const CANDIDATE_SEED: u64 = 0x3c6e_f372;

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
fn bff_multigrid(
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

/// Followers' target positions `q*_f = -B_ff^{-1} B_fl q_l`, in follower order, row-major.
pub fn target_followers(f: &Formation, leader_positions: &[f64]) -> Result<Vec<f64>> {
    target_followers_with(f, leader_positions, DENSE_SOLVE_LIMIT)
}

/// [`target_followers`] with the dense path used up to `dense_limit` rows of `B_ff`.
pub fn target_followers_with(
    f: &Formation,
    leader_positions: &[f64],
    dense_limit: usize,
) -> Result<Vec<f64>> {
    target_followers_opts(
        f,
        leader_positions,
        &SolverOptions::with_dense_limit(dense_limit),
    )
}

/// [`target_followers`] with the given paths. On the multigrid path `lambda_min(B_ff)` is
/// computed too (by LOBPCG, as the check of Assumption 1 that the factor gives for free).
pub fn target_followers_opts(
    f: &Formation,
    leader_positions: &[f64],
    opts: &SolverOptions,
) -> Result<Vec<f64>> {
    check_leader_positions(f, leader_positions)?;
    let rhs = bearing_target_rhs(f, leader_positions);
    let size = rhs.len();
    if size <= opts.dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        let scale = bff.amax().max(f64::MIN_POSITIVE);
        let chol = (bff.clone() / scale).cholesky();
        match chol {
            Some(c) if c.l_dirty().diagonal().min() > SINGULAR_RTOL.sqrt() => {
                let x = c.solve(&DMatrix::from_column_slice(size, 1, &rhs)) / scale;
                Ok(x.as_slice().to_vec())
            }
            _ => Err(assumption1(unconstrained_motion(f, &bff))),
        }
    } else {
        let mut report = SolverReport::new();
        let bff = bearing_laplacian_ff(f);
        if factor_fits(&bff, f.dim(), opts.factor_budget_bytes, &mut report)? {
            let bff = bff.to_csr();
            let chol = factor_bff(f, &bff)?;
            solve_target(f, &bff, &chol, &rhs, None)
        } else {
            let (_, target) =
                bff_multigrid(f, bff, Some(&rhs), &opts.amg, &opts.lobpcg, &mut report)?;
            target.expect("a target was asked for")
        }
    }
}

/// Places leaders and followers' targets in the user's numbering, row-major `n x d`.
pub fn assemble(f: &Formation, leader_positions: &[f64], followers: &[f64]) -> Vec<f64> {
    let d = f.dim();
    let mut out = vec![0.0; f.n() * d];
    for (k, &a) in f.leaders().iter().enumerate() {
        out[a * d..(a + 1) * d].copy_from_slice(&leader_positions[k * d..(k + 1) * d]);
    }
    for (k, &a) in f.followers().iter().enumerate() {
        out[a * d..(a + 1) * d].copy_from_slice(&followers[k * d..(k + 1) * d]);
    }
    out
}

/// Target positions of all agents in the user's numbering, row-major `n x d`: leaders at the
/// given positions, followers at `q*_f`.
pub fn target(f: &Formation, leader_positions: &[f64]) -> Result<Vec<f64>> {
    let qf = target_followers(f, leader_positions)?;
    Ok(assemble(f, leader_positions, &qf))
}

/// Least eigenvalue of `B_ff` (Assumption 1 holds iff it is positive).
pub fn lambda_min_bearing_ff(f: &Formation) -> Result<f64> {
    lambda_min_bearing_ff_with(f, DENSE_LIMIT)
}

/// [`lambda_min_bearing_ff`] with the dense path used up to `dense_limit` rows.
pub fn lambda_min_bearing_ff_with(f: &Formation, dense_limit: usize) -> Result<f64> {
    lambda_min_bearing_ff_opts(f, &SolverOptions::with_dense_limit(dense_limit))
}

/// [`lambda_min_bearing_ff`] with the given paths (on the multigrid path the scaling
/// candidate is the harmonic extension of a pseudo-random leader vector, see
/// [`bff_multigrid`]).
pub fn lambda_min_bearing_ff_opts(f: &Formation, opts: &SolverOptions) -> Result<f64> {
    let rows = f.n_followers() * f.dim();
    if rows <= opts.dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(bff.symmetric_eigenvalues().min());
    }
    let mut report = SolverReport::new();
    let bff = bearing_laplacian_ff(f);
    if factor_fits(&bff, f.dim(), opts.factor_budget_bytes, &mut report)? {
        let bff = bff.to_csr();
        Ok(lambda_min_psd(&bff, f.dim(), &lanczos_for(rows), "lambda_min(B_ff)")?.value)
    } else {
        Ok(
            bff_multigrid(f, bff, None, &opts.amg, &opts.lobpcg, &mut report)?
                .0
                .value,
        )
    }
}

/// `lambda_min(B_ff)` and, when it is positive, the followers' target (what the check and the
/// certificate need), above `dense_limit` rows from one sparse factorisation when its
/// predicted size fits [`FACTOR_BUDGET_BYTES`], from one multigrid hierarchy otherwise. The
/// target is an error exactly when [`target_followers_with`] would give one.
pub fn lambda_min_and_target(
    f: &Formation,
    leader_positions: &[f64],
    dense_limit: usize,
) -> Result<(f64, Result<Vec<f64>>)> {
    let (lambda, target, _) = lambda_min_and_target_report(
        f,
        leader_positions,
        &SolverOptions::with_dense_limit(dense_limit),
    )?;
    Ok((lambda, target))
}

/// [`lambda_min_and_target`] with the given paths, and what it did.
pub fn lambda_min_and_target_report(
    f: &Formation,
    leader_positions: &[f64],
    opts: &SolverOptions,
) -> Result<(f64, Result<Vec<f64>>, SolverReport)> {
    check_leader_positions(f, leader_positions)?;
    let mut report = SolverReport::new();
    let rows = f.n_followers() * f.dim();
    if rows <= opts.dense_limit {
        let lambda = lambda_min_bearing_ff_opts(f, opts)?;
        let target = target_followers_opts(f, leader_positions, opts);
        return Ok((lambda, target, report));
    }
    let t = Instant::now();
    let bff = bearing_laplacian_ff(f);
    let rhs = bearing_target_rhs(f, leader_positions);
    report.phase("assembly of B_ff", t);
    if !factor_fits(&bff, f.dim(), opts.factor_budget_bytes, &mut report)? {
        let (pair, target) =
            bff_multigrid(f, bff, Some(&rhs), &opts.amg, &opts.lobpcg, &mut report)?;
        return Ok((pair.value, target.expect("a target was asked for"), report));
    }
    report.path = SolverPath::Factor;
    let bff = bff.to_csr();
    let lanczos = lanczos_for(rows);
    let t = Instant::now();
    let result = match SparseCholesky::new(&bff, f.dim()) {
        Ok(chol) => {
            report.phase("sparse Cholesky", t);
            let t = Instant::now();
            let pair = lambda_min_factored(&bff, &chol, &lanczos, "lambda_min(B_ff)")?;
            report.phase("Lanczos lambda_min(B_ff)", t);
            let t = Instant::now();
            let target = if pair.value > SINGULAR_RTOL * chol.norm1() {
                solve_target(f, &bff, &chol, &rhs, Some(pair.value))
            } else {
                Err(assumption1(describe_motion(f, pair.value, &pair.vector)))
            };
            report.phase("solve (target)", t);
            (pair.value, target)
        }
        Err(FactorError::NotPositiveDefinite) => {
            let pair = lambda_min_psd(&bff, f.dim(), &lanczos, "lambda_min(B_ff)")?;
            let err = assumption1(describe_motion(f, pair.value, &pair.vector));
            (pair.value, Err(err))
        }
        Err(FactorError::Other(m)) => return Err(CoreError::numerical("lambda_min(B_ff)", m)),
    };
    Ok((result.0, result.1, report))
}

/// Least and largest eigenvalues of `L_ff` (positive definite iff every follower is connected
/// to a leader).
pub fn laplacian_ff_extremes(f: &Formation) -> Result<(f64, f64)> {
    laplacian_ff_extremes_with(f, DENSE_LIMIT)
}

/// [`laplacian_ff_extremes`] with the dense path used up to `dense_limit` rows.
pub fn laplacian_ff_extremes_with(f: &Formation, dense_limit: usize) -> Result<(f64, f64)> {
    laplacian_ff_extremes_opts(f, &SolverOptions::with_dense_limit(dense_limit))
}

/// [`laplacian_ff_extremes`] with the given paths (`lambda_max` by plain Lanczos on every
/// sparse path: it needs no factor).
pub fn laplacian_ff_extremes_opts(f: &Formation, opts: &SolverOptions) -> Result<(f64, f64)> {
    let rows = f.n_followers();
    if rows <= opts.dense_limit {
        let ev = laplacian_dense(f, Block::Followers, Block::Followers).symmetric_eigenvalues();
        return Ok((ev.min(), ev.max()));
    }
    let (lo, lff) = lff_lambda_min(f, opts, &mut SolverReport::new())?;
    let opts_max = LanczosOptions {
        tol: LAMBDA_MAX_TOL,
        ..lanczos_for(rows)
    };
    let hi = lambda_max(&lff, &opts_max, "lambda_max(L_ff)")?.value;
    Ok((lo, hi))
}

/// `lambda_min(L_ff)` above the dense limit (shift-invert Lanczos on the factor, or LOBPCG
/// with the multigrid on the constant candidate), and `L_ff`.
fn lff_lambda_min(
    f: &Formation,
    opts: &SolverOptions,
    report: &mut SolverReport,
) -> Result<(f64, CsrMatrix)> {
    let rows = f.n_followers();
    let t = Instant::now();
    let lff = laplacian_ff(f);
    report.phase("assembly of L_ff", t);
    if factor_fits(&lff, 1, opts.factor_budget_bytes, report)? {
        report.path = SolverPath::Factor;
        let t = Instant::now();
        let lff = lff.to_csr();
        let lo = lambda_min_psd(&lff, 1, &lanczos_for(rows), "lambda_min(L_ff)")?.value;
        report.phase("Cholesky + Lanczos lambda_min(L_ff)", t);
        return Ok((lo, lff));
    }
    report.path = SolverPath::Multigrid;
    let t = Instant::now();
    let h = Hierarchy::new(lff, 1, &[vec![1.0; rows]], &opts.amg)?;
    report.phase("hierarchy (constants)", t);
    report.hierarchy(&h);
    let t = Instant::now();
    let pair = lobpcg_smallest(&h, &opts.lobpcg, "lambda_min(L_ff)")?;
    report.lobpcg_iterations = Some(pair.iterations);
    report.phase("LOBPCG lambda_min(L_ff)", t);
    Ok((pair.value, h.into_matrix().to_csr()))
}

/// `lambda_min(L_ff)` alone (the observer gain condition needs no more): dense up to
/// `dense_limit` rows, shift-invert Lanczos or multigrid LOBPCG above.
pub fn lambda_min_laplacian_ff_with(f: &Formation, dense_limit: usize) -> Result<f64> {
    Ok(lambda_min_laplacian_ff_report(f, &SolverOptions::with_dense_limit(dense_limit))?.0)
}

/// `lambda_min(L_ff)` with the given paths, and what it did.
pub fn lambda_min_laplacian_ff_report(
    f: &Formation,
    opts: &SolverOptions,
) -> Result<(f64, SolverReport)> {
    let mut report = SolverReport::new();
    if f.n_followers() <= opts.dense_limit {
        return Ok((laplacian_ff_extremes_opts(f, opts)?.0, report));
    }
    let (lo, _) = lff_lambda_min(f, opts, &mut report)?;
    Ok((lo, report))
}

/// `lambda_min(B_ff)` proven from below, given its `estimate` (see
/// [`bearing_linalg::eigen::proven_lower_bound`]): the Cholesky factorisation of
/// `B_ff - sigma I` on the dense path and on the sparse-factor path; on the multigrid path
/// (a factor beyond the budget) no factorisation is affordable and the bound is the 0 of
/// positive semidefiniteness ([`LowerBound::unproven`]).
pub fn bearing_ff_lower_bound(
    f: &Formation,
    estimate: f64,
    opts: &SolverOptions,
) -> Result<LowerBound> {
    let rows = f.n_followers() * f.dim();
    if rows <= opts.dense_limit {
        let bff = bearing_laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(proven_lower_bound_dense(&bff, estimate));
    }
    let bff = crate::paper::laplacian::try_bearing_laplacian_ff(f)?;
    if !factor_fits(
        &bff,
        f.dim(),
        opts.factor_budget_bytes,
        &mut SolverReport::new(),
    )? {
        return Ok(LowerBound::unproven(estimate));
    }
    Ok(proven_lower_bound(&bff.to_csr(), f.dim(), estimate)?)
}

/// `lambda_min(L_ff)` proven from below, given its `estimate`, as
/// [`bearing_ff_lower_bound`] does for `B_ff`.
pub fn laplacian_ff_lower_bound(
    f: &Formation,
    estimate: f64,
    opts: &SolverOptions,
) -> Result<LowerBound> {
    if f.n_followers() <= opts.dense_limit {
        let lff = laplacian_dense(f, Block::Followers, Block::Followers);
        return Ok(proven_lower_bound_dense(&lff, estimate));
    }
    let lff = crate::paper::laplacian::try_laplacian_ff(f)?;
    if !factor_fits(&lff, 1, opts.factor_budget_bytes, &mut SolverReport::new())? {
        return Ok(LowerBound::unproven(estimate));
    }
    Ok(proven_lower_bound(&lff.to_csr(), 1, estimate)?)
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

/// Gershgorin's bound on `lambda_max(L_ff)`: `max_i (deg_i + follower neighbours of i)`, a
/// guaranteed upper bound (Lanczos' estimate approaches the true value from below).
pub fn laplacian_ff_upper_bound(f: &Formation) -> f64 {
    let mut row = vec![0usize; f.n()];
    for &(i, j) in f.edges() {
        for (a, b) in [(i, j), (j, i)] {
            if f.follower_slot(a).is_some() {
                row[a] += if f.follower_slot(b).is_some() { 2 } else { 1 };
            }
        }
    }
    row.into_iter().max().unwrap_or(0) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_reproduces_the_nominal_configuration() {
        // A rigid square with a diagonal: given two leaders at their nominal positions the
        // unique target is the nominal configuration itself.
        let p = [0.0, 0.0, 2.0, 0.0, 2.0, 1.0, 0.0, 1.0];
        let e = [(0, 1), (1, 2), (2, 3), (3, 0), (0, 2), (1, 3)];
        let f = Formation::from_positions(&p, 2, &e, &[0, 2]).unwrap();
        let t = target(&f, &[0.0, 0.0, 2.0, 1.0]).unwrap();
        for (a, b) in t.iter().zip(p) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        assert!(lambda_min_bearing_ff(&f).unwrap() > 0.0);
    }

    #[test]
    fn singular_bff_names_the_free_follower() {
        // Follower 2 only sees leader 0 along the x axis: it can slide along x.
        let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
        let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
        let err = target(&f, &[0.0, 0.0, 0.0, 1.0]).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("Assumption 1") && msg.contains("follower 2"),
            "{msg}"
        );
    }

    #[test]
    fn sparse_target_matches_dense_solve() {
        let g = crate::generators::lattice_2d(12, 9, 10.0).unwrap();
        let f = g.formation().unwrap();
        let lp: Vec<f64> = f
            .leaders()
            .iter()
            .flat_map(|&a| [g.positions[2 * a] + 0.3, g.positions[2 * a + 1] - 0.2])
            .collect();
        let dense = target_followers_with(&f, &lp, usize::MAX).unwrap();
        let sparse = target_followers_with(&f, &lp, 0).unwrap();
        for (a, b) in dense.iter().zip(&sparse) {
            assert!((a - b).abs() < 1e-10 * (1.0 + a.abs()), "{a} {b}");
        }
        let (lambda, t) = lambda_min_and_target(&f, &lp, 0).unwrap();
        let dense_lambda = lambda_min_bearing_ff_with(&f, usize::MAX).unwrap();
        assert!((lambda - dense_lambda).abs() < 1e-9 * dense_lambda);
        assert_eq!(t.unwrap(), sparse);
    }

    #[test]
    fn sparse_path_refuses_singular_bff_and_names_the_free_follower() {
        // As above, on the sparse path: follower 2 slides along x.
        let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
        let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
        for dense_limit in [0, usize::MAX] {
            let msg = target_followers_with(&f, &[0.0, 0.0, 0.0, 1.0], dense_limit)
                .unwrap_err()
                .to_string();
            assert!(
                msg.contains("Assumption 1") && msg.contains("follower 2"),
                "{msg}"
            );
            assert!(
                msg.contains("(1.000, 0.000)") || msg.contains("(-1.000, 0.000)"),
                "{msg}"
            );
        }
        let (lambda, t) = lambda_min_and_target(&f, &[0.0, 0.0, 0.0, 1.0], 0).unwrap();
        assert!(lambda.abs() < 1e-9 && t.is_err());
    }

    #[test]
    fn sparse_path_refuses_a_lattice_with_one_leader() {
        // One leader: B_ff misses the scaling about it (a whole-formation motion), singular
        // to rounding at a size where the dense null-vector search is not used.
        let g = crate::generators::lattice_2d(15, 15, 1.0).unwrap();
        let f0 = g.formation().unwrap();
        let f = Formation::new(f0.n(), 2, f0.edges(), f0.bearings(), &[0]).unwrap();
        let err = target_followers_with(&f, &[0.0, 0.0], 0).unwrap_err();
        assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
        assert!(lambda_min_bearing_ff_with(&f, 0).unwrap().abs() < 1e-9);
    }

    #[test]
    fn singular_threshold_follows_the_degree_not_the_size() {
        // Interior agents of the braced lattice have six neighbours at every size, so the
        // threshold is 1e-12 * 2 * 6 for 4 x 4 and 300 x 300 alike.
        for side in [4, 300] {
            let f = crate::generators::lattice_2d(side, side, 1.0)
                .unwrap()
                .formation()
                .unwrap();
            assert!((singular_threshold(&f) - 1.2e-11).abs() < 1e-25);
        }
    }

    #[test]
    fn gershgorin_bounds_lambda_max_of_lff() {
        let g = crate::generators::lattice_2d(9, 7, 1.0).unwrap();
        let f = g.formation().unwrap();
        let (_, hi) = laplacian_ff_extremes_with(&f, usize::MAX).unwrap();
        let (_, hi_sparse) = laplacian_ff_extremes_with(&f, 0).unwrap();
        assert!((hi - hi_sparse).abs() < 1e-8 * hi);
        assert!(laplacian_ff_upper_bound(&f) >= hi);
    }

    /// The sparse paths of every size: the factor (never the multigrid) and the multigrid
    /// (a zero budget).
    fn factor_only() -> SolverOptions {
        SolverOptions {
            factor_budget_bytes: usize::MAX,
            ..SolverOptions::with_dense_limit(0)
        }
    }

    fn multigrid_only() -> SolverOptions {
        SolverOptions {
            factor_budget_bytes: 0,
            ..SolverOptions::with_dense_limit(0)
        }
    }

    use bearing_linalg::test_problems::max_rel_diff as rel;

    #[test]
    fn multigrid_path_matches_the_factor_path() {
        for g in [
            crate::generators::lattice_2d(60, 50, 10.0).unwrap(),
            crate::generators::lattice_3d(14, 12, 10, 1.0).unwrap(),
        ] {
            let f = g.formation().unwrap();
            let d = f.dim();
            let pos = &g.positions;
            // leaders moved off their nominal positions: a target that is not the nominal one
            let lp: Vec<f64> = f
                .leaders()
                .iter()
                .enumerate()
                .flat_map(|(k, &a)| {
                    (0..d).map(move |p| pos[a * d + p] * 1.3 + 0.1 * (k + p) as f64)
                })
                .collect();
            let (lf, tf, rf) = lambda_min_and_target_report(&f, &lp, &factor_only()).unwrap();
            let (lm, tm, rm) = lambda_min_and_target_report(&f, &lp, &multigrid_only()).unwrap();
            assert_eq!(rf.path, SolverPath::Factor);
            assert_eq!(rm.path, SolverPath::Multigrid);
            assert!(rm.levels.len() >= 2, "{:?}", rm.levels);
            let (tf, tm) = (tf.unwrap(), tm.unwrap());
            assert!(rel(&tm, &tf) < 1e-9, "dim {d}: target {:e}", rel(&tm, &tf));
            assert!((lm - lf).abs() < 1e-8 * lf, "dim {d}: {lm} vs {lf}");
            let t = target_followers_opts(&f, &lp, &multigrid_only()).unwrap();
            assert!(rel(&t, &tf) < 1e-9);
            // lambda_min alone: the harmonic extension of a pseudo-random leader vector
            let l = lambda_min_bearing_ff_opts(&f, &multigrid_only()).unwrap();
            assert!((l - lf).abs() < 1e-8 * lf, "dim {d}: {l} vs {lf}");
            let lo_f = lambda_min_laplacian_ff_report(&f, &factor_only())
                .unwrap()
                .0;
            let (lo, rep) = lambda_min_laplacian_ff_report(&f, &multigrid_only()).unwrap();
            assert_eq!(rep.path, SolverPath::Multigrid);
            assert!((lo - lo_f).abs() < 1e-8 * lo_f, "dim {d}: {lo} vs {lo_f}");
        }
        // both ends of L_ff (plain Lanczos for lambda_max converges at this size)
        let f = crate::generators::lattice_2d(20, 15, 1.0)
            .unwrap()
            .formation()
            .unwrap();
        let (lo_f, hi_f) = laplacian_ff_extremes_opts(&f, &factor_only()).unwrap();
        let (lo_m, hi_m) = laplacian_ff_extremes_opts(&f, &multigrid_only()).unwrap();
        assert!((lo_m - lo_f).abs() < 1e-8 * lo_f, "{lo_m} vs {lo_f}");
        assert!((hi_m - hi_f).abs() < 1e-8 * hi_f, "{hi_m} vs {hi_f}");
    }

    #[test]
    fn lower_bounds_are_proven_where_a_factor_is_affordable_and_zero_beyond() {
        let g = crate::generators::lattice_2d(14, 11, 1.0).unwrap();
        let f = g.formation().unwrap();
        let truth_b = bearing_laplacian_dense(&f, Block::Followers, Block::Followers)
            .symmetric_eigenvalues()
            .min();
        let truth_l = laplacian_dense(&f, Block::Followers, Block::Followers)
            .symmetric_eigenvalues()
            .min();
        let est_b = lambda_min_bearing_ff_opts(&f, &factor_only()).unwrap();
        let est_l = lambda_min_laplacian_ff_report(&f, &factor_only())
            .unwrap()
            .0;
        let dense = SolverOptions::with_dense_limit(usize::MAX);
        for opts in [factor_only(), dense] {
            let b = bearing_ff_lower_bound(&f, est_b, &opts).unwrap();
            let l = laplacian_ff_lower_bound(&f, est_l, &opts).unwrap();
            for (x, truth) in [(b, truth_b), (l, truth_l)] {
                assert!(x.proven() && x.bound <= truth, "{x:?} {truth}");
                assert!(truth - x.bound <= 1e-8 * truth, "{x:?} {truth}");
            }
        }
        // the multigrid path affords no factor: nothing is proven, the bound is 0
        let b = bearing_ff_lower_bound(&f, est_b, &multigrid_only()).unwrap();
        let l = laplacian_ff_lower_bound(&f, est_l, &multigrid_only()).unwrap();
        for x in [b, l] {
            assert!(!x.proven() && x.bound == 0.0 && x.attempts == 0, "{x:?}");
        }
    }

    #[test]
    fn multigrid_path_refuses_singular_bff_and_names_the_free_motion() {
        // follower 2 slides along x (the coarsest level alone, factorised with a shift)
        let p = [0.0, 0.0, 0.0, 1.0, 1.0, 0.0];
        let f = Formation::from_positions(&p, 2, &[(0, 1), (2, 0)], &[0, 1]).unwrap();
        let lp = [0.0, 0.0, 0.0, 1.0];
        let msg = target_followers_opts(&f, &lp, &multigrid_only())
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("Assumption 1") && msg.contains("follower 2"),
            "{msg}"
        );
        // along x (the sign of either coordinate is the vector's)
        assert!(
            (msg.contains("(1.000, ") || msg.contains("(-1.000, ")) && msg.contains("0.000) "),
            "{msg}"
        );
        // one leader on a lattice of several levels: the scaling about it is free
        let g = crate::generators::lattice_2d(50, 50, 1.0).unwrap();
        let f0 = g.formation().unwrap();
        let f = Formation::new(f0.n(), 2, f0.edges(), f0.bearings(), &[0]).unwrap();
        let (lambda, t, rep) =
            lambda_min_and_target_report(&f, &[0.3, -0.2], &multigrid_only()).unwrap();
        assert_eq!(rep.path, SolverPath::Multigrid);
        assert!(rep.levels.len() >= 2, "{:?}", rep.levels);
        assert!(lambda.abs() <= singular_threshold(&f), "{lambda}");
        let err = t.unwrap_err();
        assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
        assert!(err.to_string().contains("can move along"), "{err}");
        let err = target_followers_opts(&f, &[0.3, -0.2], &multigrid_only()).unwrap_err();
        assert!(matches!(err, CoreError::AssumptionViolated { .. }), "{err}");
        assert!(
            lambda_min_bearing_ff_opts(&f, &multigrid_only())
                .unwrap()
                .abs()
                < 1e-9
        );
    }

    #[test]
    fn the_budget_chooses_the_factor_or_the_multigrid() {
        let g = crate::generators::lattice_2d(40, 30, 10.0).unwrap();
        let f = g.formation().unwrap();
        let lp: Vec<f64> = f
            .leaders()
            .iter()
            .flat_map(|&a| [g.positions[2 * a], g.positions[2 * a + 1]])
            .collect();
        let default = SolverOptions::with_dense_limit(0);
        let (_, _, rep) = lambda_min_and_target_report(&f, &lp, &default).unwrap();
        assert_eq!(rep.path, SolverPath::Factor);
        let entries = rep.predicted_factor_entries.unwrap();
        assert!(entries > 0 && entries * 8 < FACTOR_BUDGET_BYTES);
        // a budget just under the predicted factor
        let tight = SolverOptions {
            factor_budget_bytes: entries * 8 - 1,
            ..default
        };
        let (_, t, rep) = lambda_min_and_target_report(&f, &lp, &tight).unwrap();
        assert_eq!(rep.path, SolverPath::Multigrid);
        assert!(rep.lobpcg_iterations.is_some() && rep.pcg_iterations.len() == 2);
        t.unwrap();
        let exact = SolverOptions {
            factor_budget_bytes: entries * 8,
            ..default
        };
        let (_, _, rep) = lambda_min_and_target_report(&f, &lp, &exact).unwrap();
        assert_eq!(rep.path, SolverPath::Factor);
        let (_, rep) = lambda_min_laplacian_ff_report(&f, &default).unwrap();
        assert_eq!(rep.path, SolverPath::Factor);
        let (_, rep) = lambda_min_laplacian_ff_report(
            &f,
            &SolverOptions {
                factor_budget_bytes: 1,
                ..default
            },
        )
        .unwrap();
        assert_eq!(rep.path, SolverPath::Multigrid);
    }
}
