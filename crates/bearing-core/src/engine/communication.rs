//! Communication as it is (`docs/communication.md`): what each follower receives and
//! measures of its neighbours when links are sampled, delayed, lossy or noisy and the graph
//! switches, and the run of the closed loop with it.
//!
//! The law is the paper's, evaluated on the received values
//! ([`crate::engine::closed_loop::Received`]); this module decides, step by step and stage by
//! stage, what those values are. The ideal case never comes here: a run without
//! communication options is the plain run.

mod history;
mod plan;
mod run;

pub use run::simulate_communicating;

/// When each follower samples, relative to the period.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Offsets {
    /// Every follower samples at the same instants.
    #[default]
    Zero,
    /// Drawn per agent from the seed, in whole steps within the period.
    Random,
    /// One offset per agent in seconds (the leaders' are not read).
    Given(Vec<f64>),
}

/// How long what a follower uses has been on its way.
#[derive(Debug, Clone, PartialEq)]
pub enum Delay {
    /// The same delay (seconds) on every link.
    Uniform(f64),
    /// Per directed link `(i, j, tau)`: follower `i` receives from `j` after `tau` seconds;
    /// links not listed have none.
    PerLink(Vec<(usize, usize, f64)>),
}

impl Default for Delay {
    fn default() -> Self {
        Delay::Uniform(0.0)
    }
}

/// The distribution of measurement noise (of unit variance, scaled by the noise level).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Noise {
    /// Standard normal, by Box-Muller.
    #[default]
    Gaussian,
    /// Uniform in `[-sqrt(3), sqrt(3)]`.
    Uniform,
}

/// Links of the formation's graph going down and coming back at `time`.
#[derive(Debug, Clone, PartialEq)]
pub struct Switch {
    /// When (seconds; a whole number of steps).
    pub time: f64,
    /// Undirected links `(a, b)` that go down.
    pub remove: Vec<(usize, usize)>,
    /// Undirected links `(a, b)` that come back.
    pub add: Vec<(usize, usize)>,
}

/// What the followers receive and measure of their neighbours. The default is the paper's
/// ideal case: continuous, exact and instant over a fixed graph.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Communication {
    /// Sampling period (seconds; a whole number of steps), or continuous.
    pub period: Option<f64>,
    /// The followers' sampling offsets.
    pub offsets: Offsets,
    /// Delays of the links.
    pub delay: Delay,
    /// Probability that a transmission of `eta_hat_j` is lost (with sampling).
    pub loss: f64,
    /// Standard deviations of the noise on each coordinate of a measured relative
    /// position and velocity (with sampling).
    pub position_noise: f64,
    /// See `position_noise`.
    pub velocity_noise: f64,
    /// Their distribution.
    pub noise: Noise,
    /// Link failures and recoveries.
    pub schedule: Vec<Switch>,
    /// Seed of every random draw.
    pub seed: u64,
}

impl Communication {
    /// Whether this is the paper's ideal case.
    pub fn is_ideal(&self) -> bool {
        let no_delay = match &self.delay {
            Delay::Uniform(t) => *t == 0.0,
            Delay::PerLink(v) => v.iter().all(|l| l.2 == 0.0),
        };
        self.period.is_none()
            && no_delay
            && self.loss == 0.0
            && self.position_noise == 0.0
            && self.velocity_noise == 0.0
            && self.schedule.is_empty()
    }
}

/// `f(start, chunk)` over consecutive chunks of `out` (`start` the chunk's first index),
/// split over the threads for long states: elementwise passes, so the result does not
/// depend on the split.
pub(crate) fn elementwise(out: &mut [f64], f: impl Fn(usize, &mut [f64]) + Sync) {
    use crate::engine::dopri5::{CHUNK, PARALLEL_LEN};
    use rayon::prelude::*;
    let one = |(c, chunk): (usize, &mut [f64])| f(c * CHUNK, chunk);
    if out.len() >= PARALLEL_LEN {
        out.par_chunks_mut(CHUNK).enumerate().for_each(one);
    } else {
        out.chunks_mut(CHUNK).enumerate().for_each(one);
    }
}

/// The purposes of the keyed draws (`docs/communication.md`).
pub(crate) mod purpose {
    pub const LOSS: u64 = 1;
    pub const POSITION: u64 = 2;
    pub const VELOCITY: u64 = 3;
    pub const OFFSET: u64 = 4;
}

/// A keyed uniform draw: `(seed, purpose, i, j, k, index)`.
pub(crate) fn draw(seed: u64, purpose: u64, i: usize, j: usize, k: usize, index: usize) -> f64 {
    bearing_linalg::keyed_uniform(seed, &[purpose, i as u64, j as u64, k as u64, index as u64])
}

/// A draw of zero mean and unit variance for coordinate `c`.
pub(crate) fn standard(noise: Noise, key: (u64, u64, usize, usize, usize), c: usize) -> f64 {
    let (seed, purpose, i, j, k) = key;
    match noise {
        Noise::Gaussian => {
            let u1 = draw(seed, purpose, i, j, k, 2 * c);
            let u2 = draw(seed, purpose, i, j, k, 2 * c + 1);
            (-2.0 * (1.0 - u1).ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        }
        Noise::Uniform => 3f64.sqrt() * (2.0 * draw(seed, purpose, i, j, k, 2 * c) - 1.0),
    }
}

#[cfg(test)]
mod tests;
