//! Structured errors of the core; the bindings map each variant to one Python exception.

use crate::trajectory::Trajectory;
use thiserror::Error;

/// Every way a core computation can refuse or fail.
#[derive(Debug, Clone, Error)]
pub enum CoreError {
    /// An input is malformed: wrong size, non-finite, out of range, inconsistent.
    #[error("{field}: {message}")]
    InvalidInput {
        /// The argument (with index where it applies), e.g. `bearings[3]`.
        field: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// One of the paper's assumptions fails, so the design does not apply.
    #[error("{assumption}: {message}")]
    AssumptionViolated {
        /// Which assumption, e.g. `Assumption 1 (B_ff nonsingular)`.
        assumption: String,
        /// The number that fails and why.
        message: String,
    },
    /// The Riccati equation `P S^T + S P - P F^T F P + I = 0` has no acceptable solution.
    #[error("Riccati equation: {message}")]
    Riccati {
        /// What failed (detectability, residual, definiteness).
        message: String,
    },
    /// A state became non-finite during a simulation; `partial` holds the samples so far.
    #[error(
        "simulation diverged at t = {}: the state of follower {follower} is not finite; \
         a step of dt <= {suggested_dt:.3e} should be stable",
        significant(*time)
    )]
    Diverged {
        /// Time of the step at which the state stopped being finite.
        time: f64,
        /// The first follower (user numbering) with a non-finite state.
        follower: usize,
        /// A step size estimated to be stable for this scenario.
        suggested_dt: f64,
        /// The samples computed before the divergence.
        partial: Box<Trajectory>,
    },
    /// The caller asked the simulation to stop (e.g. Ctrl-C); `partial` holds the samples.
    #[error("simulation interrupted at t = {}", significant(*time))]
    Interrupted {
        /// Time reached.
        time: f64,
        /// The samples computed before the interruption.
        partial: Box<Trajectory>,
    },
    /// Memory for `field` could not be had: the request is over what the process can get
    /// (free memory, `ulimit -v`, the cgroup's limit), or the allocation itself failed.
    #[error(
        "{field}: out of memory: {:.3} GB needed{}",
        *bytes as f64 / 1e9,
        match available {
            Some(a) => format!(", {:.3} GB available to this process", *a as f64 / 1e9),
            None => String::new(),
        }
    )]
    OutOfMemory {
        /// The argument whose size asked for the memory, e.g. `sample_every` or `dim`.
        field: String,
        /// Bytes requested (`usize::MAX` when the count itself overflows).
        bytes: usize,
        /// Bytes the process could still get, where the system says.
        available: Option<u64>,
    },
    /// The caller asked a long computation other than a simulation to stop (e.g. Ctrl-C
    /// during `check`).
    #[error("{routine}: stopped by the caller")]
    Cancelled {
        /// What was stopped.
        routine: String,
    },
    /// A linear-algebra routine failed (singular system, no convergence within its bound).
    #[error("{routine}: {message}")]
    Numerical {
        /// The routine that failed.
        routine: String,
        /// Why.
        message: String,
    },
}

impl CoreError {
    /// Shorthand for [`CoreError::InvalidInput`].
    pub fn invalid(field: impl Into<String>, message: impl Into<String>) -> Self {
        CoreError::InvalidInput {
            field: field.into(),
            message: message.into(),
        }
    }

    /// The error of member `k` of an ensemble: an input error's field is prefixed with
    /// `members[k].` so that the message says which member was refused.
    pub fn for_member(self, k: usize) -> Self {
        match self {
            CoreError::InvalidInput { field, message } => CoreError::InvalidInput {
                field: format!("members[{k}].{field}"),
                message,
            },
            other => other,
        }
    }

    /// Shorthand for [`CoreError::Numerical`].
    pub fn numerical(routine: impl Into<String>, message: impl Into<String>) -> Self {
        CoreError::Numerical {
            routine: routine.into(),
            message: message.into(),
        }
    }
}

impl From<bearing_linalg::LinalgError> for CoreError {
    /// Each numerical failure keeps its kind, field names and message.
    fn from(e: bearing_linalg::LinalgError) -> Self {
        use bearing_linalg::LinalgError as L;
        match e {
            L::InvalidInput { field, message } => CoreError::InvalidInput { field, message },
            L::Riccati { message } => CoreError::Riccati { message },
            L::Numerical { routine, message } => CoreError::Numerical { routine, message },
        }
    }
}

/// Result alias of the core.
pub type Result<T> = std::result::Result<T, CoreError>;

/// `x` with 6 significant digits, as C's `%.6g` (a time such as `12.345000000000001` reads
/// `12.345`).
pub fn significant(x: f64) -> String {
    if !x.is_finite() || x == 0.0 {
        return format!("{x}");
    }
    let exponent = x.abs().log10().floor() as i32;
    if (-4..6).contains(&exponent) {
        let decimals = (5 - exponent).max(0) as usize;
        let text = format!("{x:.decimals$}");
        let text = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            text
        };
        return text;
    }
    let text = format!("{x:.5e}");
    let (mantissa, exp) = text.split_once('e').unwrap_or((&text, "0"));
    let mantissa = if mantissa.contains('.') {
        mantissa.trim_end_matches('0').trim_end_matches('.')
    } else {
        mantissa
    };
    format!("{mantissa}e{exp}")
}

#[cfg(test)]
mod significant_tests {
    use super::significant;

    #[test]
    fn six_significant_digits_as_printf_g() {
        for (x, want) in [
            (1.0 / 3.0, "0.333333"),
            (0.1 + 0.2, "0.3"),
            (1234567.0, "1.23457e6"),
            (0.000012345678, "1.23457e-5"),
            (0.00012345678, "0.000123457"),
            (100.0, "100"),
            (-2.5, "-2.5"),
            (0.0, "0"),
        ] {
            assert_eq!(significant(x), want, "{x}");
        }
    }
}
