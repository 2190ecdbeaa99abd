//! The numbers a campaign keeps of a run, folded in sample by sample so that a run of any
//! length takes constant memory: the same definitions as `bearingrs.campaign`'s metrics
//! computed from a whole trajectory.

use crate::trajectory::Trajectory;

/// Running metrics of one run over its samples. Equal when every number has the same bits
/// (a NaN convergence time equals itself).
#[derive(Debug, Clone, Copy)]
pub struct RunMetrics {
    /// Least distance between any two agents over the samples.
    pub min_distance: f64,
    /// The worst follower's position error at the last sample.
    pub final_position_error: f64,
    /// The worst follower's position error over the samples.
    pub max_position_error: f64,
    /// `max_t |q~_f(t)|`, every follower's error stacked.
    pub max_formation_error: f64,
    /// The largest rise of `V1` above its least earlier value, `max_k (V1_k - min_{j<=k}
    /// V1_j)`: 0 for a run along which `V1` never increases (Theorem 1 says it does not,
    /// up to the integration error).
    pub v1_max_rise: f64,
    /// The first sample time after which the worst position error stays below the
    /// tolerance (NaN when it is not below it at the last sample).
    pub convergence_time: f64,
    /// Samples folded in.
    pub samples: usize,
    /// Time of the last sample.
    pub t_last: f64,
    tolerance: f64,
    v1_least: f64,
}

impl PartialEq for RunMetrics {
    fn eq(&self, other: &Self) -> bool {
        let numbers = |m: &Self| {
            [
                m.min_distance,
                m.final_position_error,
                m.max_position_error,
                m.max_formation_error,
                m.v1_max_rise,
                m.convergence_time,
                m.t_last,
                m.tolerance,
                m.v1_least,
            ]
            .map(f64::to_bits)
        };
        self.samples == other.samples && numbers(self) == numbers(other)
    }
}

impl RunMetrics {
    /// Nothing seen yet; `tolerance` is the position error below which a run counts as
    /// converged.
    pub fn new(tolerance: f64) -> Self {
        RunMetrics {
            min_distance: f64::INFINITY,
            final_position_error: f64::NAN,
            max_position_error: f64::NEG_INFINITY,
            max_formation_error: f64::NEG_INFINITY,
            v1_max_rise: 0.0,
            convergence_time: f64::NAN,
            samples: 0,
            t_last: f64::NAN,
            tolerance,
            v1_least: f64::INFINITY,
        }
    }

    /// The convergence tolerance.
    pub fn tolerance(&self) -> f64 {
        self.tolerance
    }

    /// Folds in every sample held by `traj` (in order).
    pub fn fold(&mut self, traj: &Trajectory) {
        let nf = traj.n_followers;
        for k in 0..traj.len() {
            let t = traj.t[k];
            let errors = &traj.position_error[k * nf..(k + 1) * nf];
            let worst = errors.iter().copied().fold(f64::NEG_INFINITY, max_or_nan);
            let stacked = errors.iter().map(|e| e * e).sum::<f64>().sqrt();
            self.min_distance = self.min_distance.min(traj.min_distance[k]);
            self.final_position_error = worst;
            self.max_position_error = max_or_nan(self.max_position_error, worst);
            self.max_formation_error = max_or_nan(self.max_formation_error, stacked);
            let v1 = traj.v1[k];
            self.v1_least = self.v1_least.min(v1);
            self.v1_max_rise = self.v1_max_rise.max(v1 - self.v1_least);
            // a NaN error (no ordering) counts as not converged
            let below = worst.partial_cmp(&self.tolerance) == Some(std::cmp::Ordering::Less);
            if !below {
                self.convergence_time = f64::NAN;
            } else if self.convergence_time.is_nan() {
                self.convergence_time = t;
            }
            self.samples += 1;
            self.t_last = t;
        }
    }
}

/// The larger of two numbers, NaN when either is (as NumPy's `max`, unlike `f64::max`).
fn max_or_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(t: &[f64], errors: &[[f64; 2]], v1: &[f64]) -> Trajectory {
        Trajectory {
            n: 3,
            dim: 1,
            n_followers: 2,
            t: t.to_vec(),
            position_error: errors.iter().flatten().copied().collect(),
            min_distance: t.iter().map(|t| 1.0 + (t - 1.0).abs()).collect(),
            v1: v1.to_vec(),
            ..Default::default()
        }
    }

    #[test]
    fn folding_in_pieces_equals_folding_at_once_and_the_definitions() {
        let t = [0.0, 0.5, 1.0, 1.5, 2.0];
        let e = [[3.0, 4.0], [0.1, 0.2], [0.5, 2.0], [0.3, 0.1], [0.2, 0.05]];
        let v1 = [5.0, 2.0, 3.5, 1.0, 1.25];
        let whole = samples(&t, &e, &v1);
        let mut at_once = RunMetrics::new(1.0);
        at_once.fold(&whole);
        let mut pieces = RunMetrics::new(1.0);
        for k in 0..t.len() {
            pieces.fold(&samples(&t[k..=k], &e[k..=k], &v1[k..=k]));
        }
        assert_eq!(at_once, pieces);
        assert_eq!(at_once.min_distance, 1.0);
        assert_eq!(at_once.final_position_error, 0.2);
        assert_eq!(at_once.max_position_error, 4.0);
        assert_eq!(at_once.max_formation_error, 5.0);
        // V1 rises from 2 to 3.5 (1.5) and from 1 to 1.25
        assert_eq!(at_once.v1_max_rise, 1.5);
        // above the tolerance at t = 1.0 (2.0 >= 1), below from t = 1.5 on
        assert_eq!(at_once.convergence_time, 1.5);
        assert_eq!((at_once.samples, at_once.t_last), (5, 2.0));
    }

    #[test]
    fn a_run_not_below_the_tolerance_at_its_end_has_not_converged() {
        let mut m = RunMetrics::new(1.0);
        m.fold(&samples(
            &[0.0, 1.0],
            &[[0.1, 0.1], [0.1, f64::NAN]],
            &[1.0, 1.0],
        ));
        assert!(m.convergence_time.is_nan());
        let mut m = RunMetrics::new(1.0);
        m.fold(&samples(
            &[0.0, 1.0],
            &[[0.1, 0.1], [0.1, 0.2]],
            &[1.0, 0.5],
        ));
        assert_eq!((m.convergence_time, m.v1_max_rise), (0.0, 0.0));
    }
}
