//! Smoothed-aggregation algebraic multigrid (Vanek, Mandel, Brezina 1996) for the large
//! symmetric positive definite systems of the set-up (`B_ff`, `L_ff` of 10^6 agents, whose
//! Cholesky factor would not fit the memory budget), used as the preconditioner of conjugate
//! gradients ([`pcg`]) and of LOBPCG for `lambda_min` ([`lobpcg`]).
//!
//! Set-up, level by level until at most [`AmgOptions::coarse_size`] unknowns remain:
//! strength of connection between *nodes* (the `d` coordinates of an agent on the finest
//! level, the coarse unknowns of one aggregate below), greedy aggregation, the tentative
//! prolongator from the near-null-space candidates by one QR factorisation per aggregate,
//! damped-Jacobi smoothing of it with `omega = 4 / (3 rho(D^{-1} A))`, and the Galerkin
//! operator `P^T A P`. The coarsest level is factorised by sparse Cholesky.
//!
//! The V-cycle smooths with Chebyshev polynomials in `D^{-1} A` (parallel, and symmetric:
//! the same polynomial before and after the coarse correction), so it is a symmetric
//! positive definite preconditioner.

pub mod aggregate;
pub mod csr;
pub mod jacobi;
pub mod lobpcg;
pub mod pcg;
pub mod prolong;
pub mod smoother;

pub use csr::Csr;
pub use lobpcg::{lobpcg_smallest, LobpcgOptions};
pub use pcg::{pcg, PcgOptions, PcgReport};

use crate::cholesky::{FactorError, SparseCholesky};
use crate::error::{LinalgError, Result};
use aggregate::Nodes;
use smoother::{Chebyshev, Scratch};

/// Parameters of the set-up and of the V-cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AmgOptions {
    /// Strength threshold of the finest level, halved on each coarser one (Vanek et al.).
    pub strength: f64,
    /// A level of at most this many unknowns is the coarsest (sparse Cholesky).
    pub coarse_size: usize,
    /// Most levels, the coarsest included.
    pub max_levels: usize,
    /// Degree of the Chebyshev smoother (products with `A` before and after the coarse
    /// correction, each).
    pub degree: usize,
    /// The smoother damps `[hi / ratio, hi]` of the spectrum of `D^{-1} A`.
    pub chebyshev_ratio: f64,
    /// Lanczos steps estimating `rho(D^{-1} A)` on each level.
    pub lanczos_steps: usize,
    /// Safety factor on the Lanczos estimate of `rho(D^{-1} A)` (it approaches from below)
    /// for the smoother's upper end.
    pub rho_safety: f64,
    /// Seed of the random start vectors.
    pub seed: u64,
}

impl Default for AmgOptions {
    fn default() -> Self {
        AmgOptions {
            strength: 0.08,
            coarse_size: 3000,
            max_levels: 12,
            degree: 2,
            chebyshev_ratio: 30.0,
            lanczos_steps: 20,
            rho_safety: 1.1,
            seed: 0x5a4d_3c2b,
        }
    }
}

/// One level above the coarsest.
#[derive(Debug)]
struct Level {
    a: Csr,
    dinv: jacobi::BlockDiag,
    smoother: Chebyshev,
    p: Csr,
    /// The Lanczos estimate of `rho(D^{-1} A)`.
    est: f64,
    /// The aggregates of the level's nodes, CSR `(ptr, nodes)`.
    aggregates: (Vec<usize>, Vec<u32>),
}

/// Size of one level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelInfo {
    /// Unknowns.
    pub rows: usize,
    /// Nodes (agents on the finest level, aggregates below).
    pub nodes: usize,
    /// Stored entries of the operator.
    pub nnz: usize,
    /// Stored entries of the prolongator to the next coarser level (0 on the coarsest).
    pub p_nnz: usize,
    /// The smoother's `rho(D^{-1} A)` bound (0 on the coarsest).
    pub rho: f64,
}

