//! The formation: agents, undirected edges with desired bearings, leaders and followers.

use crate::error::{CoreError, Result};
use crate::limits::MAX_DIM;
use crate::memory::{try_filled, try_with_capacity};

/// Relative tolerance within which a bearing vector is accepted as unit and normalised.
/// Beyond it the vector is refused: a bearing of length 0.9 is far more likely a wrong entry
/// than a rounding error.
pub const BEARING_UNIT_TOLERANCE: f64 = 1e-6;

/// A formation `(G, g*)`: `n` agents in `R^dim`, undirected edges `(i, j)` each with the
/// desired bearing `g*_ij` (unit vector, `g*_ji = -g*_ij`), and the set of leaders.
///
/// Agents keep the user's numbering `0..n`. Followers are the non-leaders in ascending order;
/// leaders are kept in ascending order too.
#[derive(Debug, Clone, PartialEq)]
pub struct Formation {
    n: usize,
    dim: usize,
    edges: Vec<(usize, usize)>,
    /// `edges.len() * dim` entries, `g*_ij` of edge `k` at `k * dim..(k + 1) * dim`.
    bearings: Vec<f64>,
    leaders: Vec<usize>,
    followers: Vec<usize>,
    /// For agent `a`: `Some(k)` if it is the `k`-th leader.
    leader_slot: Vec<Option<usize>>,
    /// For agent `a`: `Some(k)` if it is the `k`-th follower.
    follower_slot: Vec<Option<usize>>,
}

/// The first edge (in input order) that repeats an earlier undirected edge, with the index
/// of that earlier one. Sorting the `(min, max, index)` keys finds every repeat in
/// `O(m log m)` with 24 bytes an edge (a hash map needs several times that at 10^6 agents).
fn first_repeated_edge(edges: &[(usize, usize)]) -> Result<Option<(usize, usize)>> {
    let mut keys: Vec<(usize, usize, usize)> = try_with_capacity(edges.len(), "edges")?;
    keys.extend(
        edges
            .iter()
            .enumerate()
            .map(|(k, &(i, j))| (i.min(j), i.max(j), k)),
    );
    keys.sort_unstable();
    Ok(keys
        .windows(2)
        .filter(|w| (w[0].0, w[0].1) == (w[1].0, w[1].1))
        // within equal keys the indices ascend, so w[0].2 is the earlier of the pair
        .map(|w| (w[1].2, w[0].2))
        .min())
}

/// The error for edge `k` repeating edge `first`: a bearing that contradicts the first one
/// (`g*_ji != -g*_ij`, or a second, different `g*_ij`) is named as such, since that is the
/// likelier mistake; a consistent repeat is still refused, each undirected edge being given
/// once.
fn repeated_edge(
    edges: &[(usize, usize)],
    bearings: &[f64],
    dim: usize,
    first: usize,
    k: usize,
) -> CoreError {
    let (i, j) = edges[k];
    let (i0, j0) = edges[first];
    let sign = if (i, j) == (i0, j0) { 1.0 } else { -1.0 };
    let g = &bearings[k * dim..(k + 1) * dim];
    let expected: Vec<f64> = bearings[first * dim..(first + 1) * dim]
        .iter()
        .map(|x| sign * x)
        .collect();
    let consistent = g
        .iter()
        .zip(&expected)
        .all(|(a, b)| (a - b).abs() <= BEARING_UNIT_TOLERANCE);
    if consistent {
        return CoreError::invalid(
            format!("edges[{k}]"),
            format!(
                "edge ({i}, {j}) repeats edges[{first}] = ({i0}, {j0}); give each undirected \
                 edge once (g*_ji = -g*_ij is implied)"
            ),
        );
    }
    let law = if sign < 0.0 {
        format!("g*_ji = -g*_ij = {expected:?}")
    } else {
        format!("the same bearing {expected:?}")
    };
    CoreError::invalid(
        format!("bearings[{k}]"),
        format!(
            "g*_{i}{j} = {g:?} for edge ({i}, {j}) is inconsistent with g*_{i0}{j0} of \
             edges[{first}] = ({i0}, {j0}): expected {law}; give each undirected edge once"
        ),
    )
}

