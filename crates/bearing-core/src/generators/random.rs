//! Random geometric formations: points in the unit cube joined within a radius, found
//! through a grid of cells.

use super::leaders::{complete_leaders, completion_fits};
use super::*;

/// Volume of the unit ball in `R^dim`.
pub(super) fn unit_ball_volume(dim: usize) -> f64 {
    let (mut v, start) = if dim % 2 == 0 { (1.0, 2) } else { (2.0, 3) };
    for k in (start..=dim).step_by(2) {
        v *= 2.0 * std::f64::consts::PI / k as f64;
    }
    v
}

/// The radius at which a point of the unit cube away from its faces has on average
/// [`DEFAULT_DEGREE`] of the other `n - 1` points within reach:
/// `(DEFAULT_DEGREE / ((n - 1) V_d))^(1 / d)`, `V_d` the volume of the unit ball.
pub fn default_radius(n: usize, dim: usize) -> f64 {
    let others = n.saturating_sub(1).max(1) as f64;
    (DEFAULT_DEGREE / (others * unit_ball_volume(dim.max(1)))).powf(1.0 / dim.max(1) as f64)
}

/// `n` points uniform in the unit cube `[0, 1)^dim` (drawn from `Rng::new(seed)`), an edge
/// between every two closer than `radius`, then further edges to the nearest non-neighbours
/// so that every agent has at least [`MIN_DEGREE`] neighbours (a follower with one neighbour
/// can slide along its bearing, whatever the leaders), then edges joining the connected
/// components, smallest first, each to its nearest points outside it (3 edges in 2-D, 2 in
/// higher dimensions, with distinct ends where possible: the fewest that fix the relative
/// translation and scale of two rigid parts).
///
/// Agents are numbered in the order of a cell grid (cells of side at least `radius`,
/// row-major, first axis fastest), so that neighbours are close in numbering; the cells also
/// make the generator linear in `n`. Leaders: agents `0` and `n - 1` (near opposite corners
/// of the cube), then every follower whose rows of `B_ff` the Cholesky factorisation finds
/// dependent on the rows before it, until `B_ff` is positive definite.
///
/// **Assumption 1 is verified only when that check costs at most [`VERIFY_FLOPS`]** (about
/// `2 * 10^4` agents in 2-D, `3 * 10^3` in 3-D with [`default_radius`]). For larger `n` the
/// leaders are the two corners only and Assumption 1 is **not verified**; as random graphs of
/// that density have a few flexible spots per `10^4` agents, `B_ff` is then usually singular.
/// The sparse target solve does not notice (its conjugate gradients converge to one of the
/// many solutions: at `n = 3 * 10^4` the target from the leaders' nominal positions misses
/// the nominal configuration by 1.2 in the unit cube). Lattices have no such limit.
///
/// `n >= 3`, `2 <= dim <=` [`MAX_RANDOM_DIM`], `radius > 0` with about
/// `n^2 V_d radius^d / 2 <= MAX_EDGES` edges.
pub fn random_geometric(n: usize, dim: usize, radius: f64, seed: u64) -> Result<Generated> {
    at_least("n", n, 3)?;
    if n > MAX_AGENTS {
        return Err(CoreError::invalid(
            "n",
            format!("{n}; expected at most {MAX_AGENTS}"),
        ));
    }
    if !(2..=MAX_RANDOM_DIM).contains(&dim) {
        return Err(CoreError::invalid(
            "dim",
            format!("{dim}; expected 2 <= dim <= {MAX_RANDOM_DIM}"),
        ));
    }
    positive("radius", radius)?;
    let reach = (unit_ball_volume(dim) * radius.powi(dim as i32)).min(1.0);
    let expected = 0.5 * n as f64 * (n - 1) as f64 * reach;
    if expected > MAX_EDGES as f64 {
        return Err(CoreError::invalid(
            "radius",
            format!(
                "{radius} gives about {expected:.3e} edges among {n} points; expected at most \
                 {MAX_EDGES} (a smaller radius)"
            ),
        ));
    }
    let mut rng = Rng::new(seed);
    let raw: Vec<f64> = (0..n * dim).map(|_| rng.uniform()).collect();
    let grid = CellGrid::new(raw, dim, radius);
    let mut edges = grid.radius_edges(radius, expected as usize);
    grid.raise_degrees(&mut edges);
    grid.join_components(&mut edges);
    let mut leaders = vec![0, n - 1];
    if completion_fits(n, dim, &edges, &leaders) {
        let f = Formation::from_positions(&grid.points, dim, &edges, &leaders)?;
        leaders = complete_leaders(&f);
    }
    Ok(Generated {
        positions: grid.points,
        dim,
        edges,
        leaders,
    })
}

