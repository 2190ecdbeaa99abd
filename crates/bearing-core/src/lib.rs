//! bearing-core: collision-free bearing-driven formation tracking for heterogeneous
//! Euler-Lagrange agents (Cheng, Guay, Wang, Che). Pure Rust; the Python bindings live in
//! `bearing-py`, the paper-agnostic numerics in `bearing-linalg`.
//!
//! Three floors over a ground floor:
//! - [`paper`]: the paper's objects (formation, Laplacians, target, leader system, models,
//!   controller, scenario);
//! - [`analysis`]: what the paper proves, computed (assumption checks, the Proposition 1
//!   certificate, realisability, energies, observer bounds);
//! - [`engine`]: the closed loop in motion (law, RK4, simulation, watched runs, trajectory);
//! - ground floor: [`error`], [`limits`], [`memory`], [`distance`], [`trig`] and
//!   [`trajectory`] (the samples a run records, which a divergence error carries); the
//!   canonical problems ([`generators`], [`problems`]) and test helpers ([`testing`]) sit
//!   beside them.

pub mod analysis;
pub mod distance;
pub mod engine;
pub mod error;
pub mod generators;
pub mod limits;
pub mod memory;
pub mod paper;
pub mod problems;
pub mod testing;
pub mod trajectory;
pub mod trig;

pub use engine::simulate::{simulate, Progress, SimOptions};
pub use engine::watch::simulate_watched;
pub use error::{CoreError, Result};
pub use paper::control::Controller;
pub use paper::formation::Formation;
pub use paper::leader::LeaderSystem;
pub use paper::models::kinds::*;
pub use paper::models::{ElModel, Model, ModelKind, RegressorArgs};
pub use paper::scenario::{Initial, InitialObserver, InitialParameters, InitialVelocity, Scenario};
pub use trajectory::Trajectory;
