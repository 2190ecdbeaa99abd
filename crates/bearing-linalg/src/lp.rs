//! A small dense simplex method (two phases, bounded and free variables, Bland's rule
//! against cycling) for the realisability check's linear programs.
//!
//! Dense tableau, `rows x (columns + artificials)`: meant for programs with up to a few
//! thousand rows, not for large sparse ones.

use crate::error::{LinalgError, Result};
use nalgebra::{DMatrix, DVector};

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

/// The dense tableau `B^{-1} [S A | E]` (`S` the row signs that make `b >= 0`, `E` the
/// artificial columns of the rows that need one), with the values of the basic variables kept
/// apart (with bounded variables they are not `B^{-1} b`).
struct Tableau {
    m: usize,
    n: usize,
    /// Columns: `n` structural, then one per artificial.
    w: usize,
    /// The starting tableau `[S A | E]`, row-major `m x w`, kept for refactorisation.
    original: Vec<f64>,
    /// Its right-hand side `S b >= 0`.
    rhs: Vec<f64>,
    /// `m x w`, row-major: row `r` at `r * w..`.
    t: Vec<f64>,
    /// Value of the basic variable of each row.
    beta: Vec<f64>,
    basis: Vec<usize>,
    is_basic: Vec<bool>,
    /// Non-basic at its upper bound (else at 0; a free non-basic variable is at 0).
    at_upper: Vec<bool>,
    upper: Vec<f64>,
    free: Vec<bool>,
    /// Sign each row was multiplied by so that its right-hand side is `>= 0`.
    sign: Vec<f64>,
    reduced: Vec<f64>,
    pivot_tolerance: f64,
    rule: PivotRule,
    max_iterations: usize,
    iterations: usize,
    pivots_since_refactor: usize,
}

impl Tableau {
    /// Each row starts from a slack-like column where there is one, else from a new
    /// artificial column, so no tableau space goes to artificials a program does not need.
    fn new(
        a: &DMatrix<f64>,
        b: &[f64],
        upper: &[f64],
        free: &[bool],
        rule: PivotRule,
        max_iterations: usize,
    ) -> Self {
        let (m, n) = a.shape();
        let sign: Vec<f64> = b
            .iter()
            .map(|v| if *v < 0.0 { -1.0 } else { 1.0 })
            .collect();
        let rhs: Vec<f64> = b.iter().zip(&sign).map(|(v, s)| v * s).collect();
        let mut crash: Vec<Option<(usize, f64)>> = vec![None; m];
        for j in 0..n {
            let mut nonzero = (0..m).filter(|&r| a[(r, j)] != 0.0);
            let (Some(r), None) = (nonzero.next(), nonzero.next()) else {
                continue;
            };
            let v = sign[r] * a[(r, j)];
            if crash[r].is_none() && !free[j] && v > 0.0 && rhs[r] / v <= upper[j] {
                crash[r] = Some((j, v));
            }
        }
        let artificial_rows: Vec<usize> = (0..m).filter(|&r| crash[r].is_none()).collect();
        let w = n + artificial_rows.len();
        let mut original = vec![0.0; m * w];
        for r in 0..m {
            for j in 0..n {
                original[r * w + j] = sign[r] * a[(r, j)];
            }
        }
        let mut basis = vec![0; m];
        let mut is_basic = vec![false; w];
        for (k, &r) in artificial_rows.iter().enumerate() {
            original[r * w + n + k] = 1.0;
            basis[r] = n + k;
            is_basic[n + k] = true;
        }
        let mut t = original.clone();
        let mut beta = rhs.clone();
        for r in 0..m {
            if let Some((j, v)) = crash[r] {
                let inv = 1.0 / v;
                t[r * w..(r + 1) * w].iter_mut().for_each(|x| *x *= inv);
                t[r * w + j] = 1.0;
                beta[r] *= inv;
                basis[r] = j;
                is_basic[j] = true;
            }
        }
        let a_scale = a.amax();
        Tableau {
            m,
            n,
            w,
            original,
            rhs,
            t,
            beta,
            basis,
            is_basic,
            at_upper: vec![false; w],
            // Artificials are free to grow in phase 1 only (see fix_artificials).
            upper: upper
                .iter()
                .copied()
                .chain(std::iter::repeat_n(f64::INFINITY, w - n))
                .collect(),
            free: free
                .iter()
                .copied()
                .chain(std::iter::repeat_n(false, w - n))
                .collect(),
            sign,
            reduced: vec![0.0; w],
            pivot_tolerance: PIVOT_TOLERANCE * if a_scale > 0.0 { a_scale } else { 1.0 },
            rule,
            max_iterations,
            iterations: 0,
            pivots_since_refactor: 0,
        }
    }

