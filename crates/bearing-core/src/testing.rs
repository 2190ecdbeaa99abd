//! Formations with known spectra and thread pools for the core's tests and benches (the
//! random number generator and the test matrices are `bearing_linalg`'s).

/// An `(nx + 2) x (ny + 2)` square grid (unit spacing, edges along the axes only) whose
/// boundary agents lead: its `L_ff` is the 5-point Dirichlet Laplacian of the `nx x ny`
/// interior and its `B_ff` splits into 1-D Dirichlet path Laplacians, so their spectra are
/// known in closed form.
pub fn dirichlet_grid(nx: usize, ny: usize) -> crate::paper::formation::Formation {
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
    crate::paper::formation::Formation::from_positions(&pos, 2, &edges, &leaders)
        .expect("the Dirichlet grid is well formed")
}

/// A rayon pool of `threads` threads, for tests that pin the thread count.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a rayon pool")
}
