//! Events located inside a step: the first time the least inter-agent distance, a given
//! pair's distance or the largest position error falls below a threshold.
//!
//! Over one step every agent's position is a polynomial in the step's fraction `theta`:
//! the cubic Hermite interpolant of the positions and velocities at the step's ends for
//! RK4 (its dense output), Dormand-Prince's quartic continuous extension for dopri5
//! ([`Curves`]). A pair's squared distance minus the threshold's square is then a
//! polynomial of degree at most 8, whose first negative point is isolated by subdividing
//! `[0, 1]` and discarding every piece whose Bernstein coefficients are all positive (the
//! polynomial is a convex combination of them there, so it cannot be negative), to a
//! width of [`THETA_TOLERANCE`]. No crossing of the dense output is missed, a dip that
//! starts and ends inside one step included; what is not located is a crossing of the
//! true solution that the dense output does not show.
//!
//! The least distance is watched over the pairs that could come within the threshold
//! during the step: each agent stays within `rho_a = sum_{k >= 1} |c_k|` of its end
//! position (for `p(theta) = sum c_k theta^k`), so only pairs whose end distance is below
//! the threshold plus `2 max rho` are searched.

use crate::error::{CoreError, Result};

/// Largest degree of a position polynomial over a step.
pub const MAX_DEGREE: usize = 4;
/// Width in `theta` (relative to the step) to which an event time is located.
pub const THETA_TOLERANCE: f64 = 1e-10;

/// What an event watches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EventKind {
    /// The least distance over all pairs of agents falls below `distance`.
    MinDistanceBelow {
        /// The threshold (`> 0`).
        distance: f64,
    },
    /// The distance between agents `i` and `j` (user numbering) falls below `distance`.
    DistanceBelow {
        /// The two agents.
        agents: (usize, usize),
        /// The threshold (`> 0`).
        distance: f64,
    },
    /// The largest position error `max_i |q_i - q*_i|` over the followers falls below
    /// `error`.
    PositionErrorBelow {
        /// The threshold (`> 0`).
        error: f64,
    },
}

/// An event to locate, and whether it ends the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// What is watched.
    pub kind: EventKind,
    /// Whether the run stops at the event's first occurrence.
    pub terminal: bool,
}

/// One occurrence of an event.
#[derive(Debug, Clone, PartialEq)]
pub struct EventHit {
    /// Index of the event in the run's list.
    pub event: usize,
    /// When it happened.
    pub time: f64,
    /// The agents involved (user numbering): the pair, or the follower with the largest
    /// position error.
    pub agents: Vec<usize>,
}

impl EventKind {
    /// The threshold.
    pub fn threshold(&self) -> f64 {
        match *self {
            EventKind::MinDistanceBelow { distance } => distance,
            EventKind::DistanceBelow { distance, .. } => distance,
            EventKind::PositionErrorBelow { error } => error,
        }
    }

    /// Checks the event against a formation of `n` agents with `n_followers` followers.
    pub fn check(&self, index: usize, n: usize) -> Result<()> {
        let field = format!("events[{index}]");
        let t = self.threshold();
        if !(t.is_finite() && t > 0.0) {
            return Err(CoreError::invalid(
                field,
                format!("threshold {t}; expected a finite value > 0"),
            ));
        }
        if let EventKind::DistanceBelow { agents: (i, j), .. } = *self {
            if i >= n || j >= n || i == j {
                return Err(CoreError::invalid(
                    field,
                    format!("agents ({i}, {j}); expected two different agents below {n}"),
                ));
            }
        }
        Ok(())
    }
}

/// Every agent's position over one step as a polynomial in `theta`, plus each follower's
/// position error (its position minus its target, which translates with the leaders).
#[derive(Debug, Clone, Default)]
pub struct Curves {
    /// Space dimension.
    pub d: usize,
    /// Coefficients `c_0 .. c_MAX_DEGREE` of agent `a`'s position, coordinate `p`, at
    /// `(a * d + p) * (MAX_DEGREE + 1) + k` (user numbering).
    pub positions: Vec<f64>,
    /// The same for each follower's position error (follower slots).
    pub errors: Vec<f64>,
}

const TERMS: usize = MAX_DEGREE + 1;

impl Curves {
    /// The polynomial of agent `a`, coordinate `p`.
    fn coefficients(list: &[f64], d: usize, a: usize, p: usize) -> &[f64] {
        &list[(a * d + p) * TERMS..][..TERMS]
    }

