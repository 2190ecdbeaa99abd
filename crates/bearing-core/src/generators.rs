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
use crate::formation::Formation;
use crate::testing::Rng;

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
/// costs at most this many floating-point operations, a few seconds at most. The check is a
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

/// An `nx x ny` grid with unit cells of side `spacing`: edges along both axes and the diagonal
/// `(x, y) - (x + 1, y + 1)` of every cell, so `nx ny` agents and
/// `(nx - 1) ny + nx (ny - 1) + (nx - 1)(ny - 1)` edges. Triangulated, hence bearing rigid;
/// leaders at the corners `(0, 0)` and `(nx - 1, ny - 1)` (agents `0` and `n - 1`).
///
/// Agent `y nx + x` sits at `spacing (x, y)` (row-major, `x` fastest): every neighbour is
/// within `nx + 1` in numbering. `nx, ny >= 2`.
pub fn lattice_2d(nx: usize, ny: usize, spacing: f64) -> Result<Generated> {
    at_least("nx", nx, 2)?;
    at_least("ny", ny, 2)?;
    positive("spacing", spacing)?;
    let n = agent_count("(nx, ny)", &[nx, ny])?;
    let m = (nx - 1) * ny + nx * (ny - 1) + (nx - 1) * (ny - 1);
    edge_count("(nx, ny)", m)?;
    resolvable("spacing", spacing, (nx.max(ny) - 1) as f64 * spacing)?;
    let mut positions = Vec::with_capacity(2 * n);
    let mut edges = Vec::with_capacity(m);
    for y in 0..ny {
        for x in 0..nx {
            let a = y * nx + x;
            positions.extend([x as f64 * spacing, y as f64 * spacing]);
            if x + 1 < nx {
                edges.push((a, a + 1));
            }
            if y + 1 < ny {
                edges.push((a, a + nx));
            }
            if x + 1 < nx && y + 1 < ny {
                edges.push((a, a + nx + 1));
            }
        }
    }
    Ok(Generated {
        positions,
        dim: 2,
        edges,
        leaders: vec![0, n - 1],
    })
}

/// An `nx x ny x nz` grid with cubic cells of side `spacing`: edges along the three axes and
/// one diagonal on every face (`(x, y, z)` to `(x+1, y+1, z)`, `(x+1, y, z+1)`, `(x, y+1, z+1)`,
/// as in `problems::lattice_3d`). Every face is two triangles and triangles sharing an edge
/// are rigid together, so the lattice is bearing rigid and two leaders suffice: the corners
/// `(0, 0, 0)` and `(nx - 1, ny - 1, nz - 1)` (agents `0` and `n - 1`).
///
/// Agent `(z ny + y) nx + x` sits at `spacing (x, y, z)` (row-major, `x` fastest).
/// `nx, ny, nz >= 2`.
pub fn lattice_3d(nx: usize, ny: usize, nz: usize, spacing: f64) -> Result<Generated> {
    at_least("nx", nx, 2)?;
    at_least("ny", ny, 2)?;
    at_least("nz", nz, 2)?;
    positive("spacing", spacing)?;
    let n = agent_count("(nx, ny, nz)", &[nx, ny, nz])?;
    let axes = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1);
    let faces = (nx - 1) * (ny - 1) * nz + (nx - 1) * ny * (nz - 1) + nx * (ny - 1) * (nz - 1);
    edge_count("(nx, ny, nz)", axes + faces)?;
    resolvable(
        "spacing",
        spacing,
        (nx.max(ny).max(nz) - 1) as f64 * spacing,
    )?;
    let id = |x: usize, y: usize, z: usize| (z * ny + y) * nx + x;
    let mut positions = Vec::with_capacity(3 * n);
    let mut edges = Vec::with_capacity(axes + faces);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let a = id(x, y, z);
                positions.extend([x as f64 * spacing, y as f64 * spacing, z as f64 * spacing]);
                let (px, py, pz) = (x + 1 < nx, y + 1 < ny, z + 1 < nz);
                if px {
                    edges.push((a, id(x + 1, y, z)));
                }
                if py {
                    edges.push((a, id(x, y + 1, z)));
                }
                if pz {
                    edges.push((a, id(x, y, z + 1)));
                }
                if px && py {
                    edges.push((a, id(x + 1, y + 1, z)));
                }
                if px && pz {
                    edges.push((a, id(x + 1, y, z + 1)));
                }
                if py && pz {
                    edges.push((a, id(x, y + 1, z + 1)));
                }
            }
        }
    }
    Ok(Generated {
        positions,
        dim: 3,
        edges,
        leaders: vec![0, n - 1],
    })
}

