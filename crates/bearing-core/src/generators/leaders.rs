//! Leader sets that satisfy Assumption 1: connectivity and the zero pivots of an envelope
//! Cholesky factorisation of `B_ff`.

use super::*;

/// Whether the envelope Cholesky of [`complete_leaders`] stays within [`VERIFY_FLOPS`] and
/// [`VERIFY_ENTRIES`] (estimated with every follower kept, an upper bound).
pub(super) fn completion_fits(
    n: usize,
    dim: usize,
    edges: &[(usize, usize)],
    leaders: &[usize],
) -> bool {
    let mut rank = vec![usize::MAX; n];
    let mut k = 0;
    for a in 0..n {
        if !leaders.contains(&a) {
            rank[a] = k;
            k += 1;
        }
    }
    // first[r]: the earliest follower coupled to follower r (itself if none earlier)
    let mut first: Vec<usize> = (0..k).collect();
    for &(i, j) in edges {
        let (ri, rj) = (rank[i], rank[j]);
        if ri != usize::MAX && rj != usize::MAX {
            let (lo, hi) = (ri.min(rj), ri.max(rj));
            first[hi] = first[hi].min(lo);
        }
    }
    let (mut flops, mut entries) = (0.0f64, 0usize);
    for (r, &f) in first.iter().enumerate() {
        for p in 0..dim {
            let len = (r - f) * dim + p + 1;
            flops += 0.5 * (len * len) as f64;
            entries += len;
        }
    }
    flops <= VERIFY_FLOPS && entries <= VERIFY_ENTRIES
}

/// The leaders of `f` plus every follower whose block of `B_ff` makes a zero pivot in the
/// Cholesky factorisation of `B_ff` (followers ascending, each follower's `d` rows at once,
/// envelope storage). A zero pivot at a row of follower `a` means a null vector of the block
/// of the followers kept so far; extended by zeros it is a null vector of `B_ff` (which is
/// positive semidefinite) that moves `a`, so `a` must become a leader, and its rows are
/// dropped. The factorisation of the kept followers then has only positive pivots: their
/// `B_ff` is positive definite.
pub(super) fn complete_leaders(f: &Formation) -> Vec<usize> {
    let (n, d) = (f.n(), f.dim());
    let adjacency = f.adjacency();
    let mut leader = vec![false; n];
    f.leaders().iter().for_each(|&l| leader[l] = true);
    let mut kept: Vec<Option<usize>> = vec![None; n];
    // row r of the factor: columns start[r]..=r, stored at offset[r]
    let (mut start, mut offset, mut values) = (Vec::new(), Vec::new(), Vec::<f64>::new());
    let mut row = Vec::new();
    let mut k = 0;
    let projector = |g: &[f64], p: usize, q: usize| f64::from(p == q) - g[p] * g[q];
    for a in 0..n {
        if leader[a] {
            continue;
        }
        let first = adjacency[a]
            .iter()
            .filter_map(|&(b, _)| kept[b])
            .min()
            .unwrap_or(k);
        let s = first * d;
        let mut diag = vec![0.0; d * d];
        for &(_, e) in &adjacency[a] {
            let g = f.bearing(e);
            for p in 0..d {
                for q in 0..d {
                    diag[p * d + q] += projector(g, p, q);
                }
            }
        }
        let scale = (0..d).map(|p| diag[p * d + p]).fold(0.0, f64::max);
        let (rows_before, values_before) = (start.len(), values.len());
        let mut independent = true;
        for p in 0..d {
            let r = k * d + p;
            row.clear();
            row.resize(r - s + 1, 0.0);
            for &(b, e) in &adjacency[a] {
                if let Some(kb) = kept[b] {
                    let g = f.bearing(e);
                    for q in 0..d {
                        row[kb * d + q - s] -= projector(g, p, q);
                    }
                }
            }
            for q in 0..=p {
                row[k * d + q - s] += diag[p * d + q];
            }
            let off = values.len();
            for c in s..r {
                let (sc, oc) = (start[c], offset[c]);
                let t0 = s.max(sc);
                let dot: f64 = values[off + t0 - s..off + c - s]
                    .iter()
                    .zip(&values[oc + t0 - sc..oc + c - sc])
                    .map(|(x, y)| x * y)
                    .sum();
                let l = (row[c - s] - dot) / values[oc + c - sc];
                values.push(l);
            }
            let pivot = row[r - s] - values[off..].iter().map(|x| x * x).sum::<f64>();
            if pivot.is_nan() || pivot <= PIVOT_TOLERANCE * scale {
                independent = false;
                break;
            }
            values.push(pivot.sqrt());
            start.push(s);
            offset.push(off);
        }
        if independent {
            kept[a] = Some(k);
            k += 1;
        } else {
            start.truncate(rows_before);
            offset.truncate(rows_before);
            values.truncate(values_before);
            leader[a] = true;
        }
    }
    (0..n).filter(|&a| leader[a]).collect()
}
