//! Sampled outputs of a simulation, flat row-major arrays in the user's agent numbering.

/// What a simulation recorded at each of its `K` samples.
///
/// Two trajectories are equal when they hold the same numbers bit for bit (so a `V2` left
/// out, NaN, equals itself): the equality that determinism claims are about.
#[derive(Debug, Clone, Default)]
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

impl PartialEq for Trajectory {
    fn eq(&self, other: &Self) -> bool {
        fn bits(a: &[f64], b: &[f64]) -> bool {
            a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
        }
        (self.n, self.dim, self.n_followers, self.w)
            == (other.n, other.dim, other.n_followers, other.w)
            && self.n_params == other.n_params
            && [
                (&self.t, &other.t),
                (&self.q, &other.q),
                (&self.qdot, &other.qdot),
                (&self.target, &other.target),
                (&self.eta, &other.eta),
                (&self.eta_hat, &other.eta_hat),
                (&self.s, &other.s),
                (&self.tau, &other.tau),
                (&self.theta_hat, &other.theta_hat),
                (&self.position_error, &other.position_error),
                (&self.min_distance, &other.min_distance),
                (&self.v1, &other.v1),
                (&self.v2, &other.v2),
            ]
            .iter()
            .all(|(a, b)| bits(a, b))
    }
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
    /// Keeps the first `k` samples (a no-op when there are at most `k`).
    pub fn truncate(&mut self, k: usize) {
        let (n, d, nf, w) = (self.n, self.dim, self.n_followers, self.w);
        let r: usize = self.n_params.iter().sum();
        self.t.truncate(k);
        self.q.truncate(k * n * d);
        self.qdot.truncate(k * n * d);
        self.target.truncate(k * n * d);
        self.eta.truncate(k * w);
        self.eta_hat.truncate(k * nf * w);
        self.s.truncate(k * nf * d);
        self.tau.truncate(k * nf * d);
        self.theta_hat.truncate(k * r);
        self.position_error.truncate(k * nf);
        self.min_distance.truncate(k);
        self.v1.truncate(k);
        self.v2.truncate(k);
    }

    /// The first follower slot whose last recorded output (target, `s`, `tau`, position
    /// error) is not finite, or `Some(0)` for a non-finite least distance or `V1`; `None`
    /// when the last sample is finite. `V2` is left out: it is NaN by design where `P_f` is
    /// not available.
    pub fn last_sample_non_finite(&self) -> Option<usize> {
        let k = self.len();
        if k == 0 {
            return None;
        }
        let (n, d, nf) = (self.n, self.dim, self.n_followers);
        // the follower slot of the last sample's first non-finite entry, `width` entries a
        // follower
        let bad = |v: &[f64], width: usize| {
            v[(k - 1) * nf * width..k * nf * width]
                .iter()
                .position(|x| !x.is_finite())
                .map(|i| i / width)
        };
        if let Some(i) = bad(&self.s, d)
            .or_else(|| bad(&self.tau, d))
            .or_else(|| bad(&self.position_error, 1))
        {
            return Some(i);
        }
        let target_bad = self.target[(k - 1) * n * d..k * n * d]
            .iter()
            .any(|x| !x.is_finite());
        if target_bad || !self.min_distance[k - 1].is_finite() || !self.v1[k - 1].is_finite() {
            return Some(0);
        }
        None
    }

    /// Bytes one sample takes in memory.
    pub fn bytes_per_sample(n: usize, nf: usize, d: usize, w: usize, r_total: usize) -> usize {
        8 * (1 + 3 * n * d + w + nf * w + 2 * nf * d + r_total + nf + 3)
    }
}