/// A smoothed-aggregation hierarchy; it owns the finest operator.
#[derive(Debug)]
pub struct Hierarchy {
    levels: Vec<Level>,
    coarsest: Csr,
    chol: SparseCholesky,
    /// Shift added to the coarsest operator to factorise it (0 unless it is singular).
    coarsest_shift: f64,
    info: Vec<LevelInfo>,
    norm_inf: f64,
    /// Unknowns of a finest-level node.
    block: usize,
}

/// What [`Hierarchy::rebuild`] keeps of a hierarchy.
struct Reuse {
    aggregates: Vec<(Vec<usize>, Vec<u32>)>,
    dinv: jacobi::BlockDiag,
    est: f64,
}

/// Vectors of one level of the V-cycle.
#[derive(Debug)]
struct LevelWork {
    b: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    scratch: Scratch,
    parts: Vec<f64>,
}

/// Scratch of the V-cycle (allocate once with [`Hierarchy::workspace`], reuse).
#[derive(Debug)]
pub struct Workspace {
    levels: Vec<LevelWork>,
}

/// The `d` translations `1 (x) e_k` of `nodes` points in `R^d` (coordinates of a point
/// adjacent): the near-null space of a bearing Laplacian, with the scaling.
pub fn translations(nodes: usize, d: usize) -> Vec<Vec<f64>> {
    (0..d)
        .map(|k| {
            (0..nodes * d)
                .map(|i| if i % d == k { 1.0 } else { 0.0 })
                .collect()
        })
        .collect()
}

/// Factorises the coarsest operator, shifted by `1e-12 |A|`, `1e-10 |A|`, ... if it is
/// singular (a singular fine matrix: the V-cycle then stays positive definite, and LOBPCG
/// finds the zero eigenvalue).
fn factor_coarsest(a: &Csr) -> Result<(SparseCholesky, f64)> {
    let csr = a.to_csr();
    let scale = a.norm_inf().max(f64::MIN_POSITIVE);
    let mut shift = 0.0;
    for attempt in 0..5 {
        let m = if shift > 0.0 {
            crate::eigen::shift(&csr, shift)
        } else {
            csr.clone()
        };
        match SparseCholesky::new(&m, 1) {
            Ok(c) => return Ok((c, shift)),
            Err(FactorError::NotPositiveDefinite) => shift = scale * 1e-12 * 100f64.powi(attempt),
            Err(FactorError::Other(e)) => {
                return Err(LinalgError::numerical("AMG coarsest level", e));
            }
        }
    }
    Err(LinalgError::numerical(
        "AMG coarsest level",
        format!("the coarsest operator does not factorise even shifted by {shift:.3e}"),
    ))
}

impl Hierarchy {
    /// The hierarchy of the SPD (or positive semidefinite) matrix `a`, whose unknowns come in
    /// nodes of `block` consecutive ones, for the near-null-space `candidates` (each of
    /// length `a.nrows`; translations and similar vectors that `a` nearly annihilates).
    pub fn new(a: Csr, block: usize, candidates: &[Vec<f64>], opts: &AmgOptions) -> Result<Self> {
        Self::build(a, block, candidates, opts, None)
    }

    /// A hierarchy of the same matrix for other `candidates` on the aggregates of this one
    /// (the strength of connection and the aggregation are not redone, and the finest
    /// level's block diagonal and `rho(D^{-1} A)` estimate are kept): for a candidate found
    /// with this hierarchy's help, such as an approximate solution.
    pub fn rebuild(self, candidates: &[Vec<f64>], opts: &AmgOptions) -> Result<Self> {
        let Hierarchy {
            levels,
            coarsest,
            chol,
            block,
            ..
        } = self;
        let mut levels = levels.into_iter();
        let Some(first) = levels.next() else {
            drop(chol);
            return Self::build(coarsest, block, candidates, opts, None);
        };
        // everything but the finest operator, its block diagonal and the aggregates goes
        // before the new levels are built
        drop((chol, coarsest));
        let Level {
            a,
            dinv,
            est,
            aggregates: first_aggregates,
            p,
            ..
        } = first;
        drop(p);
        let mut aggregates = vec![first_aggregates];
        aggregates.extend(levels.map(|l| l.aggregates));
        let reuse = Reuse {
            aggregates,
            dinv,
            est,
        };
        Self::build(a, block, candidates, opts, Some(reuse))
    }

