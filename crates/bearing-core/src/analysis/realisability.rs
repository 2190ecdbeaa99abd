//! Whether a formation's bearings can be met exactly by distinct positions, and if not, why.
//!
//! Every configuration that meets the bearings up to sign solves `B q = 0` (`B` the bearing
//! Laplacian: `B q = 0` iff `P(g*_ij)(q_i - q_j) = 0` on every edge), so it is `q = N c` for
//! an orthonormal basis `N` (`nd x k`) of the null space of `B`. On that space each edge's
//! signed length is linear, `t_e(c) = g*_e . (q_i - q_j) = a_e . c`, and the question splits
//! in two:
//!
//! - **Forced coincidences.** Agents `i`, `j` coincide in every such configuration iff the
//!   block rows `N_i` and `N_j` are equal.
//! - **Orientation.** Every bearing is met with the right direction iff the open cone
//!   `{c : a_e . c > 0 for all e}` is non-empty, decided by the linear program
//!   `max t s.t. a_e . c >= t |a_e|, sum_e a_e . c / |a_e| <= m` (positive optimum iff
//!   non-empty; by Gordan's alternative it is 0 iff some non-negative, non-zero combination
//!   of the `a_e` vanishes, and the edges of such a combination conflict).
//!
//! Why the two answer the question: if the cone is non-empty it is open in `R^k`. For a pair
//! not forced together, `N_i - N_j != 0`, so `{c : N_i c = N_j c}` is a proper subspace of
//! `R^k`; finitely many proper subspaces cannot cover a non-empty open set (each is closed
//! with empty interior, or: each has measure zero). So a generic point of the cone separates
//! every pair that is not forced together, and the bearings are realisable with distinct
//! positions iff the cone is non-empty and no pair is forced together. The witness is such a
//! point: the linear program's optimum plus a random perturbation small enough to keep every
//! `a_e . c` positive.

use crate::error::{CoreError, Result};
use crate::paper::formation::Formation;
use crate::paper::laplacian::{bearing_laplacian_dense, Block};
use bearing_linalg::Rng;
use nalgebra::{DMatrix, SymmetricEigen};

mod margins;
use margins::{max_min_margin, min_margin, removal_set};

/// Largest `n * dim` the dense check accepts: its symmetric eigen-decomposition grows with the
/// cube of this order in time and its square in memory.
pub const DENSE_LIMIT: usize = 3000;

/// Eigenvalues of `B` at most this times `lambda_max(B)` span the null space. Rounding puts
/// null eigenvalues near `1e-16 lambda_max`; the smallest genuine ones of a long chain or
/// lattice with `nd <= DENSE_LIMIT` are above `1e-7 lambda_max`.
pub const NULL_SPACE_TOLERANCE: f64 = 1e-9;

/// Agents `i`, `j` are forced together when `|N_i - N_j|_F` (`N` orthonormal, so entries are
/// at most 1) is at most this. A genuine separation `delta` in a formation of size `R` gives
/// `|N_i - N_j|` of about `delta / (R sqrt(n))`, so this merges agents closer than about
/// `1e-8 sqrt(n)` of the formation's size, far below anything a user means as distinct.
pub const COINCIDENCE_TOLERANCE: f64 = 1e-8;

/// The orientation margin (see [`Realisability::margin`]) must exceed this for the bearings
/// to count as met with the right direction; a conflicting set gives exactly 0 up to rounding.
pub const MARGIN_TOLERANCE: f64 = 1e-9;

/// Random perturbations tried for a witness in which every pair is distinct. One suffices
/// with probability one; the rest guard against an unlucky draw.
const WITNESS_ATTEMPTS: usize = 8;

/// Pairs closer than this times the witness's largest distance from its centroid count as
/// equal. Far below what [`COINCIDENCE_TOLERANCE`] lets through, so that a pair the
/// null-space test separates is separated here too.
const DISTINCT_TOLERANCE: f64 = 1e-12;