/// Points of the unit cube sorted into `per_axis^dim` cells of side `1 / per_axis`.
pub(super) struct CellGrid {
    /// Row-major `n x dim`, in cell order.
    points: Vec<f64>,
    dim: usize,
    per_axis: usize,
    /// Points of cell `c` are `start[c]..start[c + 1]`.
    start: Vec<usize>,
}

pub(super) type Coords = [usize; MAX_RANDOM_DIM];

impl CellGrid {
    /// Sorts the points by cell (counting sort, stable). Cells are at least `radius` wide and
    /// at most about `n` in number, so memory stays linear.
    pub(super) fn new(raw: Vec<f64>, dim: usize, radius: f64) -> Self {
        let n = raw.len() / dim;
        let mut per_axis = ((1.0 / radius).floor() as usize).max(1);
        let cap = (n as f64).powf(1.0 / dim as f64).floor() as usize;
        per_axis = per_axis.min(cap.max(1));
        let cells = per_axis.pow(dim as u32);
        let mut grid = CellGrid {
            points: raw,
            dim,
            per_axis,
            start: vec![0; cells + 1],
        };
        let cell: Vec<usize> = (0..n).map(|i| grid.linear(&grid.coords(i))).collect();
        for &c in &cell {
            grid.start[c + 1] += 1;
        }
        for c in 0..cells {
            grid.start[c + 1] += grid.start[c];
        }
        let mut next = grid.start.clone();
        let mut sorted = vec![0.0; n * dim];
        for (i, &c) in cell.iter().enumerate() {
            let k = next[c];
            next[c] += 1;
            sorted[k * dim..(k + 1) * dim].copy_from_slice(&grid.points[i * dim..(i + 1) * dim]);
        }
        grid.points = sorted;
        grid
    }

    fn n(&self) -> usize {
        self.points.len() / self.dim
    }

    fn point(&self, i: usize) -> &[f64] {
        &self.points[i * self.dim..(i + 1) * self.dim]
    }

    fn coords(&self, i: usize) -> Coords {
        let mut c = [0; MAX_RANDOM_DIM];
        for (p, x) in self.point(i).iter().enumerate() {
            c[p] = ((x * self.per_axis as f64) as usize).min(self.per_axis - 1);
        }
        c
    }

    fn linear(&self, c: &Coords) -> usize {
        (0..self.dim)
            .rev()
            .fold(0, |acc, p| acc * self.per_axis + c[p])
    }

    pub(super) fn distance2(&self, i: usize, j: usize) -> f64 {
        self.point(i)
            .iter()
            .zip(self.point(j))
            .map(|(a, b)| (a - b) * (a - b))
            .sum()
    }

    /// Calls `visit(j)` for every point of the cells at Chebyshev distance `reach` from
    /// `centre` (exactly `reach` when `exact`, at most `reach` otherwise), inside the grid.
    fn for_cells(&self, centre: &Coords, reach: usize, exact: bool, mut visit: impl FnMut(usize)) {
        let d = self.dim;
        let mut lo = [0; MAX_RANDOM_DIM];
        let mut hi = [0; MAX_RANDOM_DIM];
        for p in 0..d {
            lo[p] = centre[p].saturating_sub(reach);
            hi[p] = (centre[p] + reach).min(self.per_axis - 1);
        }
        let mut c = lo;
        loop {
            let on_ring = !exact || (0..d).any(|p| centre[p].abs_diff(c[p]) == reach);
            if on_ring {
                let k = self.linear(&c);
                (self.start[k]..self.start[k + 1]).for_each(&mut visit);
            }
            let mut p = 0;
            while p < d {
                if c[p] < hi[p] {
                    c[p] += 1;
                    break;
                }
                c[p] = lo[p];
                p += 1;
            }
            if p == d {
                return;
            }
        }
    }

