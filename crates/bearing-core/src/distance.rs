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
/// fewer than two points).
///
/// Many points are binned on a uniform grid over their first two or three coordinates
/// (O(n) for points spread at a roughly even density, as every formation is); when the grid
/// cannot prove its answer, and for few points, a sweep along the first coordinate decides
/// (O(n log n) at best, O(n^2) for points in columns, such as a lattice). Both evaluate the
/// same expression for every pair, so the distance has the same bits either way.
pub fn closest_pair(points: &[f64], dim: usize, order: &mut Vec<usize>) -> (f64, usize, usize) {
    let n = points.len() / dim.max(1);
    if n >= GRID_POINTS && dim >= 2 {
        if let Some(found) = grid_closest_pair(points, dim, order) {
            return found;
        }
    }
    sweep_closest_pair(points, dim, order)
}

/// From this many points on the grid is tried first.
const GRID_POINTS: usize = 256;

/// The squared, scaled distance of two points: the one expression every path uses.
#[inline(always)]
fn scaled_distance2(pa: &[f64], pb: &[f64], scale: f64) -> f64 {
    pa.iter()
        .zip(pb)
        .map(|(x, y)| (x * scale - y * scale) * (x * scale - y * scale))
        .sum()
}

fn sweep_closest_pair(points: &[f64], dim: usize, order: &mut Vec<usize>) -> (f64, usize, usize) {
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
            let d2 = scaled_distance2(pa, pb, scale);
            if d2 < best2 {
                best2 = d2;
                pair = (order[a].min(ob), order[a].max(ob));
            }
        }
    }
    (best2.sqrt() / scale, pair.0, pair.1)
}

