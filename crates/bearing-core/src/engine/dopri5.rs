//! Dormand-Prince 5(4) with FSAL, Hairer's PI step-size control, his first-step guess and
//! the method's continuous extension of order 4 (Hairer, Norsett and Wanner, *Solving
//! Ordinary Differential Equations I*, II.4-II.6, and their code DOPRI5).
//!
//! Every pass over the state is elementwise but the error norm, which is summed over
//! fixed chunks of the state in order: the step sizes, and so the whole run, do not depend
//! on the number of threads.

use crate::engine::integrate::OdeSystem;
use rayon::prelude::*;

/// Relative and absolute tolerances of the local error, per component:
/// `|err_i| <= atol + rtol * max(|y_i|, |y_new_i|)` in the RMS norm over the whole state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// Relative tolerance (`> 0`).
    pub rtol: f64,
    /// Absolute tolerance (`> 0`).
    pub atol: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            rtol: 1e-6,
            atol: 1e-9,
        }
    }
}

// The nodes and weights (Butcher tableau) of Dormand and Prince's method.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const A71: f64 = 35.0 / 384.0;
const A73: f64 = 500.0 / 1113.0;
const A74: f64 = 125.0 / 192.0;
const A75: f64 = -2187.0 / 6784.0;
const A76: f64 = 11.0 / 84.0;
/// The fifth-order weights minus the embedded fourth-order ones.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;
/// The continuous extension's coefficients (Hairer's `d1 .. d7`).
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

/// The node of each of stages 2 to 6 (stage 7 is at the step's end).
pub const NODES: [f64; 5] = [C2, C3, C4, C5, 1.0];

/// Hairer's controller: safety factor, step ratio bounds and the PI exponent `beta`.
const SAFETY: f64 = 0.9;
const FAC_MIN: f64 = 0.2;
const FAC_MAX: f64 = 10.0;
const BETA: f64 = 0.04;

/// Entries per chunk of a pass: the unit of the work split over threads and of the error
/// norm's fixed summation order.
pub(crate) const CHUNK: usize = 4096;
/// States shorter than this are swept on one thread.
pub(crate) const PARALLEL_LEN: usize = 1 << 15;

/// What a run took: accepted and rejected steps and evaluations of the right-hand side.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StepCounts {
    /// Steps accepted.
    pub accepted: usize,
    /// Steps rejected by the error control.
    pub rejected: usize,
    /// Evaluations of the right-hand side.
    pub rhs_evaluations: usize,
}

/// The stepper's buffers (allocated once) and the controller's memory.
#[derive(Debug, Clone)]
pub struct Dopri5 {
    /// `k[0]` is `f(y)` at the step's start (FSAL: the last stage of the step before).
    k: [Vec<f64>; 7],
    stage: Vec<f64>,
    y_new: Vec<f64>,
    tol: Tolerances,
    /// The error norm of the last accepted step (Hairer's `facold`).
    err_old: f64,
    /// Whether the step before was rejected (the next may not grow).
    rejected_last: bool,
    /// Whether `k[0]` holds `f(y)` of the current `y`.
    fsal: bool,
    pub(crate) counts: StepCounts,
    /// The error norm's sums per chunk, summed in order (kept, not allocated per step).
    partial: Vec<f64>,
}

impl Dopri5 {
    /// Buffers for a state of length `n`.
    pub fn new(n: usize, tol: Tolerances) -> Self {
        Dopri5 {
            k: std::array::from_fn(|_| vec![0.0; n]),
            stage: vec![0.0; n],
            y_new: vec![0.0; n],
            tol,
            err_old: 1e-4,
            rejected_last: false,
            fsal: false,
            counts: StepCounts::default(),
            partial: Vec::with_capacity(n.div_ceil(CHUNK)),
        }
    }

    /// What the run has taken so far.
    pub fn counts(&self) -> StepCounts {
        self.counts
    }