/// A regular `n`-gon of circumradius `radius` (agent `a` at angle `2 pi a / n`), each agent
/// joined to its next `chords` neighbours around the ring: `n chords` edges, or
/// `n (chords - 1) + n / 2` when `2 chords = n` (the diameters counted once).
///
/// With `chords >= 2` the triangles `(a, a+1, a+2)` form a chain sharing edges, so the ring is
/// bearing rigid; leaders are agents `0` and `n / 2` (opposite, not adjacent on the polygon).
/// A plain cycle (`chords = 1`) is flexible: there every even agent is a leader, so that each
/// follower sits between two leaders and is fixed by its two bearings.
/// `n >= 3`, `1 <= chords <= n / 2`.
pub fn ring(n: usize, radius: f64, chords: usize) -> Result<Generated> {
    at_least("n", n, 3)?;
    if n > MAX_AGENTS {
        return Err(CoreError::invalid(
            "n",
            format!("{n}; expected at most {MAX_AGENTS}"),
        ));
    }
    if chords == 0 || 2 * chords > n {
        return Err(CoreError::invalid(
            "chords",
            format!(
                "{chords} for n = {n}; expected 1 <= chords <= n / 2 = {} (more would repeat \
                 edges)",
                n / 2
            ),
        ));
    }
    positive("radius", radius)?;
    let m = if 2 * chords == n {
        n * (chords - 1) + n / 2
    } else {
        n * chords
    };
    edge_count("chords", m)?;
    let side = 2.0 * radius * (std::f64::consts::PI / n as f64).sin();
    resolvable("radius", side, radius)?;
    let step = 2.0 * std::f64::consts::PI / n as f64;
    let positions = (0..n)
        .flat_map(|a| {
            let t = step * a as f64;
            [radius * t.cos(), radius * t.sin()]
        })
        .collect();
    let mut edges = Vec::with_capacity(m);
    for a in 0..n {
        for s in 1..=chords {
            if 2 * s == n && a >= n / 2 {
                continue;
            }
            let b = (a + s) % n;
            edges.push((a.min(b), a.max(b)));
        }
    }
    let leaders = if chords == 1 {
        (0..n).step_by(2).collect()
    } else {
        vec![0, n / 2]
    };
    Ok(Generated {
        positions,
        dim: 2,
        edges,
        leaders,
    })
}