    /// Agent `a`'s position at `theta`.
    fn position(&self, a: usize, theta: f64, out: &mut [f64]) {
        for (p, o) in out.iter_mut().enumerate() {
            *o = horner(Self::coefficients(&self.positions, self.d, a, p), theta);
        }
    }

    /// The squared distance of `a` and `b` minus `r^2` as a polynomial (degree `<= 8`).
    fn gap(&self, a: usize, b: usize, r: f64) -> [f64; 2 * MAX_DEGREE + 1] {
        let mut out = [0.0; 2 * MAX_DEGREE + 1];
        for p in 0..self.d {
            let ca = Self::coefficients(&self.positions, self.d, a, p);
            let cb = Self::coefficients(&self.positions, self.d, b, p);
            let mut c = [0.0; TERMS];
            for k in 0..TERMS {
                c[k] = ca[k] - cb[k];
            }
            square_into(&c, &mut out);
        }
        out[0] -= r * r;
        out
    }

    /// How far agent `a` can be from its end position during the step.
    fn reach(&self, a: usize) -> f64 {
        let mut sq = 0.0;
        for p in 0..self.d {
            let c = Self::coefficients(&self.positions, self.d, a, p);
            let r: f64 = c[1..].iter().map(|v| v.abs()).sum();
            sq += r * r;
        }
        sq.sqrt()
    }

    /// The largest position error at `theta` and the follower slot that has it.
    fn largest_error(&self, theta: f64) -> (f64, usize) {
        let nf = self.errors.len() / (self.d * TERMS);
        let (mut best, mut who) = (f64::NEG_INFINITY, 0);
        for i in 0..nf {
            let mut sq = 0.0;
            for p in 0..self.d {
                let v = horner(Self::coefficients(&self.errors, self.d, i, p), theta);
                sq += v * v;
            }
            if sq > best {
                (best, who) = (sq, i);
            }
        }
        (best.sqrt(), who)
    }
}

/// Adds `c(theta)^2` to `out`.
fn square_into(c: &[f64; TERMS], out: &mut [f64; 2 * MAX_DEGREE + 1]) {
    for i in 0..TERMS {
        for j in 0..TERMS {
            out[i + j] += c[i] * c[j];
        }
    }
}

fn horner(c: &[f64], x: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &v| acc * x + v)
}

/// The first `theta` in `(0, 1]` where the polynomial `f` (power basis on `[0, 1]`, with
/// `f(0) >= 0`) is negative by more than its rounding, to within [`THETA_TOLERANCE`], or
/// `None` when it is not negative anywhere on the step.
pub fn first_negative(f: &[f64]) -> Option<f64> {
    let m = f.len() - 1;
    // Below this, a value is rounding: the rounding error of evaluating f is a few ulps of
    // the sum of its coefficients' magnitudes. A touch of the threshold within it is no
    // crossing.
    let noise = 1e-14 * f.iter().map(|v| v.abs()).sum::<f64>();
    // intervals still to examine, the leftmost on top
    let mut stack = [(0.0, 0.0); 128];
    stack[0] = (0.0, 1.0);
    let mut top = 1;
    while top > 0 {
        top -= 1;
        let (lo, hi) = stack[top];
        let (min_b, at_hi) = bernstein_min(f, lo, hi, m);
        if min_b > -noise {
            continue;
        }
        if at_hi < -noise && hi - lo <= THETA_TOLERANCE {
            return Some(hi);
        }
        if hi - lo <= THETA_TOLERANCE || top + 2 > stack.len() {
            // a graze that stays at the threshold to within rounding: not a crossing
            continue;
        }
        let mid = 0.5 * (lo + hi);
        stack[top] = (mid, hi);
        stack[top + 1] = (lo, mid);
        top += 2;
    }
    None
}