    fn build(
        a: Csr,
        block: usize,
        candidates: &[Vec<f64>],
        opts: &AmgOptions,
        reuse: Option<Reuse>,
    ) -> Result<Self> {
        let n = a.nrows;
        if a.ncols != n {
            return Err(LinalgError::invalid("AMG matrix", "not square"));
        }
        if block == 0 || n % block != 0 {
            return Err(LinalgError::invalid(
                "AMG block",
                format!("{block} does not divide the {n} unknowns"),
            ));
        }
        if candidates.is_empty() || candidates.iter().any(|c| c.len() != n) {
            return Err(LinalgError::invalid(
                "AMG candidates",
                format!("expected at least one vector of length {n}"),
            ));
        }
        let k = candidates.len();
        let mut cand: Vec<f64> = (0..n)
            .flat_map(|i| candidates.iter().map(move |c| c[i]))
            .collect();
        let norm_inf = a.norm_inf();
        let mut nodes = Nodes::uniform(n, block);
        let mut levels = Vec::new();
        let mut info = Vec::new();
        let mut a = a;
        let mut theta = opts.strength;
        let (mut reused_aggregates, mut finest) = match reuse {
            Some(r) => (Some(r.aggregates.into_iter()), Some((r.dinv, r.est))),
            None => (None, None),
        };
        while a.nrows > opts.coarse_size && levels.len() + 1 < opts.max_levels {
            let (agg_ptr, agg_nodes) = match reused_aggregates.as_mut() {
                Some(it) => match it.next() {
                    Some(x) => x,
                    None => break,
                },
                None => {
                    let (sp, sa) = aggregate::strength(&a, &nodes, theta);
                    let (agg, count) = aggregate::aggregate(&sp, &sa);
                    drop((sp, sa));
                    if count == 0 || count == nodes.len() {
                        break;
                    }
                    aggregate::members(&agg, count)
                }
            };
            let tent = prolong::tentative(&nodes, &agg_ptr, &agg_nodes, &cand, k);
            if tent.p.ncols as f64 > 0.9 * a.nrows as f64 {
                break;
            }
            let (dinv, est) = match finest.take() {
                Some(x) => x,
                None => {
                    let dinv = jacobi::BlockDiag::new(&a, &nodes);
                    let est = prolong::spectral_radius(&a, &dinv, opts.lanczos_steps, opts.seed);
                    (dinv, est)
                }
            };
            let omega = 4.0 / (3.0 * est);
            let p = prolong::smooth(&a, &dinv, &tent, omega);
            let ac = prolong::galerkin(&a, &p, &nodes, &tent.coarse, &agg_ptr, &agg_nodes);
            let hi = opts.rho_safety * est;
            info.push(LevelInfo {
                rows: a.nrows,
                nodes: nodes.len(),
                nnz: a.nnz(),
                p_nnz: p.nnz(),
                rho: hi,
            });
            levels.push(Level {
                smoother: Chebyshev {
                    lo: hi / opts.chebyshev_ratio,
                    hi,
                    degree: opts.degree.max(1),
                },
                dinv,
                p,
                a,
                est,
                aggregates: (agg_ptr, agg_nodes),
            });
            cand = tent.candidates;
            nodes = tent.coarse;
            a = ac;
            theta *= 0.5;
        }
        let (chol, coarsest_shift) = factor_coarsest(&a)?;
        info.push(LevelInfo {
            rows: a.nrows,
            nodes: nodes.len(),
            nnz: a.nnz(),
            p_nnz: 0,
            rho: 0.0,
        });
        Ok(Hierarchy {
            levels,
            coarsest: a,
            chol,
            coarsest_shift,
            info,
            norm_inf,
            block,
        })
    }

