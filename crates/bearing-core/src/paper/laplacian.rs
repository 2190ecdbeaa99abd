//! The Laplacian and the bearing Laplacian (positive semidefinite convention) and their
//! leader/follower partitions.

use crate::error::Result;
use crate::memory::try_with_capacity;
use crate::paper::formation::Formation;
use bearing_linalg::amg::Csr;
use bearing_linalg::sparse::CsrMatrix;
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
/// `B_ij = -P(g*_ij)` for an edge, `B_ii = sum_j P(g*_ij)`. For the formations the core
/// builds itself (bounded sizes); a caller with a formation of any size uses
/// [`try_bearing_laplacian_triplets`].
pub fn bearing_laplacian_triplets(
    f: &Formation,
    rows: Block,
    cols: Block,
) -> Vec<(usize, usize, f64)> {
    try_bearing_laplacian_triplets(f, rows, cols).unwrap_or_else(|e| panic!("{e}"))
}

/// [`bearing_laplacian_triplets`] with the list reserved fallibly: `OutOfMemory` naming
/// `edges` when it cannot be had.
pub fn try_bearing_laplacian_triplets(
    f: &Formation,
    rows: Block,
    cols: Block,
) -> Result<Vec<(usize, usize, f64)>> {
    let d = f.dim();
    let mut out = try_with_capacity(4 * d * d * f.edges().len(), "edges")?;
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
    Ok(out)
}

/// Triplets of the `(rows, cols)` block of the graph Laplacian `L` (degree minus adjacency).
pub fn laplacian_triplets(f: &Formation, rows: Block, cols: Block) -> Vec<(usize, usize, f64)> {
    try_laplacian_triplets(f, rows, cols).unwrap_or_else(|e| panic!("{e}"))
}

/// [`laplacian_triplets`] with the list reserved fallibly.
pub fn try_laplacian_triplets(
    f: &Formation,
    rows: Block,
    cols: Block,
) -> Result<Vec<(usize, usize, f64)>> {
    let mut out = try_with_capacity(4 * f.edges().len(), "edges")?;
    for &(i, j) in f.edges() {
        for (a, b, v) in [(i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)] {
            if let (Some(r), Some(c)) = (slot(f, rows, a), slot(f, cols, b)) {
                out.push((r, c, v));
            }
        }
    }
    Ok(out)
}

/// The dense `(rows, cols)` block of the bearing Laplacian (`bearing = true`) or of the
/// Laplacian, row-major, as `(values, rows, cols)`: the triplets summed in their order, as
/// [`bearing_laplacian_dense`] and [`laplacian_dense`] do. Every buffer is reserved
/// fallibly and checked against the memory available, so a block of any formation is
/// either built or refused with `OutOfMemory` naming `n`.
pub fn try_dense_row_major(
    f: &Formation,
    rows: Block,
    cols: Block,
    bearing: bool,
) -> Result<(Vec<f64>, usize, usize)> {
    let d = if bearing { f.dim() } else { 1 };
    let (r, c) = (size(f, rows) * d, size(f, cols) * d);
    let n = r
        .checked_mul(c)
        .ok_or_else(|| crate::memory::out_of_memory("n", usize::MAX, None))?;
    let mut m = crate::memory::try_filled(n, 0.0, "n")?;
    let triplets = if bearing {
        try_bearing_laplacian_triplets(f, rows, cols)?
    } else {
        try_laplacian_triplets(f, rows, cols)?
    };
    for (i, j, v) in triplets {
        m[i * c + j] += v;
    }
    Ok((m, r, c))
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

/// The `(rows, cols)` block of the bearing Laplacian, dense (for the core's bounded sizes;
/// [`try_dense_row_major`] for any).
pub fn bearing_laplacian_dense(f: &Formation, rows: Block, cols: Block) -> DMatrix<f64> {
    let d = f.dim();
    let mut m = DMatrix::zeros(size(f, rows) * d, size(f, cols) * d);
    for (r, c, v) in bearing_laplacian_triplets(f, rows, cols) {
        m[(r, c)] += v;
    }
    m
}

/// The `(rows, cols)` block of the Laplacian, dense (for the core's bounded sizes).
pub fn laplacian_dense(f: &Formation, rows: Block, cols: Block) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(size(f, rows), size(f, cols));
    for (r, c, v) in laplacian_triplets(f, rows, cols) {
        m[(r, c)] += v;
    }
    m
}

