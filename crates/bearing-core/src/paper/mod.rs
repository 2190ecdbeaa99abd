//! The paper's objects: the formation and its Laplacians, the target formation, the
//! leader exosystem, the Euler-Lagrange models, the controller and the scenario that joins them.

pub mod control;
pub mod formation;
pub mod laplacian;
pub mod leader;
pub mod models;
pub mod scenario;
pub mod target;