    /// The finest operator.
    pub fn matrix(&self) -> &Csr {
        self.levels.first().map_or(&self.coarsest, |l| &l.a)
    }

    /// The finest operator, giving up the rest of the hierarchy.
    pub fn into_matrix(self) -> Csr {
        match self.levels.into_iter().next() {
            Some(l) => l.a,
            None => self.coarsest,
        }
    }

    /// `|A|_inf` of the finest operator.
    pub fn norm_inf(&self) -> f64 {
        self.norm_inf
    }

    /// Sizes of the levels, finest first.
    pub fn levels(&self) -> &[LevelInfo] {
        &self.info
    }

    /// Operator complexity: stored entries of all levels' operators over the finest one's.
    pub fn operator_complexity(&self) -> f64 {
        let total: usize = self.info.iter().map(|l| l.nnz).sum();
        total as f64 / self.info[0].nnz.max(1) as f64
    }

    /// Bytes of the hierarchy (operators, prolongators, diagonals, the coarsest factor).
    pub fn bytes(&self) -> usize {
        self.levels
            .iter()
            .map(|l| l.a.bytes() + l.p.bytes() + l.dinv.bytes())
            .sum::<usize>()
            + self.coarsest.bytes()
            + 8 * self.chol.factor_entries()
    }

    /// Shift the coarsest operator needed to factorise (0 for a positive definite matrix).
    pub fn coarsest_shift(&self) -> f64 {
        self.coarsest_shift
    }

    /// Scratch for [`Hierarchy::vcycle`].
    pub fn workspace(&self) -> Workspace {
        let mut levels: Vec<LevelWork> = self
            .levels
            .iter()
            .map(|l| LevelWork {
                b: Vec::new(),
                x: Vec::new(),
                r: vec![0.0; l.a.nrows],
                scratch: Scratch::new(l.a.nrows),
                parts: Vec::new(),
            })
            .collect();
        // the right-hand side and solution of level l + 1 live in level l + 1's record
        for (l, w) in levels.iter_mut().enumerate().skip(1) {
            w.b = vec![0.0; self.levels[l].a.nrows];
            w.x = vec![0.0; self.levels[l].a.nrows];
        }
        levels.push(LevelWork {
            b: vec![0.0; self.coarsest.nrows],
            x: vec![0.0; self.coarsest.nrows],
            r: Vec::new(),
            scratch: Scratch::new(0),
            parts: Vec::new(),
        });
        Workspace { levels }
    }

    /// `x = M^{-1} b`, one V-cycle from a zero guess.
    pub fn vcycle(&self, b: &[f64], x: &mut [f64], ws: &mut Workspace) {
        self.cycle(0, Some((b, x)), &mut ws.levels);
    }

    /// The cycle from level `l` down; `ws[0]` is level `l`'s record.
    fn cycle(&self, l: usize, io: Option<(&[f64], &mut [f64])>, ws: &mut [LevelWork]) {
        let (here, below) = ws.split_at_mut(1);
        let w = &mut here[0];
        let (b, x): (&[f64], &mut [f64]) = match io {
            Some((b, x)) => (b, x),
            None => (&w.b, &mut w.x),
        };
        if l == self.levels.len() {
            x.copy_from_slice(b);
            self.chol.solve_in_place(x);
            return;
        }
        let lev = &self.levels[l];
        lev.smoother
            .pre(&lev.a, &lev.dinv, b, x, &mut w.r, &mut w.scratch);
        lev.p
            .mul_vec_transposed(&w.r, &mut below[0].b, &mut w.parts);
        self.cycle(l + 1, None, below);
        // x += P x_c
        lev.p.mul_vec_add(&below[0].x, x);
        lev.smoother
            .post(&lev.a, &lev.dinv, b, x, &mut w.r, &mut w.scratch);
    }
}

#[cfg(test)]
mod tests;
