//! The linear programs of the realisability check: the largest least margin over the null
//! space, and the weighted L1 elastic program that finds a small set of conflicting edges.

use super::{dot, unit_random, MARGIN_TOLERANCE, SEED};
use crate::error::{CoreError, Result};
use bearing_linalg::lp::{minimise, LpOptions, LpOutcome};
use bearing_linalg::Rng;
use nalgebra::DMatrix;

/// Largest tableau (rows times columns) the programs below may build: three dense copies of
/// it are held, about 300 MB at this size.
pub(super) const LP_ENTRY_LIMIT: usize = 12_000_000;

pub(super) fn check_lp_size(rows: usize, columns: usize) -> Result<()> {
    if rows * columns > LP_ENTRY_LIMIT {
        return Err(CoreError::invalid(
            "formation",
            format!(
                "{rows} distinct edge functionals make a {rows} x {columns} linear program, \
                 beyond the {LP_ENTRY_LIMIT} entries of the dense realisability check"
            ),
        ));
    }
    Ok(())
}

/// A generic starting point `c0` with `|rows_e . c0| <= 1/2` for every row.
///
/// The programs below start from it rather than from `c = 0`: at 0 every row's constraint
/// is tight at once (the problem is homogeneous), the most degenerate start there is, while
/// a generic `c0` gives distinct positive slacks.
pub(super) fn generic_start(rows: &[Vec<f64>], k: usize) -> Vec<f64> {
    let mut rng = Rng::new(SEED ^ 0x57A7);
    let w = unit_random(&mut rng, k);
    let reach = rows.iter().map(|r| dot(r, &w).abs()).fold(0.0, f64::max);
    let scale = if reach > 0.0 { 0.5 / reach } else { 0.0 };
    w.iter().map(|x| x * scale).collect()
}

/// Solves `max t s.t. rows_e . c >= t, sum_e weight_e rows_e . c <= sum_e weight_e` over
/// free `c` and returns the margin recomputed from the optimal `c` (at most 1, since the
/// least functional is at most their weighted mean) and `c`.
///
/// The normalisation is a single row and invariant under rotations of the null-space basis,
/// so the margin is intrinsic: the best ratio of the least normalised edge length to the
/// mean one. It is 0 iff the open cone is empty (`c = 0` is always feasible with `t = 0`).
/// Posed for the simplex with `c = c0 + c'` (`c'` free), `t = w - 1` (`w >= 0`, harmless as
/// the optimum has `t >= 0`) and slacks: `-rows_e . c' + w + s_e = rows_e . c0 + 1 >= 1/2`,
/// `sum_e weight_e rows_e . c' + s_0 = W - sum_e weight_e rows_e . c0 >= W / 2`.
/// The slacks make a feasible start, no phase 1. (The dual would have only `k + 1` rows, but
/// its right-hand side `(1, 0, ..., 0)` makes it massively degenerate: flexible lattices
/// stalled it.)
pub(super) fn max_min_margin(
    rows: &[Vec<f64>],
    weights: &[f64],
    k: usize,
) -> Result<(f64, Vec<f64>)> {
    let m = rows.len();
    let columns = k + 1 + m + 1;
    check_lp_size(m + 1, columns)?;
    let c0 = generic_start(rows, k);
    let total: f64 = weights.iter().sum();
    let mut a = DMatrix::zeros(m + 1, columns);
    let mut b = vec![0.0; m + 1];
    b[m] = total;
    for (e, row) in rows.iter().enumerate() {
        for c in 0..k {
            a[(e, c)] = -row[c];
            a[(m, c)] += weights[e] * row[c];
        }
        a[(e, k)] = 1.0;
        a[(e, k + 1 + e)] = 1.0;
        b[e] = dot(row, &c0) + 1.0;
        b[m] -= weights[e] * dot(row, &c0);
    }
    a[(m, columns - 1)] = 1.0;
    let mut cost = vec![0.0; columns];
    cost[k] = -1.0;
    let mut lower = vec![0.0; columns];
    lower[..k].iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
    let upper = vec![f64::INFINITY; columns];
    match minimise(&cost, &a, &b, &lower, &upper, &LpOptions::default())? {
        LpOutcome::Optimal(s) => {
            let c: Vec<f64> = c0.iter().zip(&s.x[..k]).map(|(a, b)| a + b).collect();
            Ok((min_margin(rows, &c).min(1.0), c))
        }
        other => Err(CoreError::numerical(
            "realisability",
            format!("the margin program, feasible and bounded by construction, came out {other:?}"),
        )),
    }
}

