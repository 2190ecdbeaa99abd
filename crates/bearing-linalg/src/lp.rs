//! A small dense simplex method (two phases, bounded and free variables, Bland's rule
//! against cycling) for the realisability check's linear programs.
//!
//! Dense tableau, `rows x (columns + artificials)`: meant for programs with up to a few
//! thousand rows, not for large sparse ones.

use crate::error::{LinalgError, Result};
use nalgebra::{DMatrix, DVector};

mod tableau;
use tableau::Tableau;

/// How the entering variable is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PivotRule {
    /// Bland's rule: the lowest-index improving variable enters and ratio ties leave by
    /// lowest index. Never cycles, but may take many pivots.
    Bland,
    /// Dantzig's rule as in textbooks: the most improving reduced cost enters, ratio ties
    /// leave by lowest index. Usually fewer pivots, but it can cycle on degenerate programs
    /// (then the iteration bound stops it with an error). Kept for comparison and tests.
    Dantzig,
    /// Dantzig's rule, ratio ties broken by the largest pivot element (numerically stable),
    /// until [`DEGENERATE_STREAK`] consecutive degenerate pivots, then Bland's rule until a
    /// pivot makes progress: the speed of the first, the termination of the second.
    DantzigThenBland,
}

/// Consecutive degenerate pivots after which [`PivotRule::DantzigThenBland`] switches to
/// Bland's rule. Cycles seen in practice are short (Beale's and Chvatal's have length 6).
pub const DEGENERATE_STREAK: usize = 30;

/// Options of [`minimise`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LpOptions {
    /// The pivoting rule.
    pub rule: PivotRule,
    /// Bound on the pivots (and bound flips) of both phases together; `None` means
    /// `50 * (rows + columns) + 1000`. Reaching it is a [`LinalgError::Numerical`] error, so a
    /// cycling or stalling run stops instead of hanging.
    pub max_iterations: Option<usize>,
}

impl Default for LpOptions {
    fn default() -> Self {
        LpOptions {
            rule: PivotRule::DantzigThenBland,
            max_iterations: None,
        }
    }
}

/// An optimal basic solution.
#[derive(Debug, Clone, PartialEq)]
pub struct LpSolution {
    /// The optimal point.
    pub x: Vec<f64>,
    /// `cost . x` at the optimum.
    pub objective: f64,
    /// Multipliers `pi` of the equality rows: the reduced cost `cost_j - a_j . pi` is `>= 0`
    /// for a variable at its lower bound, `<= 0` at its upper bound and 0 for a basic or free
    /// one, so that `b . pi` plus the bound terms equals the objective (strong duality).
    pub duals: Vec<f64>,
    /// Pivots and bound flips taken over both phases.
    pub iterations: usize,
}

/// What the simplex method found.
#[derive(Debug, Clone, PartialEq)]
pub enum LpOutcome {
    /// An optimum.
    Optimal(LpSolution),
    /// No point satisfies the constraints.
    Infeasible,
    /// The objective is unbounded below on the feasible set.
    Unbounded,
}

/// Smallest pivot element accepted, relative to the largest entry of the constraint matrix.
const PIVOT_TOLERANCE: f64 = 1e-9;
/// Reduced costs within this (relative to the largest cost) count as zero.
const COST_TOLERANCE: f64 = 1e-9;
/// A phase-1 optimum within this (relative to the largest right-hand side) counts as
/// feasible.
const FEASIBILITY_TOLERANCE: f64 = 1e-9;
/// Ratios this close (relative) are a tie.
const TIE_TOLERANCE: f64 = 1e-12;
/// Pivots between refactorisations (at least; `max(this, rows)` in fact, since one costs
/// about as much as `rows` pivots): the tableau is then recomputed from the original data
/// and the basis, so that rounding does not accumulate over long degenerate runs.
const REFACTOR_PERIOD: usize = 50;

/// How an original variable maps to a canonical one `y`, which is in `[0, U]` or free.
#[derive(Debug, Clone, Copy)]
enum Canonical {
    /// `x = lower + y`, `0 <= y <= upper - lower`.
    Shifted(f64),
    /// `x = upper - y`, `y >= 0` (no finite lower bound).
    Reflected(f64),
    /// `x = y`, unbounded both ways.
    Free,
}