/// A witness whose bearings miss `g*` by more than this (Euclidean norm) is a numerical
/// failure, reported as an error rather than returned.
const WITNESS_BEARING_TOLERANCE: f64 = 1e-6;

/// Seed of the generator behind the perturbations, so that results are reproducible.
const SEED: u64 = 0x5EED_0B5E;

/// The answer of [`realisability`].
#[derive(Debug, Clone, PartialEq)]
pub struct Realisability {
    /// A configuration with every pair of agents distinct meets every bearing exactly,
    /// direction included.
    pub realisable: bool,
    /// Dimension of `{q : B q = 0}`: `d + 1` (translations and scaling) for an
    /// infinitesimally bearing-rigid formation, more for a flexible one.
    pub null_space_dim: usize,
    /// Groups (each of size >= 2, ascending, ordered by their first agent) of agents that
    /// coincide in every configuration meeting the bearings up to sign.
    pub coincident_groups: Vec<Vec<usize>>,
    /// Edge indices (ascending) whose bearing cannot be met: the edges inside a coincident
    /// group (forced to zero length), and, when no configuration meets every other edge with
    /// the right direction, an inclusion-minimal set of edges whose removal lets the rest be
    /// met; in the best configuration found these are reversed or of zero length and every
    /// other edge is met. Such a set is not unique in general; it is found by an L1 elastic
    /// program (which favours few violated edges) and pruned edge by edge.
    pub unmet_edges: Vec<usize>,
    /// The orientation margin, in `[0, 1]`, over the edges outside coincident groups: the
    /// largest ratio, over configurations meeting the bearings up to sign, of the least
    /// normalised signed edge length `t_e / |a_e|` to the mean one (`|a_e|` the norm of edge
    /// `e`'s length as a functional on the null space, so that every edge weighs alike).
    /// Positive iff those edges can all be met with the right direction, else exactly 0; 1
    /// when all of them can have equal normalised lengths (every rigid formation without a
    /// conflict). Intrinsic: it does not depend on the null-space basis.
    pub margin: f64,
    /// When realisable: a witness configuration, `n x dim` row-major, with its centroid at
    /// the origin and its least pairwise distance 1.
    pub witness: Option<Vec<f64>>,
}