/// The least Bernstein coefficient of `f` restricted to `[lo, hi]` (a lower bound of `f`
/// there) and `f(hi)`.
fn bernstein_min(f: &[f64], lo: f64, hi: f64, m: usize) -> (f64, f64) {
    // Taylor shift to lo, then scale by the width: g(s) = f(lo + w s).
    let mut g = [0.0; 2 * MAX_DEGREE + 1];
    g[..=m].copy_from_slice(f);
    for i in 0..m {
        for k in (i..m).rev() {
            g[k] += lo * g[k + 1];
        }
    }
    let w = hi - lo;
    let mut scale = 1.0;
    for gk in g.iter_mut().take(m + 1) {
        *gk *= scale;
        scale *= w;
    }
    // b_i = sum_{k <= i} C(i, k) / C(m, k) g_k
    let mut min_b = f64::INFINITY;
    let mut last = 0.0;
    for i in 0..=m {
        let mut b = 0.0;
        for (k, gk) in g.iter().enumerate().take(i + 1) {
            b += binomial(i, k) / binomial(m, k) * gk;
        }
        min_b = min_b.min(b);
        last = b;
    }
    (min_b, last)
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, j| acc * (n - j) as f64 / (j + 1) as f64)
}

/// The state of every event along a run: whether each is armed (its quantity at or above
/// the threshold, so that the next fall below is an occurrence), and the search buffers.
#[derive(Debug, Clone)]
pub struct Watcher {
    events: Vec<Event>,
    armed: Vec<bool>,
    order: Vec<usize>,
    ends: Vec<f64>,
    cells: Vec<((i64, i64), usize)>,
}

impl Watcher {
    /// Watches `events`; each is armed where its quantity at the initial state is at or
    /// above its threshold (`initial` gives the step from the initial state to itself).
    pub fn new(events: Vec<Event>, initial: &Curves, n: usize) -> Self {
        let mut w = Watcher {
            armed: vec![false; events.len()],
            events,
            order: (0..n).collect(),
            ends: Vec::new(),
            cells: Vec::new(),
        };
        for e in 0..w.events.len() {
            w.armed[e] = w.value_at(e, initial, 0.0) >= 0.0;
        }
        w
    }

    /// Whether any event is watched.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }

    /// The quantity of event `e` minus its threshold at `theta`.
    fn value_at(&mut self, e: usize, c: &Curves, theta: f64) -> f64 {
        let d = c.d;
        match self.events[e].kind {
            EventKind::DistanceBelow {
                agents: (i, j),
                distance,
            } => {
                let (mut a, mut b) = ([0.0; 16], [0.0; 16]);
                c.position(i, theta, &mut a[..d]);
                c.position(j, theta, &mut b[..d]);
                let dist = crate::distance::difference_norm(&a[..d], &b[..d]).0;
                dist - distance
            }
            EventKind::MinDistanceBelow { distance } => {
                let n = c.positions.len() / (d * TERMS);
                self.ends.resize(n * d, 0.0);
                let mut ends = std::mem::take(&mut self.ends);
                for a in 0..n {
                    c.position(a, theta, &mut ends[a * d..(a + 1) * d]);
                }
                let dist = crate::distance::min_pairwise_distance(&ends, d, &mut self.order);
                self.ends = ends;
                dist - distance
            }
            EventKind::PositionErrorBelow { error } => c.largest_error(theta).0 - error,
        }
    }

    /// Searches one step (its curves) for the first occurrence of every armed event, and
    /// arms those whose quantity is at or above the threshold at the step's end (a second
    /// fall below inside the step that holds the first, or that re-arms it, is not seen).
    /// Returns the occurrences as `(theta, event, agents)`, earliest first; `followers`
    /// maps a follower slot to its agent.
    pub fn step(&mut self, c: &Curves, followers: &[usize]) -> Vec<(f64, usize, Vec<usize>)> {
        let mut hits = Vec::new();
        for e in 0..self.events.len() {
            if !self.armed[e] {
                self.armed[e] = self.value_at(e, c, 1.0) >= 0.0;
                continue;
            }
            let found = match self.events[e].kind {
                EventKind::DistanceBelow {
                    agents: (i, j),
                    distance,
                } => first_negative(&c.gap(i, j, distance)).map(|t| (t, vec![i, j])),
                EventKind::MinDistanceBelow { distance } => self.first_close_pair(c, distance),
                EventKind::PositionErrorBelow { error } => {
                    self.first_small_error(c, error, followers)
                }
            };
            if let Some((theta, agents)) = found {
                // back at or above the threshold by the step's end: armed for the next
                self.armed[e] = theta < 1.0 && self.value_at(e, c, 1.0) >= 0.0;
                hits.push((theta, e, agents));
            }
        }
        hits.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        hits
    }