/// Incident edges of every agent, CSR: agent `a` has `(neighbour, edge)` pairs
/// `ptr[a]..ptr[a + 1]` of `inc`, in edge order.
fn incidence(f: &Formation) -> (Vec<usize>, Vec<(u32, u32)>) {
    let mut ptr = vec![0usize; f.n() + 1];
    for &(i, j) in f.edges() {
        ptr[i + 1] += 1;
        ptr[j + 1] += 1;
    }
    for a in 0..f.n() {
        ptr[a + 1] += ptr[a];
    }
    let mut next = ptr.clone();
    let mut inc = vec![(0u32, 0u32); ptr[f.n()]];
    for (k, &(i, j)) in f.edges().iter().enumerate() {
        inc[next[i]] = (j as u32, k as u32);
        next[i] += 1;
        inc[next[j]] = (i as u32, k as u32);
        next[j] += 1;
    }
    (ptr, inc)
}

/// Followers a parallel task of the direct assembly handles.
const ASSEMBLY_CHUNK: usize = 2048;

/// One follower's block row of `B_ff` (or, for `d = 0`, of `L_ff`): the blocks it touches,
/// sorted by column slot, each with its `d x d` values and which of them are stored.
#[derive(Default)]
struct BlockRow {
    /// `(column slot, edge, diagonal?)` of every contribution.
    items: Vec<(u32, u32, bool)>,
    /// Column slot of each block.
    cols: Vec<u32>,
    /// `d x d` values of each block, row-major.
    vals: Vec<f64>,
    /// Whether each value is stored (some contribution to it is nonzero).
    stored: Vec<bool>,
}

impl BlockRow {
    /// Fills the block row of follower `slot` (agent `a`); `d` is the block size, `scalar`
    /// selects the graph Laplacian (blocks of one, `+-1` per edge).
    fn build(
        &mut self,
        f: &Formation,
        ptr: &[usize],
        inc: &[(u32, u32)],
        slot: usize,
        scalar: bool,
    ) {
        let d = if scalar { 1 } else { f.dim() };
        let a = f.followers()[slot];
        self.items.clear();
        for &(b, k) in &inc[ptr[a]..ptr[a + 1]] {
            self.items.push((slot as u32, k, true));
            if let Some(t) = f.follower_slot(b as usize) {
                self.items.push((t as u32, k, false));
            }
        }
        // stable: contributions to one block are summed in edge order
        self.items.sort_by_key(|x| x.0);
        self.cols.clear();
        self.vals.clear();
        self.stored.clear();
        for &(c, k, diag) in &self.items {
            if self.cols.last() != Some(&c) {
                self.cols.push(c);
                self.vals.resize(self.vals.len() + d * d, 0.0);
                self.stored.resize(self.stored.len() + d * d, false);
            }
            let base = self.vals.len() - d * d;
            let sign = if diag { 1.0 } else { -1.0 };
            if scalar {
                self.vals[base] += sign;
                self.stored[base] = true;
                continue;
            }
            let g = f.bearing(k as usize);
            for p in 0..d {
                for q in 0..d {
                    let proj = if p == q { 1.0 } else { 0.0 } - g[p] * g[q];
                    if proj != 0.0 {
                        self.vals[base + p * d + q] += sign * proj;
                        self.stored[base + p * d + q] = true;
                    }
                }
            }
        }
    }

    /// Stored entries of row `p` of the block row.
    fn row_len(&self, d: usize, p: usize) -> usize {
        (0..self.cols.len())
            .map(|b| {
                self.stored[b * d * d + p * d..b * d * d + (p + 1) * d]
                    .iter()
                    .filter(|&&s| s)
                    .count()
            })
            .sum()
    }

    /// Writes row `p` (columns ascending) into `idx`, `val`.
    fn write_row(&self, d: usize, p: usize, idx: &mut [u32], val: &mut [f64]) {
        let mut o = 0;
        for (b, &c) in self.cols.iter().enumerate() {
            for q in 0..d {
                let e = b * d * d + p * d + q;
                if self.stored[e] {
                    idx[o] = c * d as u32 + q as u32;
                    val[o] = self.vals[e];
                    o += 1;
                }
            }
        }
    }
}