    /// Evaluates `f(y)` into `k[0]` unless the last stage of the step before left it there.
    fn ensure_k1<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, y: &[f64]) {
        if !self.fsal {
            sys.rhs(y, &mut self.k[0]);
            self.counts.rhs_evaluations += 1;
            self.fsal = true;
        }
    }

    /// Tells the stepper that `y` was changed from outside (the next step evaluates
    /// `f(y)` afresh instead of reusing the last stage).
    pub fn reset(&mut self) {
        self.fsal = false;
    }

    /// Hairer's first-step guess at `y`: a step whose explicit Euler error would be about
    /// the tolerance, from `f(y)` and a second-derivative estimate; at most `h_max`. RMS
    /// norms, as the error control's.
    pub fn initial_step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        y: &[f64],
        h_max: f64,
    ) -> f64 {
        self.ensure_k1(sys, y);
        let n = y.len().max(1) as f64;
        let tol = self.tol;
        let scale = |v: f64| tol.atol + tol.rtol * v.abs();
        let (mut dnf, mut dny) = (0.0, 0.0);
        for (yi, fi) in y.iter().zip(&self.k[0]) {
            let sk = scale(*yi);
            dnf += (fi / sk).powi(2);
            dny += (yi / sk).powi(2);
        }
        let (dnf, dny) = ((dnf / n).sqrt(), (dny / n).sqrt());
        let mut h = if dnf <= 1e-5 || dny <= 1e-5 {
            1e-6
        } else {
            0.01 * dny / dnf
        };
        h = h.min(h_max);
        for ((s, yi), fi) in self.stage.iter_mut().zip(y).zip(&self.k[0]) {
            *s = yi + h * fi;
        }
        let (f0, rest) = self.k.split_at_mut(1);
        sys.rhs(&self.stage, &mut rest[0]);
        self.counts.rhs_evaluations += 1;
        let mut der2 = 0.0;
        for ((f1, f0), yi) in rest[0].iter().zip(&f0[0]).zip(y) {
            der2 += ((f1 - f0) / scale(*yi)).powi(2);
        }
        let der2 = (der2 / n).sqrt() / h;
        let der12 = der2.max(dnf);
        let h1 = if der12 <= 1e-15 {
            (h * 1e-3).max(1e-6)
        } else {
            (0.01 / der12).powf(0.2)
        };
        (100.0 * h).min(h1).min(h_max)
    }

    /// Attempts a step of `h` from `y`: the six new stages, the fifth-order solution (kept
    /// until [`Dopri5::accept`]) and the RMS norm of the scaled error estimate (infinite
    /// when the new state is not finite).
    pub fn attempt<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, y: &[f64], h: f64) -> f64 {
        self.ensure_k1(sys, y);
        let rows: [&[f64]; 6] = [
            &[A21],
            &[A31, A32],
            &[A41, A42, A43],
            &[A51, A52, A53, A54],
            &[A61, A62, A63, A64, A65],
            &[A71, 0.0, A73, A74, A75, A76],
        ];
        for (s, row) in rows.iter().enumerate() {
            let (done, next) = self.k.split_at_mut(s + 1);
            // the last stage's state is the new solution (FSAL)
            let out = if s == 5 {
                &mut self.y_new
            } else {
                &mut self.stage
            };
            combine(out, y, h, row, done);
            sys.rhs(out, &mut next[0]);
            self.counts.rhs_evaluations += 1;
        }
        self.error_norm(y, h)
    }

    /// The RMS norm of `h (e1 k1 + e3 k3 + ... + e7 k7)` scaled by
    /// `atol + rtol max(|y|, |y_new|)`, summed over fixed chunks in order.
    fn error_norm(&mut self, y: &[f64], h: f64) -> f64 {
        let n = y.len();
        let Tolerances { rtol, atol } = self.tol;
        let k = &self.k;
        let y_new = &self.y_new;
        let chunk_sum = |c: usize| {
            let range = c * CHUNK..((c + 1) * CHUNK).min(n);
            let m = range.len();
            // the slices cut to the chunk, so that the loop runs without bounds checks
            let (y, y_new) = (&y[range.clone()][..m], &y_new[range.clone()][..m]);
            let [k1, k3, k4, k5, k6, k7] = [0, 2, 3, 4, 5, 6].map(|j| &k[j][range.clone()][..m]);
            let mut sum = 0.0;
            for i in 0..m {
                let e = h
                    * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
                let sk = atol + rtol * y[i].abs().max(y_new[i].abs());
                sum += (e / sk) * (e / sk);
            }
            sum
        };
        let chunks = n.div_ceil(CHUNK);
        let total: f64 = if n >= PARALLEL_LEN {
            let mut partial = std::mem::take(&mut self.partial);
            partial.resize(chunks, 0.0);
            partial
                .par_iter_mut()
                .enumerate()
                .for_each(|(c, p)| *p = chunk_sum(c));
            let total = partial.iter().sum();
            self.partial = partial;
            total
        } else {
            (0..chunks).map(chunk_sum).sum()
        };
        let norm = (total / n.max(1) as f64).sqrt();
        if norm.is_nan() {
            f64::INFINITY
        } else {
            norm
        }
    }

    /// The step to try after an attempt of `h` with error norm `err`, by Hairer's PI
    /// controller; an accepted step (`err <= 1`) also updates its memory.
    pub fn next_step(&mut self, h: f64, err: f64) -> f64 {
        if !err.is_finite() {
            return h * FAC_MIN;
        }
        let fac11 = err.powf(0.2 - 0.75 * BETA);
        if err <= 1.0 {
            let fac = fac11 / self.err_old.powf(BETA);
            let fac = (fac / SAFETY).clamp(1.0 / FAC_MAX, 1.0 / FAC_MIN);
            self.err_old = err.max(1e-4);
            let h_new = h / fac;
            if self.rejected_last {
                h_new.min(h)
            } else {
                h_new
            }
        } else {
            h / (fac11 / SAFETY).min(1.0 / FAC_MIN)
        }
    }

    /// Records the outcome of an attempt for the counters and the controller.
    pub fn record(&mut self, accepted: bool) {
        if accepted {
            self.counts.accepted += 1;
        } else {
            self.counts.rejected += 1;
        }
        self.rejected_last = !accepted;
    }

    /// The solution of the last attempt.
    pub fn y_new(&self) -> &[f64] {
        &self.y_new
    }

    /// The continuous extension of the last attempted step (from `y`, of size `h`) at
    /// `y + theta h`, `theta` in `[0, 1]`, into `out` (Hairer's `contd5`: order 4, equal to
    /// `y` and to the new solution at the ends).
    pub fn dense(&self, y: &[f64], h: f64, theta: f64, out: &mut [f64]) {
        let k = &self.k;
        let t1 = 1.0 - theta;
        for (i, o) in out.iter_mut().enumerate() {
            let diff = self.y_new[i] - y[i];
            let bspl = h * k[0][i] - diff;
            let r4 = diff - h * k[6][i] - bspl;
            let r5 = h
                * (D1 * k[0][i]
                    + D3 * k[2][i]
                    + D4 * k[3][i]
                    + D5 * k[4][i]
                    + D6 * k[5][i]
                    + D7 * k[6][i]);
            *o = y[i] + theta * (diff + t1 * (bspl + theta * (r4 + t1 * r5)));
        }
    }

    /// Entry `e` of the continuous extension of the last attempted step (from `y`, of
    /// size `h`) as a polynomial in `theta`, lowest power first:
    /// `y + theta diff + theta (1 - theta) bspl + theta^2 (1 - theta) r4
    /// + theta^2 (1 - theta)^2 r5`, expanded.
    pub fn extension(&self, y: &[f64], h: f64, e: usize) -> [f64; 5] {
        let k = &self.k;
        let diff = self.y_new[e] - y[e];
        let bspl = h * k[0][e] - diff;
        let r4 = diff - h * k[6][e] - bspl;
        let r5 = h
            * (D1 * k[0][e]
                + D3 * k[2][e]
                + D4 * k[3][e]
                + D5 * k[4][e]
                + D6 * k[5][e]
                + D7 * k[6][e]);
        [y[e], diff + bspl, -bspl + r4 + r5, -r4 - 2.0 * r5, r5]
    }

    /// Makes the last attempt the current state: `y` becomes the new solution and `f(y)`
    /// the last stage (FSAL).
    pub fn accept(&mut self, y: &mut [f64]) {
        y.copy_from_slice(&self.y_new);
        self.k.swap(0, 6);
        self.fsal = true;
    }
}