/// The closest pair found on a grid of cells of side `h` over the first `k = min(d, 3)`
/// coordinates, checking every pair in the same or adjacent cells; `None` when it cannot
/// be proven the closest (the least distance found is not below `h / 2`, within which any
/// pair's cells are adjacent even after the rounding of the cell coordinates), or the
/// points are degenerate for a grid (not finite, flat along an axis, extreme spreads).
///
/// `h` is twice the side of a cell holding one point on average over the bounding box, so
/// a cell holds about `2^k` points and a pair at the typical spacing is proven.
fn grid_closest_pair(
    points: &[f64],
    dim: usize,
    order: &mut Vec<usize>,
) -> Option<(f64, usize, usize)> {
    let n = points.len() / dim;
    let k = dim.min(3);
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points.chunks_exact(dim) {
        for a in 0..k {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    let mut volume = 1.0;
    for a in 0..k {
        let width = hi[a] - lo[a];
        if !(width.is_finite() && width > 0.0) {
            return None;
        }
        volume *= width;
    }
    let h = 2.0 * (volume / n as f64).powf(1.0 / k as f64);
    if !(h.is_finite() && h > 0.0) {
        return None;
    }
    let mut cells = [1usize; 3];
    let mut total = 1usize;
    for a in 0..k {
        let c = ((hi[a] - lo[a]) / h).floor();
        // (NaN, from an infinite spread, is refused with the rest)
        if c.is_nan() || c >= (4 * n) as f64 {
            return None;
        }
        cells[a] = c as usize + 1;
        total = total.checked_mul(cells[a])?;
    }
    if total > 8 * n {
        return None; // very unequal spreads: the sweep does better
    }
    let cell_of = |p: &[f64]| -> [usize; 3] {
        let mut c = [0usize; 3];
        for a in 0..k {
            c[a] = (((p[a] - lo[a]) / h).floor() as usize).min(cells[a] - 1);
        }
        c
    };
    let linear = |c: [usize; 3]| (c[2] * cells[1] + c[1]) * cells[0] + c[0];
    // counting sort of the points by cell: `order[starts[c]..starts[c + 1]]` is cell c
    let mut starts = vec![0usize; total + 1];
    for p in points.chunks_exact(dim) {
        starts[linear(cell_of(p)) + 1] += 1;
    }
    for c in 0..total {
        starts[c + 1] += starts[c];
    }
    let mut fill = starts.clone();
    order.clear();
    order.resize(n, 0);
    for (i, p) in points.chunks_exact(dim).enumerate() {
        let c = linear(cell_of(p));
        order[fill[c]] = i;
        fill[c] += 1;
    }
    drop(fill);
    let scale = power_of_two_scale(points);
    let mut best2 = f64::INFINITY;
    let mut pair = (0, 0);
    let consider = |i: usize, j: usize, best2: &mut f64, pair: &mut (usize, usize)| {
        let d2 = scaled_distance2(
            &points[i * dim..(i + 1) * dim],
            &points[j * dim..(j + 1) * dim],
            scale,
        );
        let p = (i.min(j), i.max(j));
        // ties go to the smallest pair, whatever the order the cells are visited in
        if d2 < *best2 || (d2 == *best2 && p < *pair) {
            *best2 = d2;
            *pair = p;
        }
    };
    // each cell against itself and the adjacent cells after it (in linear order), so that
    // every pair of adjacent cells is visited once
    let span = |a: usize| if a < k { -1i64..=1 } else { 0..=0 };
    for cz in 0..cells[2] {
        for cy in 0..cells[1] {
            for cx in 0..cells[0] {
                let here = linear([cx, cy, cz]);
                let own = &order[starts[here]..starts[here + 1]];
                for (x, &i) in own.iter().enumerate() {
                    for &j in &own[x + 1..] {
                        consider(i, j, &mut best2, &mut pair);
                    }
                }
                for dz in span(2) {
                    for dy in span(1) {
                        for dx in span(0) {
                            let (nx, ny, nz) = (cx as i64 + dx, cy as i64 + dy, cz as i64 + dz);
                            if nx < 0 || ny < 0 || nz < 0 {
                                continue;
                            }
                            let c = [nx as usize, ny as usize, nz as usize];
                            if c[0] >= cells[0] || c[1] >= cells[1] || c[2] >= cells[2] {
                                continue;
                            }
                            let there = linear(c);
                            if there <= here {
                                continue;
                            }
                            for &i in own {
                                for &j in &order[starts[there]..starts[there + 1]] {
                                    consider(i, j, &mut best2, &mut pair);
                                }
                            }
                        }
                    }
                }
            }
        }
    }
    let proven = 0.5 * h * scale;
    (best2 < proven * proven).then(|| (best2.sqrt() / scale, pair.0, pair.1))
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

    fn brute(pts: &[f64], dim: usize) -> (f64, usize, usize) {
        let n = pts.len() / dim;
        let mut best = (f64::INFINITY, 0, 0);
        for i in 0..n {
            for j in i + 1..n {
                let d: f64 = (0..dim)
                    .map(|k| (pts[i * dim + k] - pts[j * dim + k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                if d < best.0 {
                    best = (d, i, j);
                }
            }
        }
        best
    }

    #[test]
    fn the_grid_finds_the_closest_pair_of_spread_lattice_and_clustered_points() {
        let mut rng = Rng::new(7);
        let mut order = Vec::new();
        for trial in 0..24 {
            let dim = 2 + trial % 3; // 2, 3 and 4 (the grid over the first three)
            let n = 300 + 97 * trial;
            let pts: Vec<f64> = match trial % 4 {
                // uniform
                0 => rng.vec(n * dim, 10.0),
                // a lattice with small offsets: points in columns, where the sweep is slow
                1 => (0..n)
                    .flat_map(|i| (0..dim).map(move |a| ((i / 17usize.pow(a as u32)) % 17) as f64))
                    .zip(rng.vec(n * dim, 0.05))
                    .map(|(x, e)| x + e)
                    .collect(),
                // two tight clusters far apart: the grid's cells are too coarse to prove
                2 => rng
                    .vec(n * dim, 1.0)
                    .into_iter()
                    .enumerate()
                    .map(|(k, x)| if (k / dim) % 2 == 0 { x } else { x + 1e6 })
                    .collect(),
                // a near-duplicate pair among uniform points
                _ => {
                    let mut p = rng.vec(n * dim, 5.0);
                    for a in 0..dim {
                        p[dim * (n - 1) + a] = p[a] + 1e-9 * (a + 1) as f64;
                    }
                    p
                }
            };
            let (d, i, j) = closest_pair(&pts, dim, &mut order);
            let (bd, bi, bj) = brute(&pts, dim);
            assert_eq!(d, bd, "trial {trial}");
            assert_eq!((i, j), (bi, bj), "trial {trial}");
            // the sweep alone agrees to the bit
            assert_eq!(
                sweep_closest_pair(&pts, dim, &mut order).0,
                d,
                "trial {trial}"
            );
        }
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