/// Volume of the unit ball in `R^dim`.
fn unit_ball_volume(dim: usize) -> f64 {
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
struct CellGrid {
    /// Row-major `n x dim`, in cell order.
    points: Vec<f64>,
    dim: usize,
    per_axis: usize,
    /// Points of cell `c` are `start[c]..start[c + 1]`.
    start: Vec<usize>,
}

type Coords = [usize; MAX_RANDOM_DIM];

impl CellGrid {
    /// Sorts the points by cell (counting sort, stable). Cells are at least `radius` wide and
    /// at most about `n` in number, so memory stays linear.
    fn new(raw: Vec<f64>, dim: usize, radius: f64) -> Self {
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

    fn distance2(&self, i: usize, j: usize) -> f64 {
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
    fn nearest(&self, i: usize, k: usize, accept: impl Fn(usize) -> bool) -> Vec<(f64, usize)> {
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
    fn new(n: usize) -> Self {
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

/// Whether the envelope Cholesky of [`complete_leaders`] stays within [`VERIFY_FLOPS`] and
/// [`VERIFY_ENTRIES`] (estimated with every follower kept, an upper bound).
fn completion_fits(n: usize, dim: usize, edges: &[(usize, usize)], leaders: &[usize]) -> bool {
    let mut rank = vec![usize::MAX; n];
    let mut k = 0;
    for a in 0..n {
        if !leaders.contains(&a) {
            rank[a] = k;
            k += 1;
        }
    }
    // first[r]: the earliest follower coupled to follower r (itself if none earlier)
    let mut first: Vec<usize> = (0..k).collect();
    for &(i, j) in edges {
        let (ri, rj) = (rank[i], rank[j]);
        if ri != usize::MAX && rj != usize::MAX {
            let (lo, hi) = (ri.min(rj), ri.max(rj));
            first[hi] = first[hi].min(lo);
        }
    }
    let (mut flops, mut entries) = (0.0f64, 0usize);
    for (r, &f) in first.iter().enumerate() {
        for p in 0..dim {
            let len = (r - f) * dim + p + 1;
            flops += 0.5 * (len * len) as f64;
            entries += len;
        }
    }
    flops <= VERIFY_FLOPS && entries <= VERIFY_ENTRIES
}

/// The leaders of `f` plus every follower whose block of `B_ff` makes a zero pivot in the
/// Cholesky factorisation of `B_ff` (followers ascending, each follower's `d` rows at once,
/// envelope storage). A zero pivot at a row of follower `a` means a null vector of the block
/// of the followers kept so far; extended by zeros it is a null vector of `B_ff` (which is
/// positive semidefinite) that moves `a`, so `a` must become a leader, and its rows are
/// dropped. The factorisation of the kept followers then has only positive pivots: their
/// `B_ff` is positive definite.
fn complete_leaders(f: &Formation) -> Vec<usize> {
    let (n, d) = (f.n(), f.dim());
    let adjacency = f.adjacency();
    let mut leader = vec![false; n];
    f.leaders().iter().for_each(|&l| leader[l] = true);
    let mut kept: Vec<Option<usize>> = vec![None; n];
    // row r of the factor: columns start[r]..=r, stored at offset[r]
    let (mut start, mut offset, mut values) = (Vec::new(), Vec::new(), Vec::<f64>::new());
    let mut row = Vec::new();
    let mut k = 0;
    let projector = |g: &[f64], p: usize, q: usize| f64::from(p == q) - g[p] * g[q];
    for a in 0..n {
        if leader[a] {
            continue;
        }
        let first = adjacency[a]
            .iter()
            .filter_map(|&(b, _)| kept[b])
            .min()
            .unwrap_or(k);
        let s = first * d;
        let mut diag = vec![0.0; d * d];
        for &(_, e) in &adjacency[a] {
            let g = f.bearing(e);
            for p in 0..d {
                for q in 0..d {
                    diag[p * d + q] += projector(g, p, q);
                }
            }
        }
        let scale = (0..d).map(|p| diag[p * d + p]).fold(0.0, f64::max);
        let (rows_before, values_before) = (start.len(), values.len());
        let mut independent = true;
        for p in 0..d {
            let r = k * d + p;
            row.clear();
            row.resize(r - s + 1, 0.0);
            for &(b, e) in &adjacency[a] {
                if let Some(kb) = kept[b] {
                    let g = f.bearing(e);
                    for q in 0..d {
                        row[kb * d + q - s] -= projector(g, p, q);
                    }
                }
            }
            for q in 0..=p {
                row[k * d + q - s] += diag[p * d + q];
            }
            let off = values.len();
            for c in s..r {
                let (sc, oc) = (start[c], offset[c]);
                let t0 = s.max(sc);
                let dot: f64 = values[off + t0 - s..off + c - s]
                    .iter()
                    .zip(&values[oc + t0 - sc..oc + c - sc])
                    .map(|(x, y)| x * y)
                    .sum();
                let l = (row[c - s] - dot) / values[oc + c - sc];
                values.push(l);
            }
            let pivot = row[r - s] - values[off..].iter().map(|x| x * x).sum::<f64>();
            if pivot.is_nan() || pivot <= PIVOT_TOLERANCE * scale {
                independent = false;
                break;
            }
            values.push(pivot.sqrt());
            start.push(s);
            offset.push(off);
        }
        if independent {
            kept[a] = Some(k);
            k += 1;
        } else {
            start.truncate(rows_before);
            offset.truncate(rows_before);
            values.truncate(values_before);
            leader[a] = true;
        }
    }
    (0..n).filter(|&a| leader[a]).collect()
}

#[cfg(test)]
mod tests;
