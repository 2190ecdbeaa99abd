//! Matrices with known structure that the solvers' tests and benches share (and that the
//! crates above reuse for theirs).

use crate::rng::Rng;
use crate::sparse::CsrMatrix;

/// A random sparse SPD matrix of size `n`: a weighted random graph Laplacian (about three
/// edges a row) plus a diagonal in `[0.1, 1.1)`.
pub fn random_spd(n: usize, seed: u64) -> CsrMatrix {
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
    CsrMatrix::from_triplets(n, n, &t)
}

/// The graph Laplacian of a path of `n` vertices: positive semidefinite with the constant
/// vector spanning its kernel.
pub fn path_laplacian(n: usize) -> CsrMatrix {
    let mut t = Vec::with_capacity(4 * n);
    for i in 0..n.saturating_sub(1) {
        t.extend([
            (i, i, 1.0),
            (i + 1, i + 1, 1.0),
            (i, i + 1, -1.0),
            (i + 1, i, -1.0),
        ]);
    }
    CsrMatrix::from_triplets(n, n, &t)
}

/// The 5-point Dirichlet Laplacian of an `nx x ny` grid (unit spacing): its eigenvalues are
/// `4 sin^2(j pi / 2(nx + 1)) + 4 sin^2(k pi / 2(ny + 1))`, `1 <= j <= nx`, `1 <= k <= ny`.
pub fn grid_laplacian(nx: usize, ny: usize) -> CsrMatrix {
    let id = |x: usize, y: usize| y * nx + x;
    let mut t = Vec::with_capacity(5 * nx * ny);
    for y in 0..ny {
        for x in 0..nx {
            t.push((id(x, y), id(x, y), 4.0));
            if x + 1 < nx {
                t.extend([
                    (id(x, y), id(x + 1, y), -1.0),
                    (id(x + 1, y), id(x, y), -1.0),
                ]);
            }
            if y + 1 < ny {
                t.extend([
                    (id(x, y), id(x, y + 1), -1.0),
                    (id(x, y + 1), id(x, y), -1.0),
                ]);
            }
        }
    }
    CsrMatrix::from_triplets(nx * ny, nx * ny, &t)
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

/// The least and largest eigenvalues of the symmetric `a` by the dense solver: the reference
/// the sparse eigen-solvers' tests compare against.
pub fn dense_extremes(a: &CsrMatrix) -> (f64, f64) {
    let ev = a.to_dense().symmetric_eigenvalues();
    (ev.min(), ev.max())
}

/// `|a - b| <= rtol |b|`.
pub fn close(a: f64, b: f64, rtol: f64) -> bool {
    (a - b).abs() <= rtol * b.abs()
}