    /// Every pair closer than `radius`, as `(i, j)` with `i < j`, cell by cell: the pairs
    /// within a cell, then with each neighbouring cell of higher index (whose points all have
    /// higher numbers). Blocks of cells run in parallel and are concatenated in order, so the
    /// result does not depend on the number of threads.
    fn radius_edges(&self, radius: f64, expected: usize) -> Vec<(usize, usize)> {
        use rayon::prelude::*;
        const BLOCK: usize = 4096;
        let r2 = radius * radius;
        let cells = self.start.len() - 1;
        let blocks: Vec<Vec<(usize, usize)>> = (0..cells.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let (first, last) = (b * BLOCK, ((b + 1) * BLOCK).min(cells));
                let share = expected / cells.max(1) * (last - first);
                let mut edges = Vec::with_capacity(share + share / 8);
                let mut coords = [0; MAX_RANDOM_DIM];
                let mut rest = first;
                for coord in coords.iter_mut().take(self.dim) {
                    *coord = rest % self.per_axis;
                    rest /= self.per_axis;
                }
                for c in first..last {
                    let (lo, hi) = (self.start[c], self.start[c + 1]);
                    if lo < hi {
                        self.for_cells(&coords, 1, false, |j| {
                            for i in lo..hi.min(j) {
                                if self.distance2(i, j) < r2 {
                                    edges.push((i, j));
                                }
                            }
                        });
                    }
                    for coord in coords.iter_mut().take(self.dim) {
                        *coord += 1;
                        if *coord < self.per_axis {
                            break;
                        }
                        *coord = 0;
                    }
                }
                edges
            })
            .collect();
        let mut edges = Vec::with_capacity(blocks.iter().map(Vec::len).sum::<usize>() + self.n());
        blocks.into_iter().for_each(|b| edges.extend(b));
        edges
    }

    /// Up to `k` points `j != i` with `accept(j)`, nearest first (ties by index), as
    /// `(distance^2, j)`, searched ring by ring of cells until no nearer point can remain.
    pub(super) fn nearest(
        &self,
        i: usize,
        k: usize,
        accept: impl Fn(usize) -> bool,
    ) -> Vec<(f64, usize)> {
        let c = self.coords(i);
        let side = 1.0 / self.per_axis as f64;
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        for ring in 0..self.per_axis {
            if ring >= 1 && best.len() == k {
                let bound = (ring - 1) as f64 * side;
                if bound * bound >= best[k - 1].0 {
                    break;
                }
            }
            self.for_cells(&c, ring, true, |j| {
                if j == i || !accept(j) {
                    return;
                }
                let cand = (self.distance2(i, j), j);
                if best.len() < k || cand < best[k - 1] {
                    let at = best.partition_point(|b| *b < cand);
                    best.insert(at, cand);
                    best.truncate(k);
                }
            });
        }
        best
    }

    /// Adds edges from every agent with fewer than [`MIN_DEGREE`] neighbours to its nearest
    /// non-neighbours.
    fn raise_degrees(&self, edges: &mut Vec<(usize, usize)>) {
        let n = self.n();
        let want = MIN_DEGREE.min(n - 1);
        let mut degree = vec![0usize; n];
        for &(i, j) in edges.iter() {
            degree[i] += 1;
            degree[j] += 1;
        }
        let low: Vec<usize> = (0..n).filter(|&a| degree[a] < want).collect();
        if low.is_empty() {
            return;
        }
        // neighbour lists of the agents short of neighbours only
        let mut slot = vec![usize::MAX; n];
        low.iter().enumerate().for_each(|(k, &a)| slot[a] = k);
        let mut neighbours = vec![Vec::new(); low.len()];
        for &(i, j) in edges.iter() {
            if slot[i] != usize::MAX {
                neighbours[slot[i]].push(j);
            }
            if slot[j] != usize::MAX {
                neighbours[slot[j]].push(i);
            }
        }
        for (k, &a) in low.iter().enumerate() {
            if degree[a] >= want {
                continue;
            }
            let known = &neighbours[k];
            let found = self.nearest(a, want - degree[a], |j| !known.contains(&j));
            for (_, j) in found {
                edges.push((a.min(j), a.max(j)));
                degree[a] += 1;
                degree[j] += 1;
                neighbours[k].push(j);
                if slot[j] != usize::MAX {
                    neighbours[slot[j]].push(a);
                }
            }
        }
    }

    /// Joins the connected components, smallest first, each to its nearest points outside.
    fn join_components(&self, edges: &mut Vec<(usize, usize)>) {
        let n = self.n();
        let mut sets = UnionFind::new(n);
        for &(i, j) in edges.iter() {
            sets.union(i, j);
        }
        // components grouped by root (counting sort), each listing its agents ascending
        let roots: Vec<usize> = (0..n).map(|a| sets.find(a)).collect();
        let mut count = vec![0usize; n + 1];
        roots.iter().for_each(|&r| count[r + 1] += 1);
        if count.iter().filter(|&&c| c > 0).count() == 1 {
            return;
        }
        for r in 0..n {
            count[r + 1] += count[r];
        }
        let mut order = vec![0usize; n];
        let mut next = count.clone();
        for (a, &r) in roots.iter().enumerate() {
            order[next[r]] = a;
            next[r] += 1;
        }
        let mut components: Vec<&[usize]> = (0..n)
            .filter(|&r| count[r + 1] > count[r])
            .map(|r| &order[count[r]..count[r + 1]])
            .collect();
        components.sort_by_key(|c| (c.len(), c[0]));
        let largest = components.pop().expect("at least two components")[0];
        let per_join = if self.dim == 2 { 3 } else { 2 };
        let pool = per_join * per_join;
        for comp in components {
            let root = sets.find(comp[0]);
            if root == sets.find(largest) {
                continue;
            }
            // the `pool` nearest (inside, outside) pairs, at most `per_join` per inside point
            let mut pairs: Vec<(f64, usize, usize)> = Vec::with_capacity(pool + per_join);
            for &p in comp {
                for (d2, q) in self.nearest(p, per_join, |q| sets.find(q) != root) {
                    if pairs.len() == pool && (d2, p, q) >= pairs[pool - 1] {
                        break;
                    }
                    let at = pairs.partition_point(|x| *x < (d2, p, q));
                    pairs.insert(at, (d2, p, q));
                    pairs.truncate(pool);
                }
            }
            let mut chosen: Vec<(usize, usize)> = Vec::with_capacity(per_join);
            for distinct_inside in [true, false] {
                for &(_, p, q) in &pairs {
                    if chosen.len() == per_join {
                        break;
                    }
                    let used_q = chosen.iter().any(|c| c.1 == q);
                    let used_p = chosen.iter().any(|c| c.0 == p);
                    let blocked = used_q || (distinct_inside && used_p) || chosen.contains(&(p, q));
                    if !blocked {
                        chosen.push((p, q));
                    }
                }
            }
            for (p, q) in chosen {
                edges.push((p.min(q), p.max(q)));
                sets.union(p, q);
            }
        }
    }
}

/// Disjoint sets with union by size; `find` without path compression so that it can be used
/// through a shared reference (depth stays below `log2 n`).
struct UnionFind {
    parent: Vec<usize>,
    size: Vec<usize>,
}

impl UnionFind {
    pub(super) fn new(n: usize) -> Self {
        UnionFind {
            parent: (0..n).collect(),
            size: vec![1; n],
        }
    }
    fn find(&self, mut a: usize) -> usize {
        while self.parent[a] != a {
            a = self.parent[a];
        }
        a
    }
    fn union(&mut self, a: usize, b: usize) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra] < self.size[rb] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb] = ra;
        self.size[ra] += self.size[rb];
    }
}
