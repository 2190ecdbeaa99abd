//! bearing-linalg: the numerics under bearingrs that know nothing of formations. Sparse
//! matrices and their Cholesky factors (faer), symmetric eigen-solvers (Lanczos with proven
//! bounds, LOBPCG), smoothed-aggregation multigrid and preconditioned conjugate gradients,
//! Lyapunov and Riccati equations, a small dense simplex method, eigen and singular values
//! with bounded iterations, and a deterministic random number generator.

pub mod amg;
pub mod cholesky;
pub mod eigen;
pub mod error;
pub mod lp;
pub mod lyapunov;
pub mod riccati;
pub mod rng;
pub mod sparse;
pub mod spectral;
pub mod test_problems;

pub use error::{LinalgError, Result};
pub use rng::Rng;
pub use sparse::CsrMatrix;
