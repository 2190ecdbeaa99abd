//! Classical fixed-step fourth-order Runge-Kutta for one coupled autonomous ODE.

/// An autonomous ODE `y' = f(y)` whose right-hand side may use internal scratch space.
pub trait OdeSystem {
    /// Length of the state vector.
    fn len(&self) -> usize;
    /// Whether the state is empty.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Writes `f(y)` into `dy`.
    fn rhs(&mut self, y: &[f64], dy: &mut [f64]);
}

/// RK4 with three preallocated buffers: each stage is evaluated for the whole state before
/// the next begins, and nothing is allocated per step.
#[derive(Debug, Clone)]
pub struct Rk4 {
    k: Vec<f64>,
    stage: Vec<f64>,
    acc: Vec<f64>,
}

impl Rk4 {
    /// Buffers for a state of length `n`.
    pub fn new(n: usize) -> Self {
        Rk4 {
            k: vec![0.0; n],
            stage: vec![0.0; n],
            acc: vec![0.0; n],
        }
    }

    /// Advances `y` by one step `dt`:
    /// `y + dt/6 (k1 + 2 k2 + 2 k3 + k4)`.
    pub fn step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, y: &mut [f64], dt: f64) {
        self.stages(sys, y, dt);
        y.copy_from_slice(&self.acc);
    }

    /// Writes one step from `y` into `next` without touching `y`, and tells whether every
    /// entry of `next` is finite (checked in the same pass, so divergence costs nothing to
    /// detect and the last finite state survives it).
    pub fn step_into<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        y: &[f64],
        next: &mut [f64],
        dt: f64,
    ) -> bool {
        self.stages(sys, y, dt);
        let mut finite = true;
        for i in 0..y.len() {
            next[i] = self.acc[i];
            finite &= next[i].is_finite();
        }
        finite
    }

    /// The four stages; the new state is left in `acc`.
    fn stages<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, y: &[f64], dt: f64) {
        let (h2, h3, h6) = (0.5 * dt, dt / 3.0, dt / 6.0);
        sys.rhs(y, &mut self.k);
        for i in 0..y.len() {
            self.acc[i] = y[i] + h6 * self.k[i];
            self.stage[i] = y[i] + h2 * self.k[i];
        }
        sys.rhs(&self.stage, &mut self.k);
        for i in 0..y.len() {
            self.acc[i] += h3 * self.k[i];
            self.stage[i] = y[i] + h2 * self.k[i];
        }
        sys.rhs(&self.stage, &mut self.k);
        for i in 0..y.len() {
            self.acc[i] += h3 * self.k[i];
            self.stage[i] = y[i] + dt * self.k[i];
        }
        sys.rhs(&self.stage, &mut self.k);
        for i in 0..y.len() {
            self.acc[i] += h6 * self.k[i];
        }
    }
}

/// Estimates the spectral radius of the Jacobian of `f` at `y` by power iteration on
/// finite-difference Jacobian-vector products (no Jacobian is formed).
pub fn jacobian_spectral_radius<S: OdeSystem + ?Sized>(
    sys: &mut S,
    y: &[f64],
    iterations: usize,
) -> f64 {
    let n = y.len();
    let mut rng = bearing_linalg::Rng::new(17);
    let mut v = rng.vec(n, 1.0);
    let norm = |x: &[f64]| x.iter().map(|a| a * a).sum::<f64>().sqrt();
    let scale = 1.0 + norm(y) / (n as f64).sqrt();
    let mut f0 = vec![0.0; n];
    let mut f1 = vec![0.0; n];
    let mut yp = vec![0.0; n];
    sys.rhs(y, &mut f0);
    let mut estimate: f64 = 0.0;
    for it in 0..iterations {
        let nv = norm(&v);
        if !(nv.is_finite() && nv > 0.0) {
            break;
        }
        let eps = 1e-7 * scale;
        for i in 0..n {
            v[i] /= nv;
            yp[i] = y[i] + eps * v[i];
        }
        sys.rhs(&yp, &mut f1);
        for i in 0..n {
            v[i] = (f1[i] - f0[i]) / eps;
        }
        // |J^k v| oscillates for complex dominant pairs; the late maximum is a safe bound.
        if it >= iterations / 2 {
            estimate = estimate.max(norm(&v));
        }
    }
    estimate
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Quadrature;
    impl OdeSystem for Quadrature {
        fn len(&self) -> usize {
            2
        }
        fn rhs(&mut self, y: &[f64], dy: &mut [f64]) {
            dy[0] = 1.0;
            dy[1] = 4.0 * y[0].powi(3) - 3.0 * y[0] * y[0] + 1.0;
        }
    }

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

    #[test]
    fn exact_on_cubic_quadrature() {
        // RK4 reduces to Simpson's rule on y' = p(t), exact for cubic p.
        let (mut rk, mut y) = (Rk4::new(2), [0.0, 0.0]);
        for _ in 0..7 {
            rk.step(&mut Quadrature, &mut y, 0.3);
        }
        let t: f64 = 2.1;
        assert!((y[1] - (t.powi(4) - t.powi(3) + t)).abs() < 1e-12);
    }

    #[test]
    fn fourth_order_on_the_oscillator() {
        let err = |n: usize| {
            let (mut rk, mut y) = (Rk4::new(2), [1.0, 0.0]);
            for _ in 0..n {
                rk.step(&mut Oscillator, &mut y, 2.0 / n as f64);
            }
            ((y[0] - 2f64.cos()).powi(2) + (y[1] + 2f64.sin()).powi(2)).sqrt()
        };
        let ratio = err(40) / err(80);
        assert!((ratio - 16.0).abs() < 0.5, "ratio {ratio}");
    }
}
