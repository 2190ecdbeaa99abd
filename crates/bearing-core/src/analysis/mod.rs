//! What the paper proves about a scenario, computed: the assumptions checked, the
//! Proposition 1 certificate, realisability, the Lyapunov energies and the observer bounds.

pub mod certificate;
pub mod check;
pub mod energy;
pub mod observer_bounds;
pub mod realisability;
