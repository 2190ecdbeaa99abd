//! A proven lower bound on `lambda_min(L_ff)` at any size, from small eigenproblems on the
//! leaders' cells: what certifies the observer gain where no factorisation of `L_ff` fits.
//!
//! Why it is a bound. Give every follower to one leader's cell, each cell connected to its
//! leader inside the cell (a breadth-first search from all leaders at once: a follower joins
//! its search parent's cell). `L_ff = sum_edges` of positive semidefinite terms: `e_f e_f^T`
//! for an edge from follower `f` to a leader, `(e_i - e_j)(e_i - e_j)^T` for one between
//! followers. Keep the terms inside cells (`D`, block diagonal by cell) and drop the edges
//! between followers of different cells (`R`, positive semidefinite): `L_ff = D + R`, so
//! `lambda_min(L_ff) >= lambda_min(D) = min over cells of lambda_min(D_cell)`. `D_cell` is the
//! Laplacian of the cell's induced subgraph with its leaders grounded; the cell is connected
//! to its leader, so `D_cell` is positive definite. Each `D_cell` is small when leaders are
//! dense, and cells that are translates of each other have equal matrices, so on a lattice a
//! handful of distinct eigenproblems covers any number of agents.

use crate::paper::formation::Formation;
use bearing_linalg::eigen::{proven_lower_bound_dense, LowerBound};
use bearing_linalg::spectral::symmetric_eigenvalues;
use nalgebra::DMatrix;
use std::collections::{HashMap, VecDeque};

/// The cell bound is tried only when every cell has at most this many followers: a dense
/// eigenproblem of that order takes milliseconds, and a larger cell means leaders too sparse
/// for the bound to be useful.
pub const MAX_CELL_FOLLOWERS: usize = 1000;

/// What [`laplacian_ff_cell_bound`] proved.
#[derive(Debug, Clone, PartialEq)]
pub struct CellBound {
    /// `lambda_min(L_ff) >= bound`: the least proven bound over the distinct cells.
    pub bound: f64,
    /// Number of cells (one per leader with followers).
    pub cells: usize,
    /// Number of distinct cell matrices solved.
    pub distinct: usize,
    /// Most followers in one cell.
    pub largest: usize,
}

/// `lambda_min(L_ff)` proven from below by the leaders' cells (see the module's header);
/// `None` when a follower is reached from no leader (`L_ff` is then singular), a cell has more
/// than `max_cell` followers, or a cell's Cholesky proof fails.
pub fn laplacian_ff_cell_bound(f: &Formation, max_cell: usize) -> Option<CellBound> {
    let n = f.n();
    let adjacency = f.adjacency();
    let mut cell = vec![usize::MAX; n];
    let mut queue = VecDeque::new();
    for (c, &l) in f.leaders().iter().enumerate() {
        cell[l] = c;
        queue.push_back(l);
    }
    while let Some(a) = queue.pop_front() {
        for &(b, _) in &adjacency[a] {
            if cell[b] == usize::MAX {
                cell[b] = cell[a];
                queue.push_back(b);
            }
        }
    }
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); f.leaders().len()];
    for &a in f.followers() {
        if cell[a] == usize::MAX {
            return None;
        }
        members[cell[a]].push(a);
    }
    let largest = members.iter().map(Vec::len).max().unwrap_or(0);
    if largest > max_cell {
        return None;
    }
    // local index of each follower in its cell (followers ascending within a cell)
    let mut local = vec![usize::MAX; n];
    let mut bounds: HashMap<Vec<(u32, u32)>, f64> = HashMap::new();
    let mut cells = 0;
    let mut least = f64::INFINITY;
    for (c, m) in members.iter().enumerate().filter(|(_, m)| !m.is_empty()) {
        cells += 1;
        for (k, &a) in m.iter().enumerate() {
            local[a] = k;
        }
        // the cell's matrix in a form that identifies it exactly: per local row, its
        // diagonal (as (k, k)) and its off-diagonal columns
        let mut key = Vec::new();
        for (k, &a) in m.iter().enumerate() {
            let mut diag = 0u32;
            for &(b, _) in &adjacency[a] {
                if f.follower_slot(b).is_none() {
                    diag += 1;
                } else if cell[b] == c {
                    diag += 1;
                    key.push((k as u32, local[b] as u32));
                }
            }
            key.push((u32::MAX, diag));
        }
        let bound = match bounds.get(&key) {
            Some(&b) => b,
            None => {
                let b = cell_lower_bound(m.len(), &key).bound;
                bounds.insert(key, b);
                b
            }
        };
        least = least.min(bound);
    }
    (least > 0.0).then_some(CellBound {
        bound: least,
        cells,
        distinct: bounds.len(),
        largest,
    })
}

/// The proven lower bound of one cell's matrix from its key (rows in order, each its
/// off-diagonal columns then `(u32::MAX, diagonal)`).
fn cell_lower_bound(size: usize, key: &[(u32, u32)]) -> LowerBound {
    let mut d = DMatrix::zeros(size, size);
    let mut row = 0;
    for &(i, j) in key {
        if i == u32::MAX {
            d[(row, row)] = f64::from(j);
            row += 1;
        } else {
            d[(i as usize, j as usize)] = -1.0;
        }
    }
    match symmetric_eigenvalues("lambda_min of a leader's cell", d.clone()) {
        Ok(ev) => proven_lower_bound_dense(&d, ev.min()),
        Err(_) => LowerBound::unproven(0.0),
    }
}