impl Formation {
    /// Builds a formation from explicit bearings, checking every input.
    ///
    /// `n` is the number of agents (every agent must lie on at least one edge), `edges` the
    /// undirected pairs, `bearings` the row-major `edges.len() x dim` array of `g*_ij`, and
    /// `leaders` a non-empty proper subset of the agents.
    pub fn new(
        n: usize,
        dim: usize,
        edges: &[(usize, usize)],
        bearings: &[f64],
        leaders: &[usize],
    ) -> Result<Self> {
        if !(2..=MAX_DIM).contains(&dim) {
            return Err(CoreError::invalid(
                "dim",
                format!(
                    "the dimension is {dim}; expected 2 <= d <= {MAX_DIM} (the engine's limit)"
                ),
            ));
        }
        if n < 3 {
            return Err(CoreError::invalid(
                "n",
                format!("the formation has {n} agents; the design needs n >= 3"),
            ));
        }
        if edges.is_empty() {
            return Err(CoreError::invalid(
                "edges",
                "no edges; expected at least one",
            ));
        }
        if bearings.len() != edges.len() * dim {
            return Err(CoreError::invalid(
                "bearings",
                format!(
                    "{} values for {} edges in dimension {dim}; expected shape ({}, {dim})",
                    bearings.len(),
                    edges.len(),
                    edges.len()
                ),
            ));
        }
        for (k, &(i, j)) in edges.iter().enumerate() {
            if i >= n || j >= n {
                return Err(CoreError::invalid(
                    format!("edges[{k}]"),
                    format!("edge ({i}, {j}) names an agent outside 0..{n}"),
                ));
            }
            if i == j {
                return Err(CoreError::invalid(
                    format!("edges[{k}]"),
                    format!("edge ({i}, {j}) is a self-loop"),
                ));
            }
        }
        if let Some((k, first)) = first_repeated_edge(edges)? {
            return Err(repeated_edge(edges, bearings, dim, first, k));
        }
        // The agents that lie on an edge, found without an n-sized buffer: an absurd n (say
        // one more than a stray huge index) must be refused here, not sized into memory.
        let mut touched: Vec<usize> = try_with_capacity(2 * edges.len(), "edges")?;
        touched.extend(edges.iter().flat_map(|&(i, j)| [i, j]));
        touched.sort_unstable();
        touched.dedup();
        if touched.len() < n {
            let a = touched
                .iter()
                .enumerate()
                .find(|(slot, &agent)| *slot != agent)
                .map_or(touched.len(), |(slot, _)| slot);
            return Err(CoreError::invalid(
                "edges",
                format!("agent {a} lies on no edge; every agent needs a neighbour"),
            ));
        }
        let mut unit = try_with_capacity(bearings.len(), "bearings")?;
        unit.extend_from_slice(bearings);
        for (k, g) in unit.chunks_exact_mut(dim).enumerate() {
            let (i, j) = edges[k];
            if g.iter().any(|x| !x.is_finite()) {
                return Err(CoreError::invalid(
                    format!("bearings[{k}]"),
                    format!("bearing for edge ({i}, {j}) is not finite: {g:?}"),
                ));
            }
            let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > BEARING_UNIT_TOLERANCE {
                return Err(CoreError::invalid(
                    format!("bearings[{k}]"),
                    format!(
                        "bearing for edge ({i}, {j}) has norm {norm:.6}; expected a unit \
                         vector (norm 1, within {BEARING_UNIT_TOLERANCE:e}) with {dim} entries"
                    ),
                ));
            }
            // A vector already unit to rounding is kept as it is, so that normalising is
            // idempotent: a formation rebuilt from its own bearings (a file, a pickle) is
            // bit-identical to the original.
            if (norm - 1.0).abs() > 4.0 * f64::EPSILON {
                g.iter_mut().for_each(|x| *x /= norm);
            }
        }
        let mut leader_list = try_with_capacity(leaders.len(), "leaders")?;
        leader_list.extend_from_slice(leaders);
        leader_list.sort_unstable();
        for (k, &l) in leaders.iter().enumerate() {
            if l >= n {
                return Err(CoreError::invalid(
                    format!("leaders[{k}]"),
                    format!("leader {l} is outside 0..{n}"),
                ));
            }
        }
        if let Some(w) = leader_list.windows(2).find(|w| w[0] == w[1]) {
            return Err(CoreError::invalid(
                "leaders",
                format!("leader {} is listed twice", w[0]),
            ));
        }
        if leader_list.is_empty() {
            return Err(CoreError::invalid(
                "leaders",
                "no leaders; expected a non-empty proper subset of the agents",
            ));
        }
        if leader_list.len() == n {
            return Err(CoreError::invalid(
                "leaders",
                "every agent is a leader; at least one follower is needed",
            ));
        }
        // n <= 2 m here (every agent lies on an edge), so these are the size of the input
        let mut leader_slot = try_filled(n, None, "n")?;
        for (k, &l) in leader_list.iter().enumerate() {
            leader_slot[l] = Some(k);
        }
        let mut followers: Vec<usize> = try_with_capacity(n - leader_list.len(), "n")?;
        followers.extend((0..n).filter(|a| leader_slot[*a].is_none()));
        let mut follower_slot = try_filled(n, None, "n")?;
        let mut edge_list = try_with_capacity(edges.len(), "edges")?;
        edge_list.extend_from_slice(edges);
        for (k, &f) in followers.iter().enumerate() {
            follower_slot[f] = Some(k);
        }
        Ok(Formation {
            n,
            dim,
            edges: edge_list,
            bearings: unit,
            leaders: leader_list,
            followers,
            leader_slot,
            follower_slot,
        })
    }

