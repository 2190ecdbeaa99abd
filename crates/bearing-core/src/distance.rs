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
    // Squared distances overflow beyond 1e154 and underflow below 1e-154: the points are
    // scaled by a power of two that brings the largest coordinate near 1 (exact, and
    // commuting with the square root, so ordinary magnitudes give the same bits as no
    // scaling at all).
    let scale = power_of_two_scale(points);
    let mut best2 = f64::INFINITY;
    let mut pair = (0, 0);
    for a in 0..n {
        let pa = &points[order[a] * dim..(order[a] + 1) * dim];
        for &ob in &order[a + 1..] {
            let pb = &points[ob * dim..(ob + 1) * dim];
            let gap = pb[0] * scale - pa[0] * scale;
            if gap * gap >= best2 {
                break;
            }
            let d2: f64 = pa
                .iter()
                .zip(pb)
                .map(|(x, y)| (x * scale - y * scale) * (x * scale - y * scale))
                .sum();
            if d2 < best2 {
                best2 = d2;
                pair = (order[a].min(ob), order[a].max(ob));
            }
        }
    }
    (best2.sqrt() / scale, pair.0, pair.1)
}

/// `|a - b|` and the power-of-two scale `s` it was taken at: the norm is `sqrt(sum ((a s -
/// b s)^2)) / s`, so that coordinates near 1e154 do not overflow the squares nor near 1e-300
/// underflow them. The scale is exact and 1 at ordinary magnitudes, where the result has the
/// bits of the plain formula.
pub fn difference_norm(a: &[f64], b: &[f64]) -> (f64, f64) {
    let big = a
        .iter()
        .chain(b)
        .filter(|x| x.is_finite())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let s = power_of_two_scale(&[big]);
    let scaled: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x * s - y * s) * (x * s - y * s))
        .sum();
    (scaled.sqrt() / s, s)
}

/// `4^k` (an even power of two, so that it commutes exactly with a square root) bringing
/// the largest finite magnitude of `values` into `[2^-100, 2^100]`; 1 when it already is
/// (or there is nothing finite), so ordinary inputs are not touched at all.
pub fn power_of_two_scale(values: &[f64]) -> f64 {
    let big = values
        .iter()
        .filter(|x| x.is_finite())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    if big == 0.0 || (2f64.powi(-100)..=2f64.powi(100)).contains(&big) {
        return 1.0;
    }
    // exponent of big, made even; the scale is 2^-e, exact for every normal exponent
    let e = (big.log2().floor() as i32).clamp(-1022, 1022);
    let e = e - e.rem_euclid(2);
    2f64.powi(-e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use bearing_linalg::Rng;

    #[test]
    fn extreme_magnitudes_scale_exactly() {
        // the same configuration scaled by 2^k: its least distance scales by exactly 2^k,
        // from subnormal-adjacent magnitudes to near the overflow threshold
        let mut rng = Rng::new(5);
        let base: Vec<f64> = rng.vec(3 * 40, 1.0);
        let mut order = Vec::new();
        let (d0, i0, j0) = closest_pair(&base, 3, &mut order);
        for k in [-1000, -600, -300, -160, -90, 0, 90, 160, 300, 600, 1000] {
            let s = 2f64.powi(k);
            let pts: Vec<f64> = base.iter().map(|x| x * s).collect();
            let (d, i, j) = closest_pair(&pts, 3, &mut order);
            assert_eq!((i, j), (i0, j0), "k = {k}");
            assert_eq!(d, d0 * s, "k = {k}");
        }
        // two points 1e154 and 1e-300 apart are that far apart, not infinitely or 0
        let (d, _, _) = closest_pair(&[0.0, 0.0, 3e154, 4e154], 2, &mut order);
        assert!((d / 5e154 - 1.0).abs() < 1e-15, "{d}");
        let (d, _, _) = closest_pair(&[1e-300, 0.0, 4e-300, 4e-300], 2, &mut order);
        assert!((d / 5e-300 - 1.0).abs() < 1e-15, "{d}");
    }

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
