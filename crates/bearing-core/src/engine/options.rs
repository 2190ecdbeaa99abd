//! How to run a simulation: final time, step, sampling, the memory budget of the samples
//! and whether `V2` is evaluated.

use crate::analysis::energy::V2_FOLLOWER_LIMIT;
use crate::error::{CoreError, Result};

/// Default bound on the memory the samples may take: 8 GiB.
pub const DEFAULT_MAX_OUTPUT_BYTES: usize = 8 << 30;

/// Number of RK4 steps of `dt` that reach `t_final`: `ceil(t_final / dt)`, forgiving the
/// rounding of `t_final / dt` (`0.3 / 0.1` is `2.9999999999999996`, three steps, not four).
/// The one definition, which the Python settings read too.
pub fn step_count(t_final: f64, dt: f64) -> usize {
    (t_final / dt - 1e-9).ceil().max(0.0) as usize
}

/// How to run a simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimOptions {
    /// Final time (`>= 0`).
    pub t_final: f64,
    /// Step size (`> 0`).
    pub dt: f64,
    /// Record every `sample_every`-th step (`>= 1`); the last step is always recorded.
    pub sample_every: usize,
    /// Refuse runs whose samples would take more memory than this.
    pub max_output_bytes: usize,
    /// Whether `V2` is evaluated at every sample (NaN where it is not).
    pub v2: V2Along,
}

/// Whether a run evaluates the observer's Lyapunov function `V2` at its samples. `V2` needs
/// the eigenbasis of `L_ff` (`n_f^2` memory, a dense eigen-decomposition at set-up) and
/// `n_f^2 w` work per sample, so it is evaluated by default only for small formations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum V2Along {
    /// Up to [`V2_CHEAP_FOLLOWERS`] followers.
    WhereCheap,
    /// Always; refused above [`V2_FOLLOWER_LIMIT`] followers.
    Always,
    /// Never.
    Never,
}

/// Up to this many followers `V2` costs at most about what an RK4 step does per sample
/// (`n_f^2 w` against roughly `2400 n_f` operations), and its eigenbasis a few ms.
pub const V2_CHEAP_FOLLOWERS: usize = 64;

impl V2Along {
    /// Whether a run of `n_followers` followers evaluates `V2`.
    pub fn evaluates(self, n_followers: usize) -> Result<bool> {
        match self {
            V2Along::WhereCheap => Ok(n_followers <= V2_CHEAP_FOLLOWERS),
            V2Along::Never => Ok(false),
            V2Along::Always if n_followers > V2_FOLLOWER_LIMIT => Err(CoreError::invalid(
                "diagnostics",
                format!(
                    "V2 is evaluated along a run of at most {V2_FOLLOWER_LIMIT} followers \
                     (its eigenbasis takes n_f^2 memory); this formation has {n_followers}"
                ),
            )),
            V2Along::Always => Ok(true),
        }
    }
}

impl SimOptions {
    /// Options with the default memory bound.
    pub fn new(t_final: f64, dt: f64, sample_every: usize) -> Self {
        SimOptions {
            t_final,
            dt,
            sample_every,
            max_output_bytes: DEFAULT_MAX_OUTPUT_BYTES,
            v2: V2Along::WhereCheap,
        }
    }

    /// Number of RK4 steps: [`step_count`].
    pub fn n_steps(&self) -> usize {
        step_count(self.t_final, self.dt)
    }

    /// Number of samples including the initial state.
    pub fn n_samples(&self) -> usize {
        let n = self.n_steps();
        n / self.sample_every + 1 + usize::from(n % self.sample_every != 0)
    }

    pub(crate) fn check(&self) -> Result<()> {
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(CoreError::invalid(
                "dt",
                format!("{}; expected a finite dt > 0", self.dt),
            ));
        }
        if !(self.t_final.is_finite() && self.t_final >= 0.0) {
            return Err(CoreError::invalid(
                "t_final",
                format!("{}; expected a finite t_final >= 0", self.t_final),
            ));
        }
        if self.sample_every < 1 {
            return Err(CoreError::invalid("sample_every", "0; expected >= 1"));
        }
        if self.t_final / self.dt > 1e12 {
            return Err(CoreError::invalid(
                "dt",
                format!(
                    "t_final / dt = {:.3e} steps; expected at most 1e12",
                    self.t_final / self.dt
                ),
            ));
        }
        Ok(())
    }
}