/// `out = y + h sum_j a_j k_j` over the stages done, elementwise (split over threads for
/// long states; the result does not depend on the split).
fn combine(out: &mut [f64], y: &[f64], h: f64, a: &[f64], k: &[Vec<f64>]) {
    let one = |(c, out): (usize, &mut [f64])| {
        let range = c * CHUNK..c * CHUNK + out.len();
        // one loop per number of stages, the stages' slices cut to the chunk: a plain
        // stream of multiply-adds that the compiler packs
        match a.len() {
            1 => combine_chunk::<1>(out, &y[range.clone()], h, a, k, range),
            2 => combine_chunk::<2>(out, &y[range.clone()], h, a, k, range),
            3 => combine_chunk::<3>(out, &y[range.clone()], h, a, k, range),
            4 => combine_chunk::<4>(out, &y[range.clone()], h, a, k, range),
            5 => combine_chunk::<5>(out, &y[range.clone()], h, a, k, range),
            _ => combine_chunk::<6>(out, &y[range.clone()], h, a, k, range),
        }
    };
    if out.len() >= PARALLEL_LEN {
        out.par_chunks_mut(CHUNK).enumerate().for_each(one);
    } else {
        out.chunks_mut(CHUNK).enumerate().for_each(one);
    }
}

/// [`combine`] on one chunk with `N` stages.
#[inline(always)]
fn combine_chunk<const N: usize>(
    out: &mut [f64],
    y: &[f64],
    h: f64,
    a: &[f64],
    k: &[Vec<f64>],
    range: std::ops::Range<usize>,
) {
    let n = out.len();
    let y = &y[..n];
    let a: [f64; N] = std::array::from_fn(|j| a[j]);
    let k: [&[f64]; N] = std::array::from_fn(|j| &k[j][range.clone()][..n]);
    for i in 0..n {
        let mut sum = 0.0;
        for j in 0..N {
            sum += a[j] * k[j][i];
        }
        out[i] = y[i] + h * sum;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `y'' = -y` as a first-order system.
    struct Oscillator;
    impl OdeSystem for Oscillator {
        fn len(&self) -> usize {
            2
        }
        fn rhs(&mut self, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
    }

    fn fixed_steps(n: usize, t: f64) -> (Vec<f64>, Dopri5) {
        let mut y = vec![1.0, 0.0];
        let mut dp = Dopri5::new(2, Tolerances::default());
        let h = t / n as f64;
        for _ in 0..n {
            dp.attempt(&mut Oscillator, &y, h);
            dp.accept(&mut y);
        }
        (y, dp)
    }

    fn exact(t: f64) -> [f64; 2] {
        [t.cos(), -t.sin()]
    }

    fn distance(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn fifth_order_at_fixed_steps() {
        let t = 2.0;
        let err = |n| distance(&fixed_steps(n, t).0, &exact(t));
        let ratio = err(20) / err(40);
        assert!((ratio - 32.0).abs() < 4.0, "successive error ratio {ratio}");
    }

    #[test]
    fn the_continuous_extension_is_of_order_four_and_meets_the_ends() {
        // one step of h from t = 0, read at theta = 0.4: the local error of the extension
        // is O(h^5), so halving h divides it by about 32
        let err = |h: f64| {
            let y = [1.0, 0.0];
            let mut dp = Dopri5::new(2, Tolerances::default());
            dp.attempt(&mut Oscillator, &y, h);
            let mut out = [0.0; 2];
            dp.dense(&y, h, 0.4, &mut out);
            let mut ends = [0.0; 2];
            dp.dense(&y, h, 1.0, &mut ends);
            assert_eq!(ends, [dp.y_new()[0], dp.y_new()[1]]);
            dp.dense(&y, h, 0.0, &mut ends);
            assert_eq!(ends, y);
            distance(&out, &exact(0.4 * h))
        };
        let ratio = err(0.2) / err(0.1);
        assert!((ratio - 32.0).abs() < 6.0, "local error ratio {ratio}");
    }

    #[test]
    fn the_continuous_extension_is_exact_for_a_constant_field() {
        // y' = c: every stage is c, so the extension must be y + theta h c, which asks
        // sum d_i = 0 of its coefficients
        struct Drift;
        impl OdeSystem for Drift {
            fn len(&self) -> usize {
                1
            }
            fn rhs(&mut self, _y: &[f64], dy: &mut [f64]) {
                dy[0] = 3.0;
            }
        }
        let mut dp = Dopri5::new(1, Tolerances::default());
        dp.attempt(&mut Drift, &[1.0], 0.5);
        let mut out = [0.0];
        dp.dense(&[1.0], 0.5, 0.3, &mut out);
        assert!((out[0] - 1.45).abs() < 1e-14, "{}", out[0]);
        let c = dp.extension(&[1.0], 0.5, 0);
        assert!((c[0] - 1.0).abs() < 1e-15 && (c[1] - 1.5).abs() < 1e-14);
        assert!(c[2..].iter().all(|v| v.abs() < 1e-14), "{c:?}");
    }

    #[test]
    fn the_error_estimate_is_the_difference_of_the_two_embedded_solutions() {
        // h sum e_i k_i is y5 - y4; on the oscillator y5 is far more accurate than y4, so
        // the estimate is about the local error of y4, of order h^5
        let err = |h: f64| {
            let y = [1.0, 0.0];
            let mut dp = Dopri5::new(
                2,
                Tolerances {
                    rtol: 0.0,
                    atol: 1.0,
                },
            );
            dp.attempt(&mut Oscillator, &y, h) * 2f64.sqrt()
        };
        let ratio = err(0.2) / err(0.1);
        assert!((ratio - 32.0).abs() < 6.0, "estimate ratio {ratio}");
    }

    #[test]
    fn controlled_steps_meet_the_tolerance_and_reject_when_the_first_step_is_too_long() {
        let tol = Tolerances {
            rtol: 1e-9,
            atol: 1e-12,
        };
        let mut dp = Dopri5::new(2, tol);
        let mut y = vec![1.0, 0.0];
        let (mut t, t_end) = (0.0, 10.0);
        // a deliberately long first step: the controller must reject it
        let mut h: f64 = 1.0;
        while t < t_end {
            h = h.min(t_end - t);
            let err = dp.attempt(&mut Oscillator, &y, h);
            let next = dp.next_step(h, err);
            dp.record(err <= 1.0);
            if err <= 1.0 {
                dp.accept(&mut y);
                t += h;
            }
            h = next;
        }
        let c = dp.counts();
        assert!(c.rejected >= 1, "{c:?}");
        assert_eq!(c.rhs_evaluations, 1 + 6 * (c.accepted + c.rejected));
        let e = distance(&y, &exact(t_end));
        assert!(e < 1e-7 && e > 1e-12, "global error {e}");
    }

    #[test]
    fn the_first_step_guess_is_of_the_tolerance_s_scale() {
        let mut dp = Dopri5::new(2, Tolerances::default());
        let h = dp.initial_step(&mut Oscillator, &[1.0, 0.0], 1.0);
        let err = dp.attempt(&mut Oscillator, &[1.0, 0.0], h);
        // within a few orders of magnitude of a step the controller would accept
        assert!(h > 1e-4 && h <= 1.0, "h {h}");
        assert!(err < 10.0, "err {err}");
    }
}