    /// The first pair of agents to come closer than `r` during the step.
    fn first_close_pair(&mut self, c: &Curves, r: f64) -> Option<(f64, Vec<usize>)> {
        let d = c.d;
        let n = c.positions.len() / (d * TERMS);
        let reach = (0..n).map(|a| c.reach(a)).fold(0.0, f64::max);
        let radius = r + 2.0 * reach;
        self.ends.resize(n * d, 0.0);
        for a in 0..n {
            c.position(a, 1.0, &mut self.ends[a * d..(a + 1) * d]);
        }
        // Cells of side `radius` over the first two coordinates: a pair closer than that
        // sits in one cell or two adjacent ones. Sorted by cell, each agent meets the
        // agents after it in its own cell and those in the four cells "after" its own
        // (half the neighbourhood, so every pair once), found by pointers that only move
        // forward: linear in the agents once sorted.
        let ends = &self.ends;
        let cell = |x: f64| (x / radius).floor() as i64;
        // (cell, agent), sorted in place: the scan reads cells without an indirection
        self.cells.clear();
        self.cells.extend((0..n).map(|a| {
            let y = if d > 1 { cell(ends[a * d + 1]) } else { 0 };
            ((cell(ends[a * d]), y), a)
        }));
        self.cells.sort_unstable();
        let cells = &self.cells;
        const AFTER: [(i64, i64); 5] = [(0, 0), (0, 1), (1, -1), (1, 0), (1, 1)];
        let mut next = [0usize; 5];
        let mut best: Option<(f64, Vec<usize>)> = None;
        for (k, &((kx, ky), a)) in cells.iter().enumerate() {
            for (o, &(dx, dy)) in AFTER.iter().enumerate() {
                let target = (kx.saturating_add(dx), ky.saturating_add(dy));
                while next[o] < n && cells[next[o]].0 < target {
                    next[o] += 1;
                }
                let mut pos = if o == 0 { k + 1 } else { next[o] };
                while pos < n && cells[pos].0 == target {
                    let b = cells[pos].1;
                    pos += 1;
                    let pa = &ends[a * d..(a + 1) * d];
                    let pb = &ends[b * d..(b + 1) * d];
                    let sq: f64 = pa.iter().zip(pb).map(|(x, y)| (x - y) * (x - y)).sum();
                    // (a NaN distance goes on to the exact search)
                    if sq >= radius * radius {
                        continue;
                    }
                    if let Some(t) = first_negative(&c.gap(a, b, r)) {
                        // the earliest, and of pairs at one time the least indices
                        let pair = vec![a.min(b), a.max(b)];
                        if best.as_ref().is_none_or(|(bt, bp)| (t, &pair) < (*bt, bp)) {
                            best = Some((t, pair));
                        }
                    }
                }
            }
        }
        best
    }

