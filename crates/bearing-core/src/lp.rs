//! A small dense simplex method (two phases, bounded variables, Bland's rule against cycling).
//!
//! Written for the realisability check, whose linear programs have few rows (the null-space
//! dimension of the bearing Laplacian) and many columns (one per edge), so a dense tableau of
//! `rows x (columns + rows)` is cheap. Not meant for large sparse programs.

use crate::error::{CoreError, Result};
use nalgebra::DMatrix;

/// How the entering variable is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PivotRule {
    /// Bland's rule: the lowest-index improving variable enters and ties in the ratio test
    /// leave by lowest index. Never cycles, but may take many pivots.
    Bland,
    /// Dantzig's rule: the most improving reduced cost enters. Usually fewer pivots, but it
    /// can cycle on degenerate programs (then the iteration bound stops it with an error).
    /// Kept for comparison and tests.
    Dantzig,
    /// Dantzig's rule until [`DEGENERATE_STREAK`] consecutive degenerate pivots, then Bland's
    /// rule for the rest of the phase: the speed of the first, the termination of the second.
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
    /// `50 * (rows + columns) + 1000`. Reaching it is a [`CoreError::Numerical`] error, so a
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
    /// The optimal point (structural variables only).
    pub x: Vec<f64>,
    /// `cost . x` at the optimum.
    pub objective: f64,
    /// Multipliers `pi` of the equality rows: `cost_j - a_j . pi` is `>= 0` for variables at
    /// their lower bound and `<= 0` at their upper bound, and `b . pi - sum_j u_j max(0,
    /// a_j . pi - cost_j) = objective` (the dual optimum).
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
/// Ratios this close (relative) are a tie, broken by the lowest variable index.
const TIE_TOLERANCE: f64 = 1e-12;

