//! The least distance over all pairs of points, exactly, without the O(n^2) pair loop on
//! spread-out formations.

/// Least Euclidean distance between any two of the `points` (row-major, `dim` columns).
/// Sorts along the first axis and sweeps, pruning pairs whose first-axis gap already
/// exceeds the best distance found (exact; near-linear for formations that are not
/// collapsed onto a line orthogonal to that axis). `order` is scratch space.
pub fn min_pairwise_distance(points: &[f64], dim: usize, order: &mut Vec<usize>) -> f64 {
    closest_pair(points, dim, order).0
}

/// The least distance and the pair `(i, j)`, `i < j`, that attains it (`(inf, 0, 0)` for
/// fewer than two points); the same sweep as [`min_pairwise_distance`].
pub fn closest_pair(points: &[f64], dim: usize, order: &mut Vec<usize>) -> (f64, usize, usize) {
    let n = points.len() / dim;
    order.clear();
    order.extend(0..n);
    order.sort_unstable_by(|&a, &b| points[a * dim].total_cmp(&points[b * dim]));
    let mut best2 = f64::INFINITY;
    let mut pair = (0, 0);
    for a in 0..n {
        let pa = &points[order[a] * dim..(order[a] + 1) * dim];
        for &ob in &order[a + 1..] {
            let pb = &points[ob * dim..(ob + 1) * dim];
            let gap = pb[0] - pa[0];
            if gap * gap >= best2 {
                break;
            }
            let d2: f64 = pa.iter().zip(pb).map(|(x, y)| (x - y) * (x - y)).sum();
            if d2 < best2 {
                best2 = d2;
                pair = (order[a].min(ob), order[a].max(ob));
            }
        }
    }
    (best2.sqrt(), pair.0, pair.1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::Rng;

    #[test]
    fn matches_brute_force() {
        let mut rng = Rng::new(1);
        let mut order = Vec::new();
        for trial in 0..50 {
            let dim = 2 + trial % 2;
            let n = 2 + trial * 3;
            let pts = rng.vec(n * dim, 10.0);
            let mut brute = f64::INFINITY;
            for i in 0..n {
                for j in i + 1..n {
                    let d: f64 = (0..dim)
                        .map(|k| (pts[i * dim + k] - pts[j * dim + k]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    brute = brute.min(d);
                }
            }
            assert_eq!(min_pairwise_distance(&pts, dim, &mut order), brute);
        }
    }
}