/// Decides whether the bearings of `f` can be met exactly by a configuration with every pair
/// of agents distinct, and explains a failure (agents forced together, edges that cannot be
/// met with the right direction). Dense: refuses `n * dim > DENSE_LIMIT`.
pub fn realisability(f: &Formation) -> Result<Realisability> {
    let (n, d) = (f.n(), f.dim());
    if n * d > DENSE_LIMIT {
        return Err(CoreError::invalid(
            "formation",
            format!(
                "n * dim = {n} * {d} = {} exceeds {DENSE_LIMIT}, the limit of the dense \
                 realisability check; expected a formation with n * dim <= {DENSE_LIMIT}",
                n * d
            ),
        ));
    }
    let null = null_space(f)?;
    let k = null.ncols();
    let mut groups = UnionFind::new(n);
    for (i, j) in coincident_pairs(&null, n, d) {
        groups.union(i, j);
    }
    // Edge functionals a_e = g*_e^T (N_i - N_j). On the null space P(g*_e)(N_i - N_j) = 0, so
    // |a_e| = |N_i - N_j| up to rounding and a vanishing a_e is a forced coincidence too.
    let mut functionals = Vec::with_capacity(f.edges().len());
    for (e, &(i, j)) in f.edges().iter().enumerate() {
        let g = f.bearing(e);
        let a: Vec<f64> = (0..k)
            .map(|col| {
                (0..d)
                    .map(|p| g[p] * (null[(i * d + p, col)] - null[(j * d + p, col)]))
                    .sum()
            })
            .collect();
        if norm(&a) <= COINCIDENCE_TOLERANCE {
            groups.union(i, j);
        }
        functionals.push(a);
    }
    let (rows, members) = live_functionals(f, &groups, &functionals);
    let weights: Vec<f64> = members.iter().map(|m| m.len() as f64).collect();
    let (mut margin, mut best) = if rows.is_empty() {
        (0.0, vec![0.0; k])
    } else {
        max_min_margin(&rows, &weights, k)?
    };
    let mut reversed = Vec::new();
    if margin <= MARGIN_TOLERANCE && !rows.is_empty() {
        let (removed, c) = removal_set(&rows, &weights, k)?;
        if removed.is_empty() {
            // The elastic program met every edge after all: take its configuration (its
            // least value relative to its weighted mean, as the margin is defined).
            let mean = rows
                .iter()
                .zip(&weights)
                .map(|(r, w)| w * dot(r, &c))
                .sum::<f64>()
                / weights.iter().sum::<f64>();
            margin = (min_margin(&rows, &c) / mean).min(1.0);
            best = c;
        }
        reversed = removed
            .iter()
            .flat_map(|&r| members[r].iter().copied())
            .collect();
    }
    let oriented = margin > MARGIN_TOLERANCE;
    let mut witness = None;
    if oriented && groups.groups().is_empty() {
        match separated_witness(f, &null, &rows, &best)? {
            Ok(w) => witness = Some(w),
            Err(pairs) => {
                // Numerically inseparable although the null-space test let them through:
                // treat them as forced together (the safe side).
                for (i, j) in pairs {
                    groups.union(i, j);
                }
            }
        }
    }
    let coincident_groups = groups.groups();
    let mut unmet_edges: Vec<usize> = f
        .edges()
        .iter()
        .enumerate()
        .filter(|(_, &(i, j))| groups.find(i) == groups.find(j))
        .map(|(e, _)| e)
        .chain(reversed)
        .collect();
    unmet_edges.sort_unstable();
    unmet_edges.dedup();
    Ok(Realisability {
        realisable: witness.is_some(),
        null_space_dim: k,
        coincident_groups,
        unmet_edges,
        // Below the tolerance the optimum is 0 up to rounding; report it as 0.
        margin: if oriented { margin.min(1.0) } else { 0.0 },
        witness,
    })
}

/// Orthonormal basis (`nd x k`, columns in eigenvalue index order) of the null space of the
/// dense bearing Laplacian.
fn null_space(f: &Formation) -> Result<DMatrix<f64>> {
    let b = bearing_laplacian_dense(f, Block::All, Block::All);
    let size = b.nrows();
    let sweeps = 100 * size + 1000;
    let eig = SymmetricEigen::try_new(b, f64::EPSILON, sweeps).ok_or_else(|| {
        CoreError::numerical(
            "realisability",
            format!(
                "the eigen-decomposition of the {size} x {size} bearing Laplacian did not \
                 converge within {sweeps} QR sweeps (the iteration bound)"
            ),
        )
    })?;
    let lambda_max = eig.eigenvalues.amax();
    let threshold = NULL_SPACE_TOLERANCE * lambda_max;
    let columns: Vec<usize> = (0..size)
        .filter(|&c| eig.eigenvalues[c] <= threshold)
        .collect();
    // Translations are always in the null space; fewer than d vectors means the
    // decomposition went wrong.
    if columns.len() < f.dim() {
        return Err(CoreError::numerical(
            "realisability",
            format!(
                "the bearing Laplacian has {} null eigenvalues (below {threshold:.3e}); \
                 expected at least d = {} (translations)",
                columns.len(),
                f.dim()
            ),
        ));
    }
    Ok(DMatrix::from_fn(size, columns.len(), |r, c| {
        eig.eigenvectors[(r, columns[c])]
    }))
}