    /// Row multipliers `pi` of the original rows: `B^T pi_S = cost_B` for the sign-flipped
    /// rows, then `pi = S pi_S`.
    fn duals(&self, cost: &[f64]) -> Result<Vec<f64>> {
        let (m, w) = (self.m, self.w);
        let basis_t = DMatrix::from_fn(m, m, |c, r| self.original[r * w + self.basis[c]]);
        let cost_b = DVector::from_iterator(m, self.basis.iter().map(|&j| cost[j]));
        let pi = basis_t.lu().solve(&cost_b).ok_or_else(|| {
            LinalgError::numerical("simplex", "the optimal basis is singular; no duals")
        })?;
        Ok((0..m).map(|r| pi[r] * self.sign[r]).collect())
    }

    fn fix_artificials(&mut self) {
        for j in self.n..self.w {
            self.upper[j] = 0.0;
        }
        for r in 0..self.m {
            if self.basis[r] >= self.n {
                self.beta[r] = self.beta[r].max(0.0);
            }
        }
    }

    /// Values of the (canonical) structural variables.
    fn values(&self) -> Vec<f64> {
        let mut x: Vec<f64> = (0..self.n)
            .map(|j| if self.at_upper[j] { self.upper[j] } else { 0.0 })
            .collect();
        for r in 0..self.m {
            let j = self.basis[r];
            if j < self.n {
                x[j] = if self.free[j] {
                    self.beta[r]
                } else {
                    self.beta[r].clamp(0.0, self.upper[j])
                };
            }
        }
        x
    }

    /// How fast moving non-basic `j` off its bound lowers the objective (`<= 0`: it does
    /// not). Fixed variables (`upper == 0`, e.g. artificials in phase 2) never move.
    fn gain(&self, j: usize) -> f64 {
        if self.is_basic[j] || (self.upper[j] == 0.0 && !self.free[j]) {
            0.0
        } else if self.free[j] {
            self.reduced[j].abs()
        } else if self.at_upper[j] {
            self.reduced[j]
        } else {
            -self.reduced[j]
        }
    }

    /// Recomputes the tableau, the basic values and the reduced costs from the original data
    /// and the current basis (`B^{-1}` by LU), discarding accumulated rounding.
    fn refactor(&mut self, cost: &[f64]) -> Result<()> {
        let (m, w) = (self.m, self.w);
        let basis_matrix = DMatrix::from_fn(m, m, |r, c| self.original[r * w + self.basis[c]]);
        let original = DMatrix::from_row_slice(m, w, &self.original);
        let lu = basis_matrix.lu();
        let singular = || {
            LinalgError::numerical(
                "simplex",
                "the basis became singular; refactorisation failed",
            )
        };
        let solved = lu.solve(&original).ok_or_else(singular)?;
        let mut rhs = DVector::from_column_slice(&self.rhs);
        for j in 0..w {
            if !self.is_basic[j] && self.at_upper[j] {
                for r in 0..m {
                    rhs[r] -= self.upper[j] * self.original[r * w + j];
                }
            }
        }
        let beta = lu.solve(&rhs).ok_or_else(singular)?;
        for r in 0..m {
            for j in 0..w {
                self.t[r * w + j] = solved[(r, j)];
            }
            self.t[r * w + self.basis[r]] = 1.0;
            self.beta[r] = beta[r];
        }
        self.price(cost);
        self.pivots_since_refactor = 0;
        Ok(())
    }