/// Minimises `cost . x` subject to `A x = b` and `0 <= x_j <= upper_j` (`upper_j` may be
/// `f64::INFINITY`).
///
/// Phase 1 minimises the sum of artificial variables, one per row that has no ready-made
/// basic column (a column that is a positive multiple of a unit vector and can take the
/// row's value within its bound: slack-like columns need no artificial). Variables at their
/// upper bound are handled implicitly, so bounds add no rows.
pub fn minimise(
    cost: &[f64],
    a: &DMatrix<f64>,
    b: &[f64],
    upper: &[f64],
    options: &LpOptions,
) -> Result<LpOutcome> {
    let (m, n) = a.shape();
    if b.len() != m {
        return Err(CoreError::invalid(
            "b",
            format!("{} values for {m} rows; expected {m}", b.len()),
        ));
    }
    if cost.len() != n {
        return Err(CoreError::invalid(
            "cost",
            format!("{} values for {n} columns; expected {n}", cost.len()),
        ));
    }
    if upper.len() != n {
        return Err(CoreError::invalid(
            "upper",
            format!("{} bounds for {n} columns; expected {n}", upper.len()),
        ));
    }
    if let Some(j) = cost.iter().position(|c| !c.is_finite()) {
        return Err(CoreError::invalid(format!("cost[{j}]"), "not finite"));
    }
    if let Some(r) = b.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::invalid(format!("b[{r}]"), "not finite"));
    }
    if let Some(k) = a.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::invalid(
            format!("a[{}, {}]", k % m.max(1), k / m.max(1)),
            "not finite",
        ));
    }
    if let Some(j) = upper.iter().position(|u| u.is_nan() || *u < 0.0) {
        return Err(CoreError::invalid(
            format!("upper[{j}]"),
            format!("bound {}; expected a value >= 0 or +inf", upper[j]),
        ));
    }
    let max_iterations = options.max_iterations.unwrap_or(50 * (m + n) + 1000);
    let mut tableau = Tableau::new(a, b, upper, options.rule, max_iterations);
    if tableau.needs_phase_one() {
        let phase_one: Vec<f64> = (0..n + m).map(|j| if j >= n { 1.0 } else { 0.0 }).collect();
        if !tableau.run(&phase_one)? {
            // Unreachable: phase 1 is bounded below by 0.
            return Err(CoreError::numerical(
                "simplex",
                "phase 1 reported an unbounded sum of artificials",
            ));
        }
        let b_scale = b.iter().fold(1.0f64, |s, v| s.max(v.abs()));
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
    let mut full_cost = cost.to_vec();
    full_cost.resize(n + m, 0.0);
    if !tableau.run(&full_cost)? {
        return Ok(LpOutcome::Unbounded);
    }
    let x = tableau.values();
    let objective = cost.iter().zip(&x).map(|(c, v)| c * v).sum();
    // With zero cost on the artificials, the reduced cost of artificial r is -pi_r sign_r.
    let duals = (0..m)
        .map(|r| -tableau.reduced[n + r] * tableau.sign[r])
        .collect();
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
    let upper = vec![f64::INFINITY; n + m];
    Ok(
        match minimise(&negated, &with_slacks, b, &upper, options)? {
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

/// The dense tableau `B^{-1} [A | diag(sign)]` with the values of the basic variables kept
/// apart (with bounded variables they are not `B^{-1} b`).
struct Tableau {
    m: usize,
    n: usize,
    /// `m x (n + m)`, row-major: row `r` at `r * (n + m)..`.
    t: Vec<f64>,
    /// Value of the basic variable of each row.
    beta: Vec<f64>,
    basis: Vec<usize>,
    is_basic: Vec<bool>,
    at_upper: Vec<bool>,
    upper: Vec<f64>,
    /// Sign each row was multiplied by so that its right-hand side is `>= 0`.
    sign: Vec<f64>,
    reduced: Vec<f64>,
    pivot_tolerance: f64,
    rule: PivotRule,
    max_iterations: usize,
    iterations: usize,
}

impl Tableau {
    fn new(
        a: &DMatrix<f64>,
        b: &[f64],
        upper: &[f64],
        rule: PivotRule,
        max_iterations: usize,
    ) -> Self {
        let (m, n) = a.shape();
        let w = n + m;
        let sign: Vec<f64> = b
            .iter()
            .map(|v| if *v < 0.0 { -1.0 } else { 1.0 })
            .collect();
        let mut t = vec![0.0; m * w];
        for r in 0..m {
            for j in 0..n {
                t[r * w + j] = sign[r] * a[(r, j)];
            }
            t[r * w + n + r] = 1.0;
        }
        let beta: Vec<f64> = b.iter().zip(&sign).map(|(v, s)| v * s).collect();
        let a_scale = a.amax();
        let mut tab = Tableau {
            m,
            n,
            t,
            beta,
            basis: vec![0; m],
            is_basic: vec![false; w],
            at_upper: vec![false; w],
            upper: upper
                .iter()
                .copied()
                .chain(std::iter::repeat_n(0.0, m))
                .collect(),
            sign,
            reduced: vec![0.0; w],
            pivot_tolerance: PIVOT_TOLERANCE * if a_scale > 0.0 { a_scale } else { 1.0 },
            rule,
            max_iterations,
            iterations: 0,
        };
        tab.crash();
        tab
    }

    /// Starts each row from a slack-like column where there is one, else from its
    /// artificial (which alone may then move, in phase 1).
    fn crash(&mut self) {
        let (m, n, w) = (self.m, self.n, self.n + self.m);
        let mut count = vec![0usize; n];
        let mut row_of = vec![0usize; n];
        for r in 0..m {
            for j in 0..n {
                if self.t[r * w + j] != 0.0 {
                    count[j] += 1;
                    row_of[j] = r;
                }
            }
        }
        let mut taken = vec![false; m];
        for j in 0..n {
            let r = row_of[j];
            if count[j] != 1 || taken[r] {
                continue;
            }
            let v = self.t[r * w + j];
            if v > 0.0 && self.beta[r] / v <= self.upper[j] {
                let inv = 1.0 / v;
                self.t[r * w..(r + 1) * w]
                    .iter_mut()
                    .for_each(|x| *x *= inv);
                self.beta[r] *= inv;
                self.basis[r] = j;
                self.is_basic[j] = true;
                taken[r] = true;
            }
        }
        for r in 0..m {
            if !taken[r] {
                self.basis[r] = n + r;
                self.is_basic[n + r] = true;
                self.upper[n + r] = f64::INFINITY;
            }
        }
    }

    fn needs_phase_one(&self) -> bool {
        self.basis.iter().any(|&j| j >= self.n)
    }

    fn fix_artificials(&mut self) {
        for j in self.n..self.n + self.m {
            self.upper[j] = 0.0;
        }
        for r in 0..self.m {
            if self.basis[r] >= self.n {
                self.beta[r] = self.beta[r].max(0.0);
            }
        }
    }

    /// Values of the structural variables.
    fn values(&self) -> Vec<f64> {
        let mut x: Vec<f64> = (0..self.n)
            .map(|j| if self.at_upper[j] { self.upper[j] } else { 0.0 })
            .collect();
        for r in 0..self.m {
            if self.basis[r] < self.n {
                x[self.basis[r]] = self.beta[r];
            }
        }
        x
    }

    /// Runs the simplex method to optimality for `cost` (over all `n + m` columns).
    /// Returns `false` if the objective is unbounded below.
    fn run(&mut self, cost: &[f64]) -> Result<bool> {
        let (m, w) = (self.m, self.n + self.m);
        for j in 0..w {
            let mut d = cost[j];
            for r in 0..m {
                d -= cost[self.basis[r]] * self.t[r * w + j];
            }
            self.reduced[j] = d;
        }
        let cost_tolerance = COST_TOLERANCE * cost.iter().fold(1.0f64, |s, c| s.max(c.abs()));
        let mut bland = self.rule == PivotRule::Bland;
        let mut streak = 0usize;
        loop {
            // Pricing: a non-basic, non-fixed variable whose move off its bound lowers the
            // objective.
            let mut entering: Option<usize> = None;
            let mut best = 0.0;
            for j in 0..w {
                if self.is_basic[j] || self.upper[j] == 0.0 {
                    continue;
                }
                let d = self.reduced[j];
                let gain = if self.at_upper[j] { d } else { -d };
                if gain > cost_tolerance {
                    if bland {
                        entering = Some(j);
                        break;
                    }
                    if gain > best {
                        best = gain;
                        entering = Some(j);
                    }
                }
            }
            let Some(q) = entering else {
                return Ok(true);
            };
            if self.iterations >= self.max_iterations {
                return Err(CoreError::numerical(
                    "simplex",
                    format!(
                        "no optimum after {} pivots (rule {:?}, {m} rows, {w} columns); \
                         the program is degenerate or badly scaled",
                        self.iterations, self.rule
                    ),
                ));
            }
            self.iterations += 1;
            let direction = if self.at_upper[q] { -1.0 } else { 1.0 };
            // Ratio test: the entering variable's own bound, then every basic variable's.
            let mut step = self.upper[q];
            let mut leaving: Option<(usize, bool)> = None;
            for r in 0..m {
                let alpha = direction * self.t[r * w + q];
                let var = self.basis[r];
                let (bound, to_upper) = if alpha > self.pivot_tolerance {
                    (self.beta[r] / alpha, false)
                } else if alpha < -self.pivot_tolerance && self.upper[var].is_finite() {
                    ((self.upper[var] - self.beta[r]) / -alpha, true)
                } else {
                    continue;
                };
                let bound = bound.max(0.0);
                let tie = TIE_TOLERANCE * (1.0 + bound);
                // Strictly smaller wins; within a tie the lowest variable index leaves (Bland),
                // and a tie with the entering variable's own flip keeps the flip.
                let take = if bound < step - tie {
                    true
                } else if bound <= step + tie {
                    matches!(leaving, Some((p, _)) if var < self.basis[p])
                } else {
                    false
                };
                if take {
                    step = bound;
                    leaving = Some((r, to_upper));
                }
            }
            if step.is_infinite() {
                return Ok(false);
            }
            if step <= TIE_TOLERANCE {
                streak += 1;
                if self.rule == PivotRule::DantzigThenBland && streak >= DEGENERATE_STREAK {
                    bland = true;
                }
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
                    let entering_value = if self.at_upper[q] {
                        self.upper[q] - step
                    } else {
                        step
                    };
                    let out = self.basis[p];
                    self.is_basic[out] = false;
                    self.at_upper[out] = to_upper;
                    self.is_basic[q] = true;
                    self.at_upper[q] = false;
                    self.basis[p] = q;
                    self.beta[p] = entering_value;
                    self.pivot(p, q);
                }
            }
        }
    }

    fn pivot(&mut self, p: usize, q: usize) {
        let (m, w) = (self.m, self.n + self.m);
        let inv = 1.0 / self.t[p * w + q];
        self.t[p * w..(p + 1) * w]
            .iter_mut()
            .for_each(|x| *x *= inv);
        self.t[p * w + q] = 1.0;
        let pivot_row: Vec<f64> = self.t[p * w..(p + 1) * w].to_vec();
        for r in 0..m {
            if r == p {
                continue;
            }
            let factor = self.t[r * w + q];
            if factor != 0.0 {
                let row = &mut self.t[r * w..(r + 1) * w];
                for (x, pv) in row.iter_mut().zip(&pivot_row) {
                    *x -= factor * pv;
                }
                row[q] = 0.0;
            }
        }
        let factor = self.reduced[q];
        for (d, pv) in self.reduced.iter_mut().zip(&pivot_row) {
            *d -= factor * pv;
        }
        self.reduced[q] = 0.0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn optimal(outcome: LpOutcome) -> LpSolution {
        match outcome {
            LpOutcome::Optimal(s) => s,
            other => panic!("expected an optimum, got {other:?}"),
        }
    }

    #[test]
    fn textbook_maximum_and_its_duals() {
        // max 3x + 5y, x <= 4, 2y <= 12, 3x + 2y <= 18: optimum 36 at (2, 6) with duals
        // (0, 3/2, 1) (Hillier and Lieberman's Wyndor problem).
        let a = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 2.0, 3.0, 2.0]);
        let b = [4.0, 12.0, 18.0];
        let s = optimal(maximise_inequality(&[3.0, 5.0], &a, &b, &LpOptions::default()).unwrap());
        assert!((s.objective - 36.0).abs() < 1e-12);
        assert!((s.x[0] - 2.0).abs() < 1e-12 && (s.x[1] - 6.0).abs() < 1e-12);
        for (y, want) in s.duals.iter().zip([0.0, 1.5, 1.0]) {
            assert!((y - want).abs() < 1e-12, "{:?}", s.duals);
        }
    }

    #[test]
    fn phase_one_with_greater_or_equal_rows() {
        // min x + y, x + 2y >= 4, 3x + y >= 6: the vertex where both bind, (8/5, 6/5), 14/5.
        let a = DMatrix::from_row_slice(2, 4, &[1.0, 2.0, -1.0, 0.0, 3.0, 1.0, 0.0, -1.0]);
        let s = optimal(
            minimise(
                &[1.0, 1.0, 0.0, 0.0],
                &a,
                &[4.0, 6.0],
                &[f64::INFINITY; 4],
                &LpOptions::default(),
            )
            .unwrap(),
        );
        assert!((s.objective - 2.8).abs() < 1e-12);
        assert!((s.x[0] - 1.6).abs() < 1e-12 && (s.x[1] - 1.2).abs() < 1e-12);
        // Strong duality: b . pi equals the optimum (no finite upper bounds here).
        assert!((4.0 * s.duals[0] + 6.0 * s.duals[1] - 2.8).abs() < 1e-12);
    }

    #[test]
    fn upper_bounds_without_extra_rows() {
        // min -x - 2y, x + y + s = 3, 0 <= x <= 2, 0 <= y <= 1.5: y at its bound 1.5, x = 1.5.
        let a = DMatrix::from_row_slice(1, 3, &[1.0, 1.0, 1.0]);
        let upper = [2.0, 1.5, f64::INFINITY];
        let s = optimal(
            minimise(
                &[-1.0, -2.0, 0.0],
                &a,
                &[3.0],
                &upper,
                &LpOptions::default(),
            )
            .unwrap(),
        );
        assert!((s.objective + 4.5).abs() < 1e-12, "{s:?}");
        assert!((s.x[0] - 1.5).abs() < 1e-12 && (s.x[1] - 1.5).abs() < 1e-12);
        // Dual optimum with bounds: b pi - sum_j u_j max(0, a_j pi - c_j) = objective.
        let pi = s.duals[0];
        let dual = 3.0 * pi
            - upper[..2]
                .iter()
                .zip([-1.0, -2.0])
                .map(|(u, c)| u * (pi - c).max(0.0))
                .sum::<f64>();
        assert!((dual + 4.5).abs() < 1e-12);
    }

    #[test]
    fn infeasible_and_unbounded() {
        // x + y <= 1 and -x - y <= -2 (x + y >= 2) cannot both hold.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, -1.0, -1.0]);
        let out = maximise_inequality(&[1.0, 0.0], &a, &[1.0, -2.0], &LpOptions::default());
        assert_eq!(out.unwrap(), LpOutcome::Infeasible);
        // max x with x - y <= 1: x = 1 + y grows without bound.
        let a = DMatrix::from_row_slice(1, 2, &[1.0, -1.0]);
        let out = maximise_inequality(&[1.0, 0.0], &a, &[1.0], &LpOptions::default());
        assert_eq!(out.unwrap(), LpOutcome::Unbounded);
    }

    /// Chvatal's example (Linear Programming, 1983, p. 31): from the slack basis, Dantzig's
    /// rule with lowest-index tie-breaking returns to the starting basis after six degenerate
    /// pivots. The optimum is 1 at x = (1, 0, 1, 0).
    fn chvatal() -> (Vec<f64>, DMatrix<f64>, Vec<f64>) {
        let a = DMatrix::from_row_slice(
            3,
            4,
            &[
                0.5, -5.5, -2.5, 9.0, //
                0.5, -1.5, -0.5, 1.0, //
                1.0, 0.0, 0.0, 0.0,
            ],
        );
        (vec![10.0, -57.0, -9.0, -24.0], a, vec![0.0, 0.0, 1.0])
    }

    #[test]
    fn dantzig_cycles_on_a_degenerate_program_and_bland_does_not() {
        let (c, a, b) = chvatal();
        let dantzig = LpOptions {
            rule: PivotRule::Dantzig,
            max_iterations: Some(1000),
        };
        let err = maximise_inequality(&c, &a, &b, &dantzig).unwrap_err();
        assert!(
            err.to_string().contains("no optimum after 1000 pivots"),
            "{err}"
        );
        for rule in [PivotRule::Bland, PivotRule::DantzigThenBland] {
            let options = LpOptions {
                rule,
                max_iterations: Some(1000),
            };
            let s = optimal(maximise_inequality(&c, &a, &b, &options).unwrap());
            assert!((s.objective - 1.0).abs() < 1e-12, "{rule:?}: {s:?}");
            let want = [1.0, 0.0, 1.0, 0.0];
            assert!(s.x.iter().zip(want).all(|(x, w)| (x - w).abs() < 1e-12));
        }
    }

    #[test]
    fn refuses_malformed_programs() {
        let a = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
        let err = minimise(&[1.0], &a, &[1.0], &[1.0, 1.0], &LpOptions::default()).unwrap_err();
        assert!(err.to_string().starts_with("cost"), "{err}");
        let err =
            minimise(&[1.0, 1.0], &a, &[1.0], &[1.0, -1.0], &LpOptions::default()).unwrap_err();
        assert!(err.to_string().starts_with("upper[1]"), "{err}");
        let err = minimise(
            &[1.0, 1.0],
            &a,
            &[f64::NAN],
            &[1.0, 1.0],
            &LpOptions::default(),
        )
        .unwrap_err();
        assert!(err.to_string().starts_with("b[0]"), "{err}");
    }
}
