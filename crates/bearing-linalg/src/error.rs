//! Errors of the numerical routines; `bearing-core` turns each into its own `LinalgError`.

use thiserror::Error;

/// Every way a routine of this crate can refuse or fail.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LinalgError {
    /// An input is malformed: wrong size, non-finite, not symmetric, not definite.
    #[error("{field}: {message}")]
    InvalidInput {
        /// The argument (with index where it applies).
        field: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The Riccati equation `P S^T + S P - P F^T F P + I = 0` has no acceptable solution.
    #[error("Riccati equation: {message}")]
    Riccati {
        /// What failed (detectability, residual, definiteness).
        message: String,
    },
    /// A routine failed (singular system, no convergence within its bound).
    #[error("{routine}: {message}")]
    Numerical {
        /// The routine that failed.
        routine: String,
        /// Why.
        message: String,
    },
}

impl LinalgError {
    /// Shorthand for [`LinalgError::InvalidInput`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        LinalgError::InvalidInput {
            field: field.into(),
            message: message.into(),
        }
    }

    /// Shorthand for [`LinalgError::Numerical`].
    pub fn numerical(routine: impl Into<String>, message: impl Into<String>) -> Self {
        LinalgError::Numerical {
            routine: routine.into(),
            message: message.into(),
        }
    }
}

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, LinalgError>;