/// `B_ff` (or `L_ff` when `scalar`) assembled row by row from the incidence lists: row
/// lengths, prefix sums, then each chunk of rows filled in place.
fn assemble_ff(f: &Formation, scalar: bool) -> Result<Csr> {
    use rayon::prelude::*;
    let d = if scalar { 1 } else { f.dim() };
    let nf = f.n_followers();
    let rows = nf * d;
    if rows > u32::MAX as usize {
        return Err(crate::error::CoreError::invalid(
            "n",
            format!("{rows} rows of the follower block exceed the u32 column indices"),
        ));
    }
    let (ptr, inc) = incidence(f);
    let chunks = nf.div_ceil(ASSEMBLY_CHUNK);
    let lens: Vec<Vec<usize>> = (0..chunks)
        .into_par_iter()
        .map_init(BlockRow::default, |br, c| {
            let (lo, hi) = (c * ASSEMBLY_CHUNK, ((c + 1) * ASSEMBLY_CHUNK).min(nf));
            let mut out = Vec::with_capacity((hi - lo) * d);
            for s in lo..hi {
                br.build(f, &ptr, &inc, s, scalar);
                out.extend((0..d).map(|p| br.row_len(d, p)));
            }
            out
        })
        .collect();
    let mut indptr = try_with_capacity(rows + 1, "n")?;
    indptr.push(0usize);
    for l in lens.iter().flatten() {
        indptr.push(indptr.last().unwrap() + l);
    }
    drop(lens);
    let nnz = indptr[rows];
    let mut indices = crate::memory::try_filled(nnz, 0u32, "edges")?;
    let mut values = crate::memory::try_filled(nnz, 0.0f64, "edges")?;
    let mut parts: Vec<(usize, &mut [u32], &mut [f64])> = Vec::with_capacity(chunks);
    let (mut ri, mut rv) = (indices.as_mut_slice(), values.as_mut_slice());
    for c in 0..chunks {
        let hi = ((c + 1) * ASSEMBLY_CHUNK).min(nf) * d;
        let len = indptr[hi] - indptr[c * ASSEMBLY_CHUNK * d];
        let (hi_i, lo_i) = std::mem::take(&mut ri).split_at_mut(len);
        let (hi_v, lo_v) = std::mem::take(&mut rv).split_at_mut(len);
        parts.push((c, hi_i, hi_v));
        ri = lo_i;
        rv = lo_v;
    }
    parts
        .into_par_iter()
        .for_each_init(BlockRow::default, |br, (c, idx, val)| {
            let (lo, hi) = (c * ASSEMBLY_CHUNK, ((c + 1) * ASSEMBLY_CHUNK).min(nf));
            let base = indptr[lo * d];
            for s in lo..hi {
                br.build(f, &ptr, &inc, s, scalar);
                for p in 0..d {
                    let r = s * d + p;
                    let (a, b) = (indptr[r] - base, indptr[r + 1] - base);
                    br.write_row(d, p, &mut idx[a..b], &mut val[a..b]);
                }
            }
        });
    Ok(Csr {
        nrows: rows,
        ncols: rows,
        indptr,
        indices,
        values,
    })
}

/// `B_ff` in the multigrid's `u32` CSR, assembled directly from the formation's edges (no
/// triplet list): the same pattern and values as
/// `bearing_laplacian_sparse(f, Block::Followers, Block::Followers)` (an entry is stored when
/// some edge contributes a nonzero to it), at a fraction of the peak memory.
pub fn bearing_laplacian_ff(f: &Formation) -> Csr {
    try_bearing_laplacian_ff(f).unwrap_or_else(|e| panic!("{e}"))
}

/// [`bearing_laplacian_ff`] with its arrays reserved fallibly (`OutOfMemory` naming `n` or
/// `edges`).
pub fn try_bearing_laplacian_ff(f: &Formation) -> Result<Csr> {
    assemble_ff(f, false)
}

/// `L_ff` in the multigrid's `u32` CSR, assembled directly (as [`bearing_laplacian_ff`]); the
/// same matrix as `laplacian_sparse(f, Block::Followers, Block::Followers)`.
pub fn laplacian_ff(f: &Formation) -> Csr {
    try_laplacian_ff(f).unwrap_or_else(|e| panic!("{e}"))
}

/// [`laplacian_ff`] with its arrays reserved fallibly.
pub fn try_laplacian_ff(f: &Formation) -> Result<Csr> {
    assemble_ff(f, true)
}

