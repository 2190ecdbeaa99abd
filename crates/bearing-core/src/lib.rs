//! bearing-core: collision-free bearing-driven formation tracking for heterogeneous
//! Euler-Lagrange agents (Cheng, Guay, Wang, Che). Pure Rust; the Python bindings live in
//! `bearing-py`.

pub mod certificate;
pub mod check;
pub mod closed_loop;
pub mod control;
pub mod distance;
pub mod energy;
pub mod error;
pub mod formation;
pub mod generators;
pub mod heap;
pub mod integrate;
pub mod laplacian;
pub mod leader;
pub mod memory;
pub mod models;
pub mod observer_bounds;
pub mod pair;
pub mod problems;
pub mod realisability;
pub mod scenario;
pub mod simulate;
pub mod target;
pub mod testing;
pub mod trajectory;
pub mod trig;
pub mod watch;

pub use control::Controller;
pub use error::{CoreError, Result};
pub use formation::Formation;
pub use leader::LeaderSystem;
pub use models::{ConsistentPlanar, ElModel, Model, PointMass, SeedPlanar};
pub use scenario::{Initial, InitialObserver, InitialParameters, InitialVelocity, Scenario};
pub use simulate::{simulate, Progress, SimOptions};
pub use trajectory::Trajectory;
pub use watch::simulate_watched;