/// Minimises `cost . x` subject to `A x = b` and `lower_j <= x_j <= upper_j`, where a bound
/// may be infinite (`-inf` lower, `+inf` upper; both infinite makes the variable free).
///
/// Variables are shifted or reflected onto `[0, U]`, free ones kept free, and bounds are
/// handled implicitly (no extra rows). Phase 1 minimises the sum of artificial variables,
/// one per row that has no ready-made basic column (a column whose only non-zero is in that
/// row, with the sign of its right-hand side, and which can take the row's value within its
/// bound): slack-form programs need no phase 1.
pub fn minimise(
    cost: &[f64],
    a: &DMatrix<f64>,
    b: &[f64],
    lower: &[f64],
    upper: &[f64],
    options: &LpOptions,
) -> Result<LpOutcome> {
    let (m, n) = a.shape();
    for (name, len, want) in [
        ("b", b.len(), m),
        ("cost", cost.len(), n),
        ("lower", lower.len(), n),
        ("upper", upper.len(), n),
    ] {
        if len != want {
            return Err(LinalgError::invalid(
                name,
                format!("{len} values for a {m} x {n} constraint matrix; expected {want}"),
            ));
        }
    }
    if let Some(j) = cost.iter().position(|c| !c.is_finite()) {
        return Err(LinalgError::invalid(format!("cost[{j}]"), "not finite"));
    }
    if let Some(r) = b.iter().position(|v| !v.is_finite()) {
        return Err(LinalgError::invalid(format!("b[{r}]"), "not finite"));
    }
    if let Some(k) = a.iter().position(|v| !v.is_finite()) {
        return Err(LinalgError::invalid(
            format!("a[{}, {}]", k % m, k / m),
            "not finite",
        ));
    }
    for j in 0..n {
        let (l, u) = (lower[j], upper[j]);
        if l.is_nan() || u.is_nan() || l == f64::INFINITY || u == f64::NEG_INFINITY || l > u {
            return Err(LinalgError::invalid(
                format!("bounds[{j}]"),
                format!("[{l}, {u}]; expected lower <= upper, lower < +inf, upper > -inf"),
            ));
        }
    }
    let kinds: Vec<Canonical> = (0..n)
        .map(|j| match (lower[j].is_finite(), upper[j].is_finite()) {
            (true, _) => Canonical::Shifted(lower[j]),
            (false, true) => Canonical::Reflected(upper[j]),
            (false, false) => Canonical::Free,
        })
        .collect();
    let mut ca = a.clone();
    let mut cb = DVector::from_column_slice(b);
    let mut ccost = cost.to_vec();
    let mut cupper = vec![f64::INFINITY; n];
    let mut free = vec![false; n];
    for (j, kind) in kinds.iter().enumerate() {
        match *kind {
            Canonical::Shifted(l) => {
                cb -= ca.column(j) * l;
                cupper[j] = upper[j] - l;
            }
            Canonical::Reflected(u) => {
                cb -= ca.column(j) * u;
                ca.column_mut(j).neg_mut();
                ccost[j] = -ccost[j];
            }
            Canonical::Free => free[j] = true,
        }
    }
    let max_iterations = options.max_iterations.unwrap_or(50 * (m + n) + 1000);
    let mut tableau = Tableau::new(
        &ca,
        cb.as_slice(),
        &cupper,
        &free,
        options.rule,
        max_iterations,
    );
    let w = tableau.w;
    if w > n {
        let phase_one: Vec<f64> = (0..w).map(|j| if j >= n { 1.0 } else { 0.0 }).collect();
        if !tableau.run(&phase_one)? {
            // Unreachable: phase 1 is bounded below by 0.
            return Err(LinalgError::numerical(
                "simplex",
                "phase 1 reported an unbounded sum of artificials",
            ));
        }
        let b_scale = cb.iter().fold(1.0f64, |s, v| s.max(v.abs()));
        let residual: f64 = (0..m)
            .filter(|&r| tableau.basis[r] >= n)
            .map(|r| tableau.beta[r])
            .sum();
        if residual > FEASIBILITY_TOLERANCE * b_scale {
            return Ok(LpOutcome::Infeasible);
        }
    }
    // Artificials are fixed at zero from now on; a basic one left at zero (a redundant row)
    // just stays there.
    tableau.fix_artificials();
    let mut full_cost = ccost;
    full_cost.resize(w, 0.0);
    if !tableau.run(&full_cost)? {
        return Ok(LpOutcome::Unbounded);
    }
    let y = tableau.values();
    let x: Vec<f64> = kinds
        .iter()
        .zip(&y)
        .map(|(kind, y)| match *kind {
            Canonical::Shifted(l) => l + y,
            Canonical::Reflected(u) => u - y,
            Canonical::Free => *y,
        })
        .collect();
    let objective = cost.iter().zip(&x).map(|(c, v)| c * v).sum();
    // Reflection negates a column and its cost alike, so the row multipliers carry over.
    let duals = tableau.duals(&full_cost)?;
    Ok(LpOutcome::Optimal(LpSolution {
        x,
        objective,
        duals,
        iterations: tableau.iterations,
    }))
}

/// Maximises `cost . x` subject to `A x <= b`, `x >= 0` (slacks added, then [`minimise`]).
/// The duals returned are the usual non-negative multipliers `y` of the inequality rows:
/// `A^T y >= cost` and `b . y` equals the maximum.
pub fn maximise_inequality(
    cost: &[f64],
    a: &DMatrix<f64>,
    b: &[f64],
    options: &LpOptions,
) -> Result<LpOutcome> {
    let (m, n) = a.shape();
    let mut with_slacks = DMatrix::zeros(m, n + m);
    with_slacks.view_mut((0, 0), (m, n)).copy_from(a);
    for r in 0..m {
        with_slacks[(r, n + r)] = 1.0;
    }
    let mut negated: Vec<f64> = cost.iter().map(|c| -c).collect();
    if negated.len() == n {
        negated.resize(n + m, 0.0);
    }
    let lower = vec![0.0; n + m];
    let upper = vec![f64::INFINITY; n + m];
    Ok(
        match minimise(&negated, &with_slacks, b, &lower, &upper, options)? {
            LpOutcome::Optimal(mut s) => {
                s.x.truncate(n);
                s.objective = -s.objective;
                s.duals.iter_mut().for_each(|y| *y = -*y);
                LpOutcome::Optimal(s)
            }
            other => other,
        },
    )
}

#[cfg(test)]
mod tests;