    /// Builds a formation whose bearings are those of a nominal configuration:
    /// `g*_ij = (p_i - p_j) / |p_i - p_j|` (the paper's definition), `positions` row-major
    /// `n x dim`.
    pub fn from_positions(
        positions: &[f64],
        dim: usize,
        edges: &[(usize, usize)],
        leaders: &[usize],
    ) -> Result<Self> {
        if !(2..=MAX_DIM).contains(&dim) {
            return Err(CoreError::invalid(
                "positions",
                format!(
                    "the dimension is {dim}; expected 2 <= d <= {MAX_DIM} (the engine's limit)"
                ),
            ));
        }
        if positions.len() % dim != 0 {
            return Err(CoreError::invalid(
                "positions",
                format!(
                    "{} values do not form rows of length {dim}",
                    positions.len()
                ),
            ));
        }
        let n = positions.len() / dim;
        if let Some(k) = positions.iter().position(|x| !x.is_finite()) {
            return Err(CoreError::invalid(
                format!("positions[{}]", k / dim),
                "position is not finite",
            ));
        }
        let mut bearings = try_with_capacity(edges.len().saturating_mul(dim), "edges")?;
        for (k, &(i, j)) in edges.iter().enumerate() {
            if i >= n || j >= n {
                return Err(CoreError::invalid(
                    format!("edges[{k}]"),
                    format!("edge ({i}, {j}) names an agent outside 0..{n}"),
                ));
            }
            let pi = &positions[i * dim..(i + 1) * dim];
            let pj = &positions[j * dim..(j + 1) * dim];
            let (norm, s) = crate::distance::difference_norm(pi, pj);
            let scaled_norm = norm * s;
            // coincident relative to the pair's own magnitude: a formation drawn at the
            // scale of 1e-300 is as good as one at the scale of 1
            let scale = pi.iter().chain(pj).fold(0.0f64, |m, x| m.max(x.abs()));
            if i != j && norm <= 1e-12 * scale {
                return Err(CoreError::invalid(
                    format!("positions[{i}]"),
                    format!(
                        "agents {i} and {j} of edges[{k}] coincide in the nominal \
                         configuration, so their bearing is undefined"
                    ),
                ));
            }
            let inv = if scaled_norm > 0.0 {
                1.0 / scaled_norm
            } else {
                0.0
            };
            bearings.extend(pi.iter().zip(pj).map(|(a, b)| (a * s - b * s) * inv));
        }
        Formation::new(n, dim, edges, &bearings, leaders)
    }

    /// Number of agents.
    pub fn n(&self) -> usize {
        self.n
    }
    /// Dimension `d` of the space.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// The undirected edges `(i, j)` as given.
    pub fn edges(&self) -> &[(usize, usize)] {
        &self.edges
    }
    /// Unit bearings `g*_ij`, row-major `edges().len() x dim`.
    pub fn bearings(&self) -> &[f64] {
        &self.bearings
    }
    /// Bearing `g*_ij` of edge `k` (oriented as the edge was given).
    pub fn bearing(&self, k: usize) -> &[f64] {
        &self.bearings[k * self.dim..(k + 1) * self.dim]
    }
    /// Leaders, ascending.
    pub fn leaders(&self) -> &[usize] {
        &self.leaders
    }
    /// Followers, ascending.
    pub fn followers(&self) -> &[usize] {
        &self.followers
    }
    /// Number of leaders `n_l`.
    pub fn n_leaders(&self) -> usize {
        self.leaders.len()
    }
    /// Number of followers `n_f`.
    pub fn n_followers(&self) -> usize {
        self.followers.len()
    }
    /// Position of agent `a` in [`Formation::leaders`], if it is a leader.
    pub fn leader_slot(&self, a: usize) -> Option<usize> {
        self.leader_slot[a]
    }
    /// Position of agent `a` in [`Formation::followers`], if it is a follower.
    pub fn follower_slot(&self, a: usize) -> Option<usize> {
        self.follower_slot[a]
    }

