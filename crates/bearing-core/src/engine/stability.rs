//! How large a step RK4 can take on a closed loop: the estimate a diverged run suggests.

use crate::paper::models::ElModel;
use crate::paper::scenario::Scenario;
use nalgebra::DMatrix;

/// RK4's stability region reaches about 2.78 along the negative real axis and 2.83 along
/// the imaginary axis; a margin below both.
pub(crate) const RK4_STABILITY_RADIUS: f64 = 2.5;

/// A step size estimated to keep RK4 stable: RK4's real stability interval is about 2.78,
/// divided by the fastest rate of the linear part of the closed loop (formation, observer,
/// sliding-variable damping, leader system).
pub fn suggested_step(sc: &Scenario, p: &DMatrix<f64>) -> f64 {
    let fm = &sc.formation;
    let max_degree = fm.adjacency().iter().map(|a| a.len()).max().unwrap_or(1) as f64;
    // Gershgorin: lambda_max(B_ff), lambda_max(L_ff) <= 2 max degree.
    let formation_rate = 2.0 * max_degree;
    let lf = p * sc.leader.f().transpose() * sc.leader.f();
    let observer_rate =
        sc.controller.observer_gain() * 2.0 * max_degree * lf.norm() + sc.leader.s().norm();
    let sliding_rate = sc
        .models
        .iter()
        .enumerate()
        .map(|(i, m)| sc.controller.k_s_of(i).norm() / m.inertia_lower_bound())
        .fold(0.0, f64::max);
    RK4_STABILITY_RADIUS
        / formation_rate
            .max(observer_rate)
            .max(sliding_rate)
            .max(1e-12)
}
