//! Generators of nominal formations at any scale: lattices, rings and random geometric graphs,
//! each with a leader set that satisfies Assumption 1 (`B_ff` nonsingular).
//!
//! Every generator is deterministic, linear in time and memory in the number of agents, and
//! numbers the agents so that neighbours are close in numbering (row-major lattice order, ring
//! order, cell order for random points): the per-agent state of the closed loop is then read
//! from nearby memory.
//!
//! Why two leaders suffice for a bearing-rigid formation, in any dimension: `B_ff` is a
//! principal block of the positive semidefinite `B`, so `B_ff x = 0` iff `q = (0_l, x)` solves
//! `B q = 0`. For an infinitesimally bearing-rigid formation the null space of `B` is spanned
//! by the translations and the scaling about the origin, `q_a = c + s p_a`; vanishing at two
//! leaders with `p_1 != p_2` forces `s (p_1 - p_2) = 0`, so `s = 0` and then `c = 0`.

use crate::error::{CoreError, Result};
use crate::paper::formation::Formation;
use bearing_linalg::Rng;

mod lattice;
mod leaders;
mod random;

pub use lattice::{lattice_2d, lattice_2d_with, lattice_3d, lattice_3d_with, ring, LatticeLeaders};
pub use random::{default_radius, random_geometric};

/// Most agents a generator produces (the positions alone of `10^7` agents in 3-D take
/// 240 MB, and a formation and a closed loop several times more).
pub const MAX_AGENTS: usize = 10_000_000;

/// Most edges a generator produces: each edge costs about 40 bytes in a formation.
pub const MAX_EDGES: usize = 50_000_000;

/// Largest dimension of [`random_geometric`]: a neighbour search visits `3^dim` cells.
pub const MAX_RANDOM_DIM: usize = 6;

/// Mean number of neighbours within [`default_radius`] of a point away from the cube's faces.
pub const DEFAULT_DEGREE: f64 = 10.0;

/// [`random_geometric`] gives every agent at least this many neighbours (or `n - 1`).
pub const MIN_DEGREE: usize = 3;

/// [`random_geometric`] checks Assumption 1 (and adds leaders until it holds) when the check
/// costs at most this many floating-point operations, a bounded wait at any n. The check is a
/// Cholesky factorisation of `B_ff` in its envelope; with agents in cell order the envelope is
/// narrow, which puts the limit at about `2 * 10^4` agents in 2-D and `3 * 10^3` in 3-D.
pub const VERIFY_FLOPS: f64 = 5e9;

/// The check also stays within this many stored entries of the factor (160 MB).
const VERIFY_ENTRIES: usize = 20_000_000;

/// A Cholesky pivot `l_rr^2` at most this times its block's largest diagonal entry counts as
/// zero: the follower can move without changing any bearing (given the rows before it).
const PIVOT_TOLERANCE: f64 = 1e-9;

/// Nominal neighbours closer than this times the formation's extent (at least 1) cannot be told
/// apart reliably by `Formation::from_positions` (which refuses `1e-12`).
const RESOLUTION: f64 = 1e-10;

/// A generated formation: nominal positions, undirected edges `(i, j)` with `i < j` and
/// leaders (ascending) for which `B_ff` is nonsingular.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// Nominal positions `p_a`, row-major `n x dim`; `g*_ij = (p_i - p_j) / |p_i - p_j|`.
    pub positions: Vec<f64>,
    /// Dimension `d`.
    pub dim: usize,
    /// Each undirected edge once.
    pub edges: Vec<(usize, usize)>,
    /// Leaders, ascending.
    pub leaders: Vec<usize>,
}

impl Generated {
    /// Number of agents.
    pub fn n(&self) -> usize {
        self.positions.len() / self.dim
    }

    /// The formation with the bearings of the nominal positions.
    pub fn formation(&self) -> Result<Formation> {
        Formation::from_positions(&self.positions, self.dim, &self.edges, &self.leaders)
    }
}

fn at_least(field: &str, value: usize, minimum: usize) -> Result<()> {
    if value < minimum {
        return Err(CoreError::invalid(
            field,
            format!("{value}; expected at least {minimum}"),
        ));
    }
    Ok(())
}

fn positive(field: &str, value: f64) -> Result<()> {
    if !(value.is_finite() && value > 0.0) {
        return Err(CoreError::invalid(
            field,
            format!("{value}; expected a finite positive number"),
        ));
    }
    Ok(())
}

/// Number of agents of a lattice, refusing more than [`MAX_AGENTS`].
fn agent_count(field: &str, sides: &[usize]) -> Result<usize> {
    sides
        .iter()
        .try_fold(1usize, |acc, &s| acc.checked_mul(s))
        .filter(|&n| n <= MAX_AGENTS)
        .ok_or_else(|| {
            CoreError::invalid(
                field,
                format!("{sides:?} gives more than {MAX_AGENTS} agents; expected at most that"),
            )
        })
}

fn edge_count(field: &str, edges: usize) -> Result<()> {
    if edges > MAX_EDGES {
        return Err(CoreError::invalid(
            field,
            format!("the formation would have {edges} edges; expected at most {MAX_EDGES}"),
        ));
    }
    Ok(())
}

/// Refuses a nominal neighbour distance that the bearings cannot resolve, or an extent that
/// overflows.
fn resolvable(field: &str, separation: f64, extent: f64) -> Result<()> {
    if !extent.is_finite() {
        return Err(CoreError::invalid(
            field,
            format!("the formation's extent {extent} is not finite; expected a smaller value"),
        ));
    }
    if separation < RESOLUTION * extent.max(1.0) {
        return Err(CoreError::invalid(
            field,
            format!(
                "neighbours would be {separation:e} apart in a formation of extent {extent:e}; \
                 expected at least {RESOLUTION:e} times the extent (at least 1) so that their \
                 bearings are defined"
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