    /// For every agent, its incident edges as `(neighbour, edge index)`, in edge order.
    pub fn adjacency(&self) -> Adjacency {
        // Counting sort into one buffer: a list per agent would be 10^6 small allocations
        // (and their slack) for a large formation.
        let mut ptr = vec![0usize; self.n + 1];
        for &(i, j) in &self.edges {
            ptr[i + 1] += 1;
            ptr[j + 1] += 1;
        }
        for a in 0..self.n {
            ptr[a + 1] += ptr[a];
        }
        let mut fill = ptr[..self.n].to_vec();
        let mut entries = vec![(0, 0); 2 * self.edges.len()];
        for (k, &(i, j)) in self.edges.iter().enumerate() {
            entries[fill[i]] = (j, k);
            fill[i] += 1;
            entries[fill[j]] = (i, k);
            fill[j] += 1;
        }
        Adjacency { ptr, entries }
    }
}

/// Incident edges of every agent (compressed rows), from [`Formation::adjacency`]:
/// `adjacency[a]` is agent `a`'s `(neighbour, edge index)` list, in edge order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Adjacency {
    ptr: Vec<usize>,
    entries: Vec<(usize, usize)>,
}

impl Adjacency {
    /// Number of agents.
    pub fn len(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Whether there are no agents.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Every agent's list, in agent order.
    pub fn iter(&self) -> impl Iterator<Item = &[(usize, usize)]> + '_ {
        (0..self.len()).map(move |a| &self[a])
    }
}