    /// Reduced costs `cost_j - cost_B . T_j` from scratch.
    fn price(&mut self, cost: &[f64]) {
        let (m, w) = (self.m, self.w);
        for j in 0..w {
            let mut d = cost[j];
            for r in 0..m {
                d -= cost[self.basis[r]] * self.t[r * w + j];
            }
            self.reduced[j] = if self.is_basic[j] { 0.0 } else { d };
        }
    }

    /// Runs the simplex method to optimality for `cost` (over all columns).
    /// Returns `false` if the objective is unbounded below.
    fn run(&mut self, cost: &[f64]) -> Result<bool> {
        let (m, w) = (self.m, self.w);
        self.price(cost);
        let cost_tolerance = COST_TOLERANCE * cost.iter().fold(1.0f64, |s, c| s.max(c.abs()));
        // Consecutive degenerate pivots. Dantzig's rule is used until the run reaches
        // DEGENERATE_STREAK, then Bland's until a pivot makes progress: the objective then
        // strictly falls, so no basis can recur across runs, and within a run Bland's rule
        // cannot cycle. Hence termination.
        let mut streak = 0usize;
        loop {
            let bland = match self.rule {
                PivotRule::Bland => true,
                PivotRule::Dantzig => false,
                PivotRule::DantzigThenBland => streak >= DEGENERATE_STREAK,
            };
            let mut entering: Option<usize> = None;
            let mut best = cost_tolerance;
            for j in 0..w {
                let gain = self.gain(j);
                if gain > best {
                    entering = Some(j);
                    if bland {
                        break;
                    }
                    best = gain;
                }
            }
            let Some(q) = entering else {
                if self.pivots_since_refactor > 0 {
                    // Confirm optimality on fresh numbers before stopping.
                    self.refactor(cost)?;
                    if (0..w).any(|j| self.gain(j) > cost_tolerance) {
                        continue;
                    }
                }
                return Ok(true);
            };
            if self.iterations >= self.max_iterations {
                return Err(LinalgError::numerical(
                    "simplex",
                    format!(
                        "no optimum after {} pivots (the iteration bound; rule {:?}, {m} rows, \
                         {w} columns); the best reduced cost was still {:.3e} against the \
                         optimality tolerance {cost_tolerance:.1e}; the program is degenerate \
                         or badly scaled",
                        self.iterations,
                        self.rule,
                        self.gain(q)
                    ),
                ));
            }
            self.iterations += 1;
            let direction = if self.at_upper[q] || (self.free[q] && self.reduced[q] > 0.0) {
                -1.0
            } else {
                1.0
            };
            // Textbook Dantzig breaks ratio ties by lowest index too (and so can cycle).
            let lowest_index = bland || self.rule == PivotRule::Dantzig;
            let Some((step, leaving)) = self.ratio_test(q, direction, lowest_index) else {
                return Ok(false);
            };
            if step <= TIE_TOLERANCE {
                streak += 1;
            } else {
                streak = 0;
            }
            for r in 0..m {
                self.beta[r] -= direction * step * self.t[r * w + q];
            }
            match leaving {
                None => {
                    // The entering variable reaches its other bound first: a flip, no pivot.
                    self.at_upper[q] = !self.at_upper[q];
                }
                Some((p, to_upper)) => {
                    let start = if self.at_upper[q] { self.upper[q] } else { 0.0 };
                    let out = self.basis[p];
                    self.is_basic[out] = false;
                    self.at_upper[out] = to_upper;
                    self.is_basic[q] = true;
                    self.at_upper[q] = false;
                    self.basis[p] = q;
                    self.beta[p] = start + direction * step;
                    self.pivot(p, q);
                    self.pivots_since_refactor += 1;
                    if self.pivots_since_refactor >= REFACTOR_PERIOD.max(m) {
                        self.refactor(cost)?;
                    }
                }
            }
        }
    }

