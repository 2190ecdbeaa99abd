//! Sampled outputs of a simulation, flat row-major arrays in the user's agent numbering.

/// What a simulation recorded at each of its `K` samples.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Number of agents `n`.
    pub n: usize,
    /// Space dimension `d`.
    pub dim: usize,
    /// Number of followers `n_f`.
    pub n_followers: usize,
    /// Leader-system state dimension `w`.
    pub w: usize,
    /// Parameter count `r_i` of every follower.
    pub n_params: Vec<usize>,
    /// Sample times, `(K,)`.
    pub t: Vec<f64>,
    /// Positions of all agents, `(K, n, d)`.
    pub q: Vec<f64>,
    /// Velocities of all agents, `(K, n, d)` (leaders move with `v_c`).
    pub qdot: Vec<f64>,
    /// Target positions `q*`, `(K, n, d)` (leaders' targets are their positions).
    pub target: Vec<f64>,
    /// Leader-system state, `(K, w)`.
    pub eta: Vec<f64>,
    /// Observer states, `(K, n_f, w)`.
    pub eta_hat: Vec<f64>,
    /// Sliding variables `s_i`, `(K, n_f, d)`.
    pub s: Vec<f64>,
    /// Control inputs `tau_i`, `(K, n_f, d)`.
    pub tau: Vec<f64>,
    /// Parameter estimates of all followers concatenated, `(K, sum r_i)`.
    pub theta_hat: Vec<f64>,
    /// `|q_i - q*_i|` of every follower, `(K, n_f)`.
    pub position_error: Vec<f64>,
    /// Least distance over all pairs of agents, `(K,)`.
    pub min_distance: Vec<f64>,
    /// `V1 = s^T M s + theta_tilde^T Lambda_theta^{-1} theta_tilde`, `(K,)`.
    pub v1: Vec<f64>,
    /// `V2 = eta_tilde^T P_f eta_tilde`, `(K,)` (NaN where `P_f` is not available).
    pub v2: Vec<f64>,
}

impl Trajectory {
    /// Number of samples `K`.
    pub fn len(&self) -> usize {
        self.t.len()
    }
    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }
    /// Bytes one sample takes in memory.
    pub fn bytes_per_sample(n: usize, nf: usize, d: usize, w: usize, r_total: usize) -> usize {
        8 * (1 + 3 * n * d + w + nf * w + 2 * nf * d + r_total + nf + 3)
    }
}