    /// The first time the largest position error is below `eps`: located by bisection
    /// when the step ends below it (the largest error is not a polynomial).
    fn first_small_error(
        &self,
        c: &Curves,
        eps: f64,
        followers: &[usize],
    ) -> Option<(f64, Vec<usize>)> {
        let (end, _) = c.largest_error(1.0);
        if end >= eps {
            return None;
        }
        let (mut lo, mut hi) = (0.0, 1.0);
        while hi - lo > THETA_TOLERANCE {
            let mid = 0.5 * (lo + hi);
            if c.largest_error(mid).0 < eps {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let (_, who) = c.largest_error(hi);
        Some((hi, vec![followers[who]]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_negative_point_of_a_polynomial_with_a_dip_inside_the_interval() {
        // f = (theta - 0.3)(theta - 0.31) + tiny: negative only on (0.3, 0.31)
        let f = [0.3 * 0.31, -0.61, 1.0];
        let t = first_negative(&f).expect("the dip is found");
        assert!((t - 0.3).abs() < 2e-10, "{t}");
        // a double root that only touches zero is no crossing
        let touch = [0.25, -1.0, 1.0];
        assert_eq!(first_negative(&touch), None);
        // positive everywhere
        assert_eq!(first_negative(&[1.0, -1.0, 1.0]), None);
        // negative at the end
        let t = first_negative(&[0.5, -1.0]).expect("crossing at 0.5");
        assert!((t - 0.5).abs() < 2e-10);
    }

    /// Two point masses on straight lines over one step: agent 0 from `(-1, 0.3)` with
    /// velocity `(2, 0)`, agent 1 at rest at the origin. Their distance is
    /// `sqrt((2 theta - 1)^2 + 0.09)`, least (0.3) at `theta = 1/2`, and falls below
    /// `r` at `theta = (1 - sqrt(r^2 - 0.09)) / 2`, inside the step: both ends are at
    /// distance `sqrt(1.09)`, so a check at the step's ends alone misses it.
    fn passing_pair() -> Curves {
        let mut positions = vec![0.0; 2 * 2 * TERMS];
        positions[0] = -1.0; // agent 0, x: -1 + 2 theta
        positions[1] = 2.0;
        positions[TERMS] = 0.3; // agent 0, y
        Curves {
            d: 2,
            positions,
            errors: Vec::new(),
        }
    }

    #[test]
    fn a_pair_passing_inside_one_step_is_found_at_its_closed_form_time() {
        let c = passing_pair();
        let r: f64 = 0.5;
        let exact = (1.0 - (r * r - 0.09).sqrt()) / 2.0;
        for kind in [
            EventKind::MinDistanceBelow { distance: r },
            EventKind::DistanceBelow {
                agents: (0, 1),
                distance: r,
            },
        ] {
            let event = Event {
                kind,
                terminal: false,
            };
            let start = Curves {
                d: 2,
                positions: {
                    // the step's start, held: both agents where they begin
                    let mut p = c.positions.clone();
                    p[1] = 0.0;
                    p
                },
                errors: Vec::new(),
            };
            let mut w = Watcher::new(vec![event], &start, 2);
            let hits = w.step(&c, &[]);
            assert_eq!(hits.len(), 1, "{kind:?}");
            let (theta, e, agents) = &hits[0];
            assert_eq!((*e, agents.as_slice()), (0, &[0usize, 1][..]));
            assert!(
                (theta - exact).abs() <= 2.0 * THETA_TOLERANCE,
                "{theta} against {exact}"
            );
            // the pair ends the step above r again: re-armed, and found again next time
            assert_eq!(w.step(&c, &[]).len(), 1, "re-armed by the end of the step");
        }
        // a threshold below the closest approach is never met
        let mut w = Watcher::new(
            vec![Event {
                kind: EventKind::MinDistanceBelow { distance: 0.29 },
                terminal: false,
            }],
            &passing_pair(),
            2,
        );
        assert!(w.step(&c, &[]).is_empty());
    }

    #[test]
    fn the_cells_find_the_first_close_pair_that_every_pair_finds() {
        // 300 agents in 2-D and 3-D moving on random cubics over one step
        let mut rng = bearing_linalg::Rng::new(11);
        for d in [2, 3] {
            for trial in 0..20 {
                let n = 300;
                let mut positions = vec![0.0; n * d * TERMS];
                for a in 0..n {
                    for p in 0..d {
                        let c = &mut positions[(a * d + p) * TERMS..][..TERMS];
                        c[0] = 20.0 * rng.uniform();
                        c[1] = 0.3 * (rng.uniform() - 0.5);
                        c[2] = 0.1 * (rng.uniform() - 0.5);
                        c[3] = 0.05 * (rng.uniform() - 0.5);
                    }
                }
                let curves = Curves {
                    d,
                    positions,
                    errors: Vec::new(),
                };
                let r = 0.05 + 0.01 * trial as f64;
                let mut every: Option<(f64, Vec<usize>)> = None;
                for a in 0..n {
                    for b in a + 1..n {
                        if let Some(t) = first_negative(&curves.gap(a, b, r)) {
                            let pair = vec![a, b];
                            if every.as_ref().is_none_or(|(bt, bp)| (t, &pair) < (*bt, bp)) {
                                every = Some((t, pair));
                            }
                        }
                    }
                }
                let mut w = Watcher::new(Vec::new(), &curves, n);
                let found = w.first_close_pair(&curves, r);
                assert_eq!(found, every, "d = {d}, trial {trial}");
            }
        }
    }

    #[test]
    fn bernstein_coefficients_bound_the_polynomial_and_meet_it_at_the_ends() {
        let f = [0.2, -1.3, 0.4, 2.0, -0.7];
        for (lo, hi) in [(0.0, 1.0), (0.25, 0.5), (0.7, 0.71)] {
            let (min_b, at_hi) = bernstein_min(&f, lo, hi, 4);
            assert!((at_hi - horner(&f, hi)).abs() < 1e-12);
            for k in 0..=100 {
                let x = lo + (hi - lo) * k as f64 / 100.0;
                assert!(horner(&f, x) >= min_b - 1e-12);
            }
        }
    }
}