    /// The step along column `q` and the row that leaves (`None`: the entering variable
    /// flips to its other bound), or `None` if the step is unbounded.
    ///
    /// Free basic variables never block. Ratios within a relative tie tolerance of the least
    /// are a tie, broken by the lowest variable index if `lowest_index` (what Bland's
    /// termination proof needs), else by the largest pivot element, which keeps the tableau
    /// well conditioned through long degenerate runs (lowest-index pivots there can be tiny
    /// and blow the tableau up).
    #[allow(clippy::type_complexity)]
    fn ratio_test(
        &self,
        q: usize,
        direction: f64,
        lowest_index: bool,
    ) -> Option<(f64, Option<(usize, bool)>)> {
        let (m, w) = (self.m, self.w);
        let ratio = |r: usize| -> Option<(f64, bool, f64)> {
            let alpha = direction * self.t[r * w + q];
            let var = self.basis[r];
            if self.free[var] {
                None
            } else if alpha > self.pivot_tolerance {
                Some(((self.beta[r] / alpha).max(0.0), false, alpha))
            } else if alpha < -self.pivot_tolerance && self.upper[var].is_finite() {
                Some((
                    ((self.upper[var] - self.beta[r]) / -alpha).max(0.0),
                    true,
                    -alpha,
                ))
            } else {
                None
            }
        };
        let least = (0..m)
            .filter_map(|r| ratio(r).map(|(b, _, _)| b))
            .fold(f64::INFINITY, f64::min);
        let flip = if self.free[q] {
            f64::INFINITY
        } else {
            self.upper[q]
        };
        if least.is_infinite() && flip.is_infinite() {
            return None;
        }
        if flip <= least {
            // The entering variable's own bound comes first (or ties): no pivot needed.
            return Some((flip, None));
        }
        let limit = least + TIE_TOLERANCE * (1.0 + least);
        let mut chosen: Option<(usize, bool, f64)> = None;
        for r in 0..m {
            let Some((bound, to_upper, size)) = ratio(r) else {
                continue;
            };
            if bound > limit {
                continue;
            }
            let better = match chosen {
                None => true,
                Some((p, _, _)) if lowest_index => self.basis[r] < self.basis[p],
                Some((_, _, best)) => size > best,
            };
            if better {
                chosen = Some((r, to_upper, size));
            }
        }
        let (p, to_upper, _) = chosen?;
        Some((least, Some((p, to_upper))))
    }

    fn pivot(&mut self, p: usize, q: usize) {
        let (m, w) = (self.m, self.w);
        let inv = 1.0 / self.t[p * w + q];
        self.t[p * w..(p + 1) * w]
            .iter_mut()
            .for_each(|x| *x *= inv);
        self.t[p * w + q] = 1.0;
        // Only the pivot row's non-zeros change other rows; early on (and for slack-heavy
        // programs throughout) most of it is zero.
        let pivot_row: Vec<(usize, f64)> = self.t[p * w..(p + 1) * w]
            .iter()
            .enumerate()
            .filter(|(_, v)| **v != 0.0)
            .map(|(j, v)| (j, *v))
            .collect();
        for r in 0..m {
            if r == p {
                continue;
            }
            let factor = self.t[r * w + q];
            if factor != 0.0 {
                let row = &mut self.t[r * w..(r + 1) * w];
                for &(j, pv) in &pivot_row {
                    row[j] -= factor * pv;
                }
                row[q] = 0.0;
            }
        }
        let factor = self.reduced[q];
        for &(j, pv) in &pivot_row {
            self.reduced[j] -= factor * pv;
        }
        self.reduced[q] = 0.0;
    }
}

#[cfg(test)]
mod tests;