impl std::ops::Index<usize> for Adjacency {
    type Output = [(usize, usize)];
    fn index(&self, a: usize) -> &[(usize, usize)] {
        &self.entries[self.ptr[a]..self.ptr[a + 1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn adjacency_lists_every_edge_at_both_ends_in_edge_order() {
        let (p, e) = square();
        let f = Formation::from_positions(&p, 2, &e, &[0, 1]).unwrap();
        let adj = f.adjacency();
        assert_eq!(adj.len(), 4);
        // written out from the edge list (0,1),(1,2),(2,3),(3,0),(0,2)
        assert_eq!(&adj[0], &[(1, 0), (3, 3), (2, 4)]);
        assert_eq!(&adj[1], &[(0, 0), (2, 1)]);
        assert_eq!(&adj[2], &[(1, 1), (3, 2), (0, 4)]);
        assert_eq!(&adj[3], &[(2, 2), (0, 3)]);
        assert_eq!(adj.iter().map(<[_]>::len).sum::<usize>(), 2 * e.len());
    }

    fn square() -> (Vec<f64>, Vec<(usize, usize)>) {
        let p = vec![0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0];
        let e = vec![(0, 1), (1, 2), (2, 3), (3, 0), (0, 2)];
        (p, e)
    }

    #[test]
    fn bearings_from_positions_point_from_j_to_i() {
        let (p, e) = square();
        let f = Formation::from_positions(&p, 2, &e, &[0, 1]).unwrap();
        // g*_01 = (p0 - p1)/|p0 - p1| = (-1, 0)
        assert_eq!(f.bearing(0), &[-1.0, 0.0]);
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let g = f.bearing(4);
        assert!((g[0] + s).abs() < 1e-15 && (g[1] + s).abs() < 1e-15);
        assert_eq!(f.followers(), &[2, 3]);
        assert_eq!(f.follower_slot(3), Some(1));
        assert_eq!(f.leader_slot(3), None);
    }

    #[test]
    fn refuses_bad_edges_and_leaders() {
        let (_, e) = square();
        let g = [1.0, 0.0].repeat(e.len());
        let dup = [e.clone(), vec![(2, 1)]].concat();
        let gd = [1.0, 0.0].repeat(dup.len());
        // (2, 1) repeats (1, 2) with g*_21 = g*_12 rather than -g*_12: inconsistent
        let err = Formation::new(4, 2, &dup, &gd, &[0]).unwrap_err();
        assert!(err.to_string().starts_with("bearings[5]"), "{err}");
        assert!(err.to_string().contains("inconsistent"), "{err}");
        // with g*_21 = -g*_12 the repeat is consistent, and still refused as a repeat
        let mut gc = gd.clone();
        gc[10] = -1.0;
        let err = Formation::new(4, 2, &dup, &gc, &[0]).unwrap_err();
        assert!(err.to_string().starts_with("edges[5]"), "{err}");
        assert!(err.to_string().contains("repeats edges[1]"), "{err}");
        let err = Formation::new(4, 2, &[(0, 0)], &[1.0, 0.0], &[0]).unwrap_err();
        assert!(err.to_string().contains("self-loop"));
        let err = Formation::new(4, 2, &e, &g, &[]).unwrap_err();
        assert!(err.to_string().starts_with("leaders"));
        let err = Formation::new(4, 2, &e, &g, &[0, 1, 2, 3]).unwrap_err();
        assert!(err.to_string().contains("every agent is a leader"));
        let err = Formation::new(5, 2, &e, &[1.0, 0.0].repeat(5), &[0]).unwrap_err();
        assert!(err.to_string().contains("agent 4 lies on no edge"));
    }

    #[test]
    fn normalises_within_tolerance_and_refuses_beyond() {
        let e = vec![(0, 1), (1, 2), (2, 0)];
        let mut g = vec![1.0 + 1e-9, 0.0, 0.0, 1.0, 0.6, 0.8];
        let f = Formation::new(3, 2, &e, &g, &[0]).unwrap();
        assert_eq!(f.bearing(0), &[1.0, 0.0]);
        g[0] = 0.0;
        let err = Formation::new(3, 2, &e, &g, &[0]).unwrap_err();
        assert!(err.to_string().contains("bearings[0]"), "{err}");
        assert!(err.to_string().contains("norm 0.000000"), "{err}");
        assert!(err.to_string().contains("unit vector (norm 1"), "{err}");
    }

    #[test]
    fn extreme_magnitudes_give_the_bearings_of_ordinary_ones() {
        // a triangle at scale 2^k has the bearings of the same triangle at scale 1, from
        // near the underflow to near the overflow threshold; none is "coincident"
        let base = [0.0, 0.0, 3.0, 0.0, 1.0, 2.0];
        let e = vec![(0, 1), (1, 2), (2, 0)];
        let want = Formation::from_positions(&base, 2, &e, &[0]).unwrap();
        for k in [-1000, -520, -200, 0, 200, 512, 1000] {
            let p: Vec<f64> = base.iter().map(|x| x * 2f64.powi(k)).collect();
            let f = Formation::from_positions(&p, 2, &e, &[0]).unwrap();
            for b in 0..3 {
                assert_eq!(f.bearing(b), want.bearing(b), "k = {k}, edge {b}");
            }
        }
        let coincident = [1.0, 1.0, 1.0 + 1e-14, 1.0, 0.0, 2.0];
        assert!(Formation::from_positions(&coincident, 2, &e, &[0]).is_err());
    }

    #[test]
    fn normalising_is_idempotent() {
        // a formation rebuilt from its own bearings keeps every bit of them, in any dimension
        let mut rng = bearing_linalg::Rng::new(11);
        for dim in 2..6 {
            let e = vec![(0, 1), (1, 2), (2, 0)];
            for _ in 0..200 {
                let raw: Vec<f64> = (0..3)
                    .flat_map(|_| {
                        let v = rng.vec(dim, 1.0);
                        let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
                        // within the accepted tolerance of unit length, not unit
                        let scale = (1.0 + 5e-7 * rng.symmetric(1.0)) / norm;
                        v.into_iter().map(move |x| x * scale)
                    })
                    .collect();
                let Ok(f) = Formation::new(3, dim, &e, &raw, &[0]) else {
                    continue;
                };
                let once: Vec<f64> = (0..3).flat_map(|k| f.bearing(k).to_vec()).collect();
                let again = Formation::new(3, dim, &e, &once, &[0]).unwrap();
                let twice: Vec<f64> = (0..3).flat_map(|k| again.bearing(k).to_vec()).collect();
                assert_eq!(
                    once.iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
                    twice.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
                );
            }
        }
    }
}
