//! Strength of connection on the point graph and greedy aggregation (Vanek, Mandel, Brezina
//! 1996): the unknowns of a level are grouped into *nodes* (the `d` coordinates of an agent on
//! the finest level of `B_ff`, the coarse unknowns of one aggregate on the levels below), and
//! nodes into aggregates.

use super::csr::Csr;

/// The nodes of a level: node `i` owns the unknowns `ptr[i]..ptr[i + 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Nodes {
    /// Offsets, `len() = nodes + 1`.
    pub ptr: Vec<usize>,
    /// The node of every unknown.
    pub of: Vec<u32>,
}

impl Nodes {
    /// `n / block` nodes of `block` consecutive unknowns each (`block` must divide `n`).
    pub fn uniform(n: usize, block: usize) -> Self {
        assert!(
            block >= 1 && n % block == 0,
            "block {block} does not divide {n}"
        );
        Nodes {
            ptr: (0..=n / block).map(|i| i * block).collect(),
            of: (0..n).map(|k| (k / block) as u32).collect(),
        }
    }

    /// Nodes of the given sizes, in order.
    pub fn from_sizes(sizes: impl Iterator<Item = usize>) -> Self {
        let mut ptr = vec![0];
        let mut of = Vec::new();
        for (i, s) in sizes.enumerate() {
            ptr.push(ptr[i] + s);
            of.extend(std::iter::repeat_n(i as u32, s));
        }
        Nodes { ptr, of }
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.ptr.len() - 1
    }

    /// Whether there are no nodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The strong neighbours of every node, CSR: node `j != i` is a strong neighbour of `i` when
/// `|A_ij|_F >= theta sqrt(|A_ii|_F |A_jj|_F)` (Frobenius norms of the node blocks; the
/// symmetric measure of smoothed aggregation, so the graph is undirected).
pub fn strength(a: &Csr, nodes: &Nodes, theta: f64) -> (Vec<usize>, Vec<u32>) {
    let nn = nodes.len();
    let diag: Vec<f64> = (0..nn)
        .map(|i| {
            let mut s = 0.0;
            for r in nodes.ptr[i]..nodes.ptr[i + 1] {
                let (c, v) = a.row(r);
                for (&j, &x) in c.iter().zip(v) {
                    if nodes.of[j as usize] as usize == i {
                        s += x * x;
                    }
                }
            }
            s.sqrt()
        })
        .collect();
    // squared Frobenius norm of each off-diagonal block, accumulated per neighbouring node
    let mut mark = vec![u32::MAX; nn];
    let mut acc = vec![0.0f64; nn];
    let mut touched: Vec<u32> = Vec::new();
    let mut ptr = Vec::with_capacity(nn + 1);
    let mut adj = Vec::new();
    ptr.push(0);
    for i in 0..nn {
        touched.clear();
        for r in nodes.ptr[i]..nodes.ptr[i + 1] {
            let (c, v) = a.row(r);
            for (&j, &x) in c.iter().zip(v) {
                let nj = nodes.of[j as usize];
                if nj as usize == i {
                    continue;
                }
                if mark[nj as usize] != i as u32 {
                    mark[nj as usize] = i as u32;
                    acc[nj as usize] = 0.0;
                    touched.push(nj);
                }
                acc[nj as usize] += x * x;
            }
        }
        for &nj in &touched {
            let s = acc[nj as usize].sqrt();
            if s > 0.0 && s >= theta * (diag[i] * diag[nj as usize]).sqrt() {
                adj.push(nj);
            }
        }
        adj[ptr[i]..].sort_unstable();
        ptr.push(adj.len());
    }
    (ptr, adj)
}

const NONE: u32 = u32::MAX;

/// Greedy aggregation of the strength graph `(ptr, adj)`: (1) every node whose strong
/// neighbours are all free starts an aggregate with them; (2) every node still free joins the
/// aggregate of a strong neighbour placed in step 1; (3) what remains forms aggregates with
/// its free strong neighbours. Nodes without strong neighbours become aggregates of their own.
/// Returns the aggregate of every node and the number of aggregates.
pub fn aggregate(ptr: &[usize], adj: &[u32]) -> (Vec<u32>, usize) {
    let nn = ptr.len() - 1;
    let mut agg = vec![NONE; nn];
    let mut count = 0u32;
    for i in 0..nn {
        let nb = &adj[ptr[i]..ptr[i + 1]];
        if agg[i] == NONE && nb.iter().all(|&j| agg[j as usize] == NONE) {
            agg[i] = count;
            for &j in nb {
                agg[j as usize] = count;
            }
            count += 1;
        }
    }
    let first = agg.clone();
    for i in 0..nn {
        if agg[i] == NONE {
            if let Some(&j) = adj[ptr[i]..ptr[i + 1]]
                .iter()
                .find(|&&j| first[j as usize] != NONE)
            {
                agg[i] = first[j as usize];
            }
        }
    }
    for i in 0..nn {
        if agg[i] == NONE {
            agg[i] = count;
            for &j in &adj[ptr[i]..ptr[i + 1]] {
                if agg[j as usize] == NONE {
                    agg[j as usize] = count;
                }
            }
            count += 1;
        }
    }
    (agg, count as usize)
}

/// Members of every aggregate, CSR `(ptr, nodes)`, nodes ascending within an aggregate.
pub fn members(agg: &[u32], count: usize) -> (Vec<usize>, Vec<u32>) {
    let mut ptr = vec![0usize; count + 1];
    for &a in agg {
        ptr[a as usize + 1] += 1;
    }
    for k in 0..count {
        ptr[k + 1] += ptr[k];
    }
    let mut next = ptr.clone();
    let mut out = vec![0u32; agg.len()];
    for (i, &a) in agg.iter().enumerate() {
        out[next[a as usize]] = i as u32;
        next[a as usize] += 1;
    }
    (ptr, out)
}