/// `min_e rows_e . c`.
pub(super) fn min_margin(rows: &[Vec<f64>], c: &[f64]) -> f64 {
    rows.iter().map(|r| dot(r, c)).fold(f64::INFINITY, f64::min)
}

/// The weighted L1 elastic program `min sum_e weight_e v_e s.t. rows_e . c + v_e >= 1,
/// v >= 0` over free `c`, from `c = c0 + c'`: `rows_e . c' + v_e - s_e = 1 - rows_e . c0`.
/// Either `v_e` or `s_e` (after the row's sign flip) starts basic, so no phase 1; the
/// objective is bounded below by 0. Minimising the total violation tends to leave few edges
/// violated (the L1 proxy for the fewest; the weights count the edges sharing a functional),
/// and those are the candidates.
pub(super) fn elastic(rows: &[Vec<f64>], weights: &[f64], k: usize) -> Result<Vec<f64>> {
    let m = rows.len();
    let columns = k + 2 * m;
    check_lp_size(m, columns)?;
    let c0 = generic_start(rows, k);
    let mut a = DMatrix::zeros(m, columns);
    let mut b = vec![0.0; m];
    for (e, row) in rows.iter().enumerate() {
        for c in 0..k {
            a[(e, c)] = row[c];
        }
        a[(e, k + e)] = 1.0;
        a[(e, k + m + e)] = -1.0;
        b[e] = 1.0 - dot(row, &c0);
    }
    let mut cost = vec![0.0; columns];
    cost[k..k + m].copy_from_slice(weights);
    let mut lower = vec![0.0; columns];
    lower[..k].iter_mut().for_each(|x| *x = f64::NEG_INFINITY);
    let upper = vec![f64::INFINITY; columns];
    match minimise(&cost, &a, &b, &lower, &upper, &LpOptions::default())? {
        LpOutcome::Optimal(s) => Ok(c0.iter().zip(&s.x[..k]).map(|(a, b)| a + b).collect()),
        other => Err(CoreError::numerical(
            "realisability",
            format!(
                "the elastic program, feasible and bounded by construction, came out {other:?}"
            ),
        )),
    }
}

/// An inclusion-minimal set of rows whose removal leaves the others strictly satisfiable,
/// with a configuration `c` meeting all the others.
///
/// Candidates are the rows the elastic program leaves at `<= 0`; each is then put back (the
/// least violated first) if the margin program still finds the enlarged set satisfiable.
/// A row kept out failed with a smaller set than the final one, so it fails with the final
/// set too: the result is minimal, and in any `c` meeting the others these rows are `<= 0`.
pub(super) fn removal_set(
    rows: &[Vec<f64>],
    weights: &[f64],
    k: usize,
) -> Result<(Vec<usize>, Vec<f64>)> {
    let mut best = elastic(rows, weights, k)?;
    let values: Vec<f64> = rows.iter().map(|r| dot(r, &best)).collect();
    let mut candidates: Vec<usize> = (0..rows.len())
        .filter(|&e| values[e] <= MARGIN_TOLERANCE)
        .collect();
    candidates.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    let mut removed = vec![false; rows.len()];
    candidates.iter().for_each(|&e| removed[e] = true);
    for &e in &candidates {
        removed[e] = false;
        let kept: Vec<usize> = (0..rows.len()).filter(|&r| !removed[r]).collect();
        let kept_rows: Vec<Vec<f64>> = kept.iter().map(|&r| rows[r].clone()).collect();
        let kept_weights: Vec<f64> = kept.iter().map(|&r| weights[r]).collect();
        let (t, c) = max_min_margin(&kept_rows, &kept_weights, k)?;
        if t > MARGIN_TOLERANCE {
            best = c;
        } else {
            removed[e] = true;
        }
    }
    let out = (0..rows.len()).filter(|&e| removed[e]).collect();
    Ok((out, best))
}
