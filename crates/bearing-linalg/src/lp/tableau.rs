//! The simplex method's dense tableau: pivots, the ratio test under each pivot rule, and the
//! periodic refactorisation that keeps the basic values accurate.

use super::*;

/// The dense tableau `B^{-1} [S A | E]` (`S` the row signs that make `b >= 0`, `E` the
/// artificial columns of the rows that need one), with the values of the basic variables kept
/// apart (with bounded variables they are not `B^{-1} b`).
pub(super) struct Tableau {
    pub(super) m: usize,
    pub(super) n: usize,
    /// Columns: `n` structural, then one per artificial.
    pub(super) w: usize,
    /// The starting tableau `[S A | E]`, row-major `m x w`, kept for refactorisation.
    pub(super) original: Vec<f64>,
    /// Its right-hand side `S b >= 0`.
    pub(super) rhs: Vec<f64>,
    /// `m x w`, row-major: row `r` at `r * w..`.
    pub(super) t: Vec<f64>,
    /// Value of the basic variable of each row.
    pub(super) beta: Vec<f64>,
    pub(super) basis: Vec<usize>,
    pub(super) is_basic: Vec<bool>,
    /// Non-basic at its upper bound (else at 0; a free non-basic variable is at 0).
    pub(super) at_upper: Vec<bool>,
    pub(super) upper: Vec<f64>,
    pub(super) free: Vec<bool>,
    /// Sign each row was multiplied by so that its right-hand side is `>= 0`.
    pub(super) sign: Vec<f64>,
    pub(super) reduced: Vec<f64>,
    pub(super) pivot_tolerance: f64,
    pub(super) rule: PivotRule,
    pub(super) max_iterations: usize,
    pub(super) iterations: usize,
    pub(super) pivots_since_refactor: usize,
}

impl Tableau {
    /// Each row starts from a slack-like column where there is one, else from a new
    /// artificial column, so no tableau space goes to artificials a program does not need.
    pub(super) fn new(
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
    pub(super) fn duals(&self, cost: &[f64]) -> Result<Vec<f64>> {
        let (m, w) = (self.m, self.w);
        let basis_t = DMatrix::from_fn(m, m, |c, r| self.original[r * w + self.basis[c]]);
        let cost_b = DVector::from_iterator(m, self.basis.iter().map(|&j| cost[j]));
        let pi = basis_t.lu().solve(&cost_b).ok_or_else(|| {
            LinalgError::numerical("simplex", "the optimal basis is singular; no duals")
        })?;
        Ok((0..m).map(|r| pi[r] * self.sign[r]).collect())
    }

    pub(super) fn fix_artificials(&mut self) {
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
    pub(super) fn values(&self) -> Vec<f64> {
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
    pub(super) fn gain(&self, j: usize) -> f64 {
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
    pub(super) fn refactor(&mut self, cost: &[f64]) -> Result<()> {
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
    pub(super) fn price(&mut self, cost: &[f64]) {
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
    pub(super) fn run(&mut self, cost: &[f64]) -> Result<bool> {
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
    pub(super) fn ratio_test(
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

    pub(super) fn pivot(&mut self, p: usize, q: usize) {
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
