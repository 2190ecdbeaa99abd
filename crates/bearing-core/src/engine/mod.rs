//! The closed loop in motion: the distributed observer and adaptive law, RK4, the
//! simulation driver and the watched (interruptible) run.

pub mod closed_loop;
pub mod communication;
pub mod dense_run;
pub mod dopri5;
pub mod ensemble;
pub mod events;
pub mod heap;
pub mod integrate;
pub mod options;
pub mod pair;
pub mod prepared;
pub mod run_metrics;
mod sampler;
pub mod simulate;
pub mod stability;
pub mod watch;
