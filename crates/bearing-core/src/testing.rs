//! Deterministic helpers shared by the core's tests and benches (no external RNG crate).

/// xorshift64* generator: reproducible random numbers for tests and canonical problems.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a non-zero seed.
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in `[-scale, scale)`.
    pub fn symmetric(&mut self, scale: f64) -> f64 {
        scale * (2.0 * self.uniform() - 1.0)
    }
    /// A `rows x cols` matrix with entries uniform in `[-1, 1)`.
    pub fn matrix(&mut self, rows: usize, cols: usize) -> nalgebra::DMatrix<f64> {
        nalgebra::DMatrix::from_fn(rows, cols, |_, _| self.symmetric(1.0))
    }
    /// An integer uniform in `0..n`.
    pub fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n - 1)
    }
    /// A vector of `n` values uniform in `[-scale, scale)`.
    pub fn vec(&mut self, n: usize, scale: f64) -> Vec<f64> {
        (0..n).map(|_| self.symmetric(scale)).collect()
    }
}

/// A random sparse SPD matrix of size `n`: a weighted random graph Laplacian (about three
/// edges a row) plus a diagonal in `[0.1, 1.1)`.
pub fn random_spd(n: usize, seed: u64) -> crate::sparse::CsrMatrix {
    let mut rng = Rng::new(seed);
    let mut t = Vec::new();
    for i in 0..n {
        t.push((i, i, 0.1 + rng.uniform()));
        for _ in 0..3 {
            let j = rng.below(n);
            if j != i {
                let w = rng.uniform();
                t.extend([(i, i, w), (j, j, w), (i, j, -w), (j, i, -w)]);
            }
        }
    }
    crate::sparse::CsrMatrix::from_triplets(n, n, &t)
}

/// The graph Laplacian of a path of `n` vertices: positive semidefinite with the constant
/// vector spanning its kernel.
pub fn path_laplacian(n: usize) -> crate::sparse::CsrMatrix {
    let mut t = Vec::with_capacity(4 * n);
    for i in 0..n.saturating_sub(1) {
        t.extend([
            (i, i, 1.0),
            (i + 1, i + 1, 1.0),
            (i, i + 1, -1.0),
            (i + 1, i, -1.0),
        ]);
    }
    crate::sparse::CsrMatrix::from_triplets(n, n, &t)
}

/// An `(nx + 2) x (ny + 2)` square grid (unit spacing, edges along the axes only) whose
/// boundary agents lead: its `L_ff` is the 5-point Dirichlet Laplacian of the `nx x ny`
/// interior and its `B_ff` splits into 1-D Dirichlet path Laplacians, so their spectra are
/// known in closed form.
pub fn dirichlet_grid(nx: usize, ny: usize) -> crate::formation::Formation {
    let (wx, wy) = (nx + 2, ny + 2);
    let id = |x: usize, y: usize| y * wx + x;
    let mut pos = Vec::with_capacity(wx * wy * 2);
    let mut leaders = Vec::new();
    for y in 0..wy {
        for x in 0..wx {
            pos.extend([x as f64, y as f64]);
            if x == 0 || y == 0 || x + 1 == wx || y + 1 == wy {
                leaders.push(id(x, y));
            }
        }
    }
    let mut edges = Vec::new();
    for y in 0..wy {
        for x in 0..wx {
            if x + 1 < wx {
                edges.push((id(x, y), id(x + 1, y)));
            }
            if y + 1 < wy {
                edges.push((id(x, y), id(x, y + 1)));
            }
        }
    }
    crate::formation::Formation::from_positions(&pos, 2, &edges, &leaders)
        .expect("the Dirichlet grid is well formed")
}

/// `max_i |x_i - y_i| / max_i |y_i|`: the largest difference relative to `y`'s scale.
pub fn max_rel_diff(x: &[f64], y: &[f64]) -> f64 {
    let scale = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    x.iter()
        .zip(y)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

/// A rayon pool of `threads` threads, for tests that pin the thread count.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
}