/// Pairs `(i, j)`, `i < j`, with `|N_i - N_j|_F <= COINCIDENCE_TOLERANCE`.
///
/// Sorting the agents by a random projection `N_i w` (`|w| = 1`, so `|N_i w - N_j w| <=
/// |N_i - N_j|_F`) and comparing only neighbours within the tolerance finds them all in
/// `O(n log n)` plus the candidates, instead of `n^2 / 2` full comparisons.
fn coincident_pairs(null: &DMatrix<f64>, n: usize, d: usize) -> Vec<(usize, usize)> {
    let k = null.ncols();
    let mut rng = Rng::new(SEED);
    let w = unit_random(&mut rng, k);
    let key: Vec<f64> = (0..n)
        .map(|i| (0..k).map(|c| null[(i * d, c)] * w[c]).sum())
        .collect();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| key[a].total_cmp(&key[b]).then(a.cmp(&b)));
    let mut pairs = Vec::new();
    for (pos, &a) in order.iter().enumerate() {
        for &b in &order[pos + 1..] {
            if key[b] - key[a] > COINCIDENCE_TOLERANCE {
                break;
            }
            let distance: f64 = (0..d)
                .flat_map(|p| (0..k).map(move |c| (p, c)))
                .map(|(p, c)| (null[(a * d + p, c)] - null[(b * d + p, c)]).powi(2))
                .sum::<f64>()
                .sqrt();
            if distance <= COINCIDENCE_TOLERANCE {
                pairs.push((a.min(b), a.max(b)));
            }
        }
    }
    pairs
}

/// The distinct unit-normalised functionals of the edges whose endpoints are not forced
/// together, each with the edges that share it.
///
/// Normalising makes the margin and the elastic program weigh every edge alike, whatever
/// its length in the null-space basis. Merging equal functionals (equal up to rounding at
/// 1e-9) matters: in a rigid formation every edge has the same one, in a lattice whole rows
/// of edges do, and the duplicates would only make the programs degenerate. Edges sharing a
/// functional have proportional lengths in every configuration, so they are met or unmet
/// together.
fn live_functionals(
    f: &Formation,
    groups: &UnionFind,
    functionals: &[Vec<f64>],
) -> (Vec<Vec<f64>>, Vec<Vec<usize>>) {
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut members: Vec<Vec<usize>> = Vec::new();
    let mut index = std::collections::HashMap::new();
    for (e, &(i, j)) in f.edges().iter().enumerate() {
        if groups.find(i) == groups.find(j) {
            continue;
        }
        let a = &functionals[e];
        let s = 1.0 / norm(a);
        let row: Vec<f64> = a.iter().map(|x| x * s).collect();
        let key: Vec<i64> = row.iter().map(|x| (x * 1e9).round() as i64).collect();
        let slot = *index.entry(key).or_insert_with(|| {
            rows.push(row);
            members.push(Vec::new());
            rows.len() - 1
        });
        members[slot].push(e);
    }
    (rows, members)
}

