//! bearing-linalg: the numerics under bearingrs that know nothing of formations. Sparse
//! matrices and their Cholesky factors (faer), symmetric eigen-solvers (Lanczos with proven
//! bounds, LOBPCG), smoothed-aggregation multigrid and preconditioned conjugate gradients,
//! Lyapunov and Riccati equations, a small dense simplex method, eigen and singular values
//! with bounded iterations, and a deterministic random number generator.
//!
//! Every iterative routine stops at a bound with an error that names it, gives the same bits
//! on any thread count, and takes memory it can say beforehand. That is why two of them are
//! written here rather than taken from a crate (the measurements behind this are in
//! `docs/performance.md`, "Solvers considered and not adopted"):
//!
//! - **The simplex method** ([`lp`]). The realisability programs need a vertex optimum
//!   accurate to rounding (margins are compared with `1e-9`), a result that depends on the
//!   input alone, and a pivot bound that ends in an error. Of the pure Rust LP crates,
//!   `minilp` is unmaintained and reports unbounded programs as optimal; `clarabel` is an
//!   interior-point method whose gap tolerance cannot resolve a `1e-9` margin and whose
//!   optimum is not a vertex; `microlp` is sound and faster on the sparse elastic program,
//!   but bounds its work by wall-clock time (not deterministic) and a stall guard rather
//!   than by a pivot count, works to a feasibility tolerance of `1e-7`, and needs a newer
//!   Rust than the workspace's minimum; `highs` builds C++. It is the first candidate should
//!   the dense tableau become the bottleneck.
//! - **Lanczos, LOBPCG and PCG** ([`eigen`], [`amg`]). faer's matrix-free
//!   `partial_self_adjoint_eigen` finds the largest-magnitude eigenvalues with neither a
//!   shift-invert nor a preconditioner (the clustered low end of a Laplacian then takes
//!   orders of magnitude more products than shift-invert Lanczos on the factor), reports an
//!   exhausted bound as "nothing converged" rather than an error, can loop when its start
//!   vector spans an invariant subspace, and holds a workspace of at least 64 vectors.
//!   faer's `conjugate_gradient` has no bound unless one is set, stops on the recurrence
//!   residual rather than the true one, and with the same V-cycle takes the same iterations
//!   as [`amg::pcg`]. faer supplies the sparse Cholesky factorisation and the dense kernels.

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
pub use rng::{keyed_uniform, Rng};
pub use sparse::CsrMatrix;
