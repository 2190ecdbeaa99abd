//! The Laplacian and the bearing Laplacian (positive semidefinite convention) and their
//! leader/follower partitions.

use crate::formation::Formation;
use crate::sparse::CsrMatrix;
use nalgebra::DMatrix;

/// Which rows or columns of a partitioned matrix: all agents (user order), followers only or
/// leaders only (each ascending).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Block {
    /// Every agent, in the user's numbering.
    All,
    /// Followers, ascending.
    Followers,
    /// Leaders, ascending.
    Leaders,
}

fn slot(f: &Formation, block: Block, agent: usize) -> Option<usize> {
    match block {
        Block::All => Some(agent),
        Block::Followers => f.follower_slot(agent),
        Block::Leaders => f.leader_slot(agent),
    }
}

fn size(f: &Formation, block: Block) -> usize {
    match block {
        Block::All => f.n(),
        Block::Followers => f.n_followers(),
        Block::Leaders => f.n_leaders(),
    }
}

/// Triplets of the `(rows, cols)` block of the bearing Laplacian `B`:
/// `B_ij = -P(g*_ij)` for an edge, `B_ii = sum_j P(g*_ij)`.
pub fn bearing_laplacian_triplets(
    f: &Formation,
    rows: Block,
    cols: Block,
) -> Vec<(usize, usize, f64)> {
    let d = f.dim();
    let mut out = Vec::with_capacity(f.edges().len() * 4 * d * d);
    for (k, &(i, j)) in f.edges().iter().enumerate() {
        let g = f.bearing(k);
        for (a, b, sign) in [(i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)] {
            if let (Some(r), Some(c)) = (slot(f, rows, a), slot(f, cols, b)) {
                for p in 0..d {
                    for q in 0..d {
                        let proj = if p == q { 1.0 } else { 0.0 } - g[p] * g[q];
                        if proj != 0.0 {
                            out.push((r * d + p, c * d + q, sign * proj));
                        }
                    }
                }
            }
        }
    }
    out
}

/// Triplets of the `(rows, cols)` block of the graph Laplacian `L` (degree minus adjacency).
pub fn laplacian_triplets(f: &Formation, rows: Block, cols: Block) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::with_capacity(f.edges().len() * 4);
    for &(i, j) in f.edges() {
        for (a, b, v) in [(i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)] {
            if let (Some(r), Some(c)) = (slot(f, rows, a), slot(f, cols, b)) {
                out.push((r, c, v));
            }
        }
    }
    out
}

/// The `(rows, cols)` block of the bearing Laplacian as a sparse matrix.
pub fn bearing_laplacian_sparse(f: &Formation, rows: Block, cols: Block) -> CsrMatrix {
    let d = f.dim();
    CsrMatrix::from_triplets(
        size(f, rows) * d,
        size(f, cols) * d,
        &bearing_laplacian_triplets(f, rows, cols),
    )
}

/// The `(rows, cols)` block of the Laplacian as a sparse matrix.
pub fn laplacian_sparse(f: &Formation, rows: Block, cols: Block) -> CsrMatrix {
    CsrMatrix::from_triplets(
        size(f, rows),
        size(f, cols),
        &laplacian_triplets(f, rows, cols),
    )
}

/// The `(rows, cols)` block of the bearing Laplacian, dense.
pub fn bearing_laplacian_dense(f: &Formation, rows: Block, cols: Block) -> DMatrix<f64> {
    let d = f.dim();
    let mut m = DMatrix::zeros(size(f, rows) * d, size(f, cols) * d);
    for (r, c, v) in bearing_laplacian_triplets(f, rows, cols) {
        m[(r, c)] += v;
    }
    m
}

/// The `(rows, cols)` block of the Laplacian, dense.
pub fn laplacian_dense(f: &Formation, rows: Block, cols: Block) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(size(f, rows), size(f, cols));
    for (r, c, v) in laplacian_triplets(f, rows, cols) {
        m[(r, c)] += v;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle_plus() -> Formation {
        let p = [0.0, 0.0, 2.0, 0.0, 1.0, 1.5, 1.0, -1.0];
        Formation::from_positions(&p, 2, &[(0, 1), (1, 2), (2, 0), (3, 0), (3, 1)], &[1, 3])
            .unwrap()
    }

    #[test]
    fn bearing_laplacian_is_psd_with_translations_and_scaling_in_kernel() {
        let f = triangle_plus();
        let b = bearing_laplacian_dense(&f, Block::All, Block::All);
        assert!((&b - b.transpose()).amax() < 1e-15);
        let eig = b.clone().symmetric_eigen();
        assert!(eig.eigenvalues.min() > -1e-12);
        // B (1 (x) v) = 0 for any translation v, and B p = 0 for the nominal configuration.
        let ones_x = DMatrix::from_fn(8, 1, |r, _| if r % 2 == 0 { 1.0 } else { 0.0 });
        assert!((&b * ones_x).amax() < 1e-14);
        let p = DMatrix::from_column_slice(8, 1, &[0.0, 0.0, 2.0, 0.0, 1.0, 1.5, 1.0, -1.0]);
        assert!((&b * p).amax() < 1e-14);
    }

    #[test]
    fn partitions_match_the_full_matrix() {
        let f = triangle_plus();
        let b = bearing_laplacian_dense(&f, Block::All, Block::All);
        let bff = bearing_laplacian_dense(&f, Block::Followers, Block::Followers);
        let bfl = bearing_laplacian_dense(&f, Block::Followers, Block::Leaders);
        // followers are agents 0 and 2, leaders 1 and 3
        for (fr, ar) in [(0, 0), (1, 2)] {
            for (fc, ac) in [(0, 0), (1, 2)] {
                let blk = b.view((ar * 2, ac * 2), (2, 2));
                assert_eq!(bff.view((fr * 2, fc * 2), (2, 2)), blk);
            }
            for (lc, ac) in [(0, 1), (1, 3)] {
                assert_eq!(
                    bfl.view((fr * 2, lc * 2), (2, 2)),
                    b.view((ar * 2, ac * 2), (2, 2))
                );
            }
        }
        let l = laplacian_dense(&f, Block::All, Block::All);
        assert_eq!(l.row_sum().amax(), 0.0);
        assert_eq!(l[(0, 0)], 3.0);
        let sp = bearing_laplacian_sparse(&f, Block::Followers, Block::Leaders);
        assert_eq!(sp.to_dense(), bfl);
    }
}