/// A witness `q = N (c + eps w)` with every pair distinct, normalised (centroid 0, least
/// pairwise distance 1), or the pairs no perturbation separated.
///
/// With `floor = min_e rows_e . c > 0`, `eps = (floor / 2) / max_e |rows_e . w|` keeps every
/// `rows_e . (c + eps w) >= floor / 2 > 0`, so the perturbed point stays inside the cone and
/// meets every bearing with the right direction; a random `w` makes it generic (see the
/// module comment).
#[allow(clippy::type_complexity)]
fn separated_witness(
    f: &Formation,
    null: &DMatrix<f64>,
    rows: &[Vec<f64>],
    c: &[f64],
) -> Result<std::result::Result<Vec<f64>, Vec<(usize, usize)>>> {
    let (n, d, k) = (f.n(), f.dim(), null.ncols());
    let floor = min_margin(rows, c);
    let mut rng = Rng::new(SEED ^ 0xA5A5);
    let mut best: Option<(f64, Vec<f64>)> = None;
    for _ in 0..WITNESS_ATTEMPTS {
        let w = unit_random(&mut rng, k);
        let reach = rows.iter().map(|r| dot(r, &w).abs()).fold(0.0, f64::max);
        let eps = if reach > 0.0 {
            (0.5 * floor / reach).min(1.0)
        } else {
            1.0
        };
        let point: Vec<f64> = c.iter().zip(&w).map(|(ci, wi)| ci + eps * wi).collect();
        let mut q: Vec<f64> = (0..n * d)
            .map(|r| (0..k).map(|col| null[(r, col)] * point[col]).sum())
            .collect();
        for p in 0..d {
            let mean = (0..n).map(|i| q[i * d + p]).sum::<f64>() / n as f64;
            (0..n).for_each(|i| q[i * d + p] -= mean);
        }
        let radius = (0..n)
            .map(|i| norm(&q[i * d..(i + 1) * d]))
            .fold(0.0, f64::max);
        let closest = closest_pair(&q, n, d);
        let ratio = if radius > 0.0 { closest / radius } else { 0.0 };
        if best.as_ref().is_none_or(|(r, _)| ratio > *r) {
            best = Some((ratio, q));
        }
        if ratio > DISTINCT_TOLERANCE {
            break;
        }
    }
    let (ratio, mut q) = best.expect("at least one attempt");
    if ratio <= DISTINCT_TOLERANCE {
        let radius = (0..n)
            .map(|i| norm(&q[i * d..(i + 1) * d]))
            .fold(0.0, f64::max);
        let mut pairs = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                if distance(&q, d, i, j) <= DISTINCT_TOLERANCE * radius {
                    pairs.push((i, j));
                }
            }
        }
        return Ok(Err(pairs));
    }
    let closest = closest_pair(&q, n, d);
    q.iter_mut().for_each(|x| *x /= closest);
    // The witness must meet every bearing; anything else is a numerical failure.
    for (e, &(i, j)) in f.edges().iter().enumerate() {
        let length = distance(&q, d, i, j);
        let g = f.bearing(e);
        let miss = (0..d)
            .map(|p| ((q[i * d + p] - q[j * d + p]) / length - g[p]).powi(2))
            .sum::<f64>()
            .sqrt();
        if miss.is_nan() || miss > WITNESS_BEARING_TOLERANCE {
            return Err(CoreError::numerical(
                "realisability",
                format!(
                    "the witness misses the bearing of edges[{e}] ({i}, {j}) by {miss:.3e}; \
                     the null space of the bearing Laplacian is too ill-conditioned"
                ),
            ));
        }
    }
    Ok(Ok(q))
}

/// Least pairwise distance (`n^2 / 2` comparisons; `n` is at most `DENSE_LIMIT / 2` here).
fn closest_pair(q: &[f64], n: usize, d: usize) -> f64 {
    (0..n)
        .flat_map(|i| (i + 1..n).map(move |j| (i, j)))
        .map(|(i, j)| distance(q, d, i, j))
        .fold(f64::INFINITY, f64::min)
}

fn distance(q: &[f64], d: usize, i: usize, j: usize) -> f64 {
    (0..d)
        .map(|p| (q[i * d + p] - q[j * d + p]).powi(2))
        .sum::<f64>()
        .sqrt()
}

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// A random unit vector of length `k` (uniform entries, normalised: generic is all we need).
pub(super) fn unit_random(rng: &mut Rng, k: usize) -> Vec<f64> {
    let mut w = rng.vec(k, 1.0);
    let s = norm(&w);
    if s > 0.0 {
        w.iter_mut().for_each(|x| *x /= s);
    } else {
        w[0] = 1.0;
    }
    w
}

/// Disjoint sets of agents. The smaller root wins a union, so roots are first members; no
/// path compression, which sets of at most `DENSE_LIMIT / 2` agents do not need.
struct UnionFind {
    parent: Vec<usize>,
}

impl UnionFind {
    fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
        }
    }

    fn find(&self, mut a: usize) -> usize {
        while self.parent[a] != a {
            a = self.parent[a];
        }
        a
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        // The smaller index becomes the root, so roots are the groups' first members.
        if ra != rb {
            self.parent[ra.max(rb)] = ra.min(rb);
        }
    }

    /// Groups of size >= 2, each ascending, ordered by first member.
    fn groups(&self) -> Vec<Vec<usize>> {
        let n = self.parent.len();
        let mut members = vec![Vec::new(); n];
        for a in 0..n {
            members[self.find(a)].push(a);
        }
        members.into_iter().filter(|g| g.len() >= 2).collect()
    }
}

#[cfg(test)]
mod tests;