/// `-B_fl q_l`, the right-hand side of the target equation, from the edges between followers
/// and leaders (`q_l` row-major `n_l x d`): `sum_j P(g*_ij) q_j` over the leaders `j` of
/// follower `i`.
pub fn bearing_target_rhs(f: &Formation, leader_positions: &[f64]) -> Vec<f64> {
    let d = f.dim();
    let mut rhs = vec![0.0; f.n_followers() * d];
    for (k, &(i, j)) in f.edges().iter().enumerate() {
        let g = f.bearing(k);
        for (a, b) in [(i, j), (j, i)] {
            if let (Some(s), Some(l)) = (f.follower_slot(a), f.leader_slot(b)) {
                let q = &leader_positions[l * d..(l + 1) * d];
                let gq: f64 = g.iter().zip(q).map(|(x, y)| x * y).sum();
                for p in 0..d {
                    rhs[s * d + p] += q[p] - g[p] * gq;
                }
            }
        }
    }
    rhs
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

    /// Same rows, same columns in the same order, values equal to rounding.
    fn assert_same(direct: &Csr, reference: &CsrMatrix, what: &str) {
        assert_eq!(direct.nrows, reference.nrows, "{what}");
        assert_eq!(direct.ncols, reference.ncols, "{what}");
        assert_eq!(direct.indptr, reference.indptr, "{what}: row pointers");
        let cols: Vec<usize> = direct.indices.iter().map(|&c| c as usize).collect();
        assert_eq!(cols, reference.indices, "{what}: columns");
        for (k, (a, b)) in direct.values.iter().zip(&reference.values).enumerate() {
            assert!(
                (a - b).abs() <= 1e-14 * (1.0 + b.abs()),
                "{what}[{k}]: {a} vs {b}"
            );
        }
    }

    #[test]
    fn direct_assembly_matches_the_triplet_assembly() {
        use crate::generators::{default_radius, lattice_2d, lattice_3d, random_geometric};
        let mut cases: Vec<(String, Formation)> = vec![("triangle".into(), triangle_plus())];
        for (name, g) in [
            ("lattice 2-D", lattice_2d(13, 9, 10.0).unwrap()),
            ("lattice 3-D", lattice_3d(5, 4, 3, 1.0).unwrap()),
            (
                "random 2-D",
                random_geometric(300, 2, default_radius(300, 2), 3).unwrap(),
            ),
            (
                "random 3-D",
                random_geometric(200, 3, default_radius(200, 3), 4).unwrap(),
            ),
        ] {
            let f = g.formation().unwrap();
            // also with leaders inside the formation (every seventh agent)
            let inner: Vec<usize> = (0..f.n()).step_by(7).collect();
            let f2 = Formation::new(f.n(), f.dim(), f.edges(), f.bearings(), &inner).unwrap();
            cases.push((name.into(), f));
            cases.push((format!("{name}, inner leaders"), f2));
        }
        let mut zeros_skipped = false;
        for (name, f) in &cases {
            let bff = bearing_laplacian_sparse(f, Block::Followers, Block::Followers);
            let direct = bearing_laplacian_ff(f);
            assert_same(&direct, &bff, name);
            // axis-aligned bearings leave zeros out of a block (the lattices have them)
            let d = f.dim();
            let mut blocks: Vec<(usize, usize)> = (0..bff.nrows)
                .flat_map(|r| {
                    let cols = &bff.indices[bff.indptr[r]..bff.indptr[r + 1]];
                    cols.iter().map(move |&c| (r / d, c / d))
                })
                .collect();
            blocks.sort_unstable();
            blocks.dedup();
            zeros_skipped |= bff.nnz() < blocks.len() * d * d;
            assert_same(
                &laplacian_ff(f),
                &laplacian_sparse(f, Block::Followers, Block::Followers),
                &format!("{name} (L_ff)"),
            );
            let lp: Vec<f64> = (0..f.n_leaders() * d)
                .map(|k| (k as f64 * 0.7).sin())
                .collect();
            let bfl = bearing_laplacian_sparse(f, Block::Followers, Block::Leaders);
            let mut expect = vec![0.0; bfl.nrows];
            bfl.mul_vec(&lp, &mut expect);
            for (a, b) in bearing_target_rhs(f, &lp).iter().zip(&expect) {
                assert!(
                    (a + b).abs() <= 1e-13 * (1.0 + b.abs()),
                    "{name}: {a} vs {}",
                    -b
                );
            }
        }
        assert!(zeros_skipped);
    }
}
