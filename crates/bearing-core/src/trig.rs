//! `sin` and `cos` of one angle together, inlinable, for the planar models' hot loop.
//!
//! The platform's `sin_cos` is an opaque library call, which can neither be inlined nor
//! overlap with the surrounding work, in every follower's model; this one inlines, and the
//! calls for a block of followers overlap. Method: Cody-Waite reduction `x = k pi/2 + r`, `|r| <= pi/4`, with
//! `pi/2` split into three parts (the first two with 33 significant bits, so `k C1` and
//! `k C2` are exact for `|k| < 2^20`), then the Taylor series of `sin` to degree 15 and of
//! `cos` to degree 16 on `r`, whose truncation errors relative to the values
//! (`(pi/4)^16 / 17! < 6e-17` and `(pi/4)^18 / 18! / cos(pi/4) < 3e-18`) are below half
//! an ulp. Angles beyond [`REDUCED_LIMIT`]
//! (and non-finite ones) go to the platform's function.

/// Largest `|x|` reduced here; beyond it `k C1` would no longer be exact.
pub const REDUCED_LIMIT: f64 = 1.0e6;

/// `pi/2 = C1 + C2 + C3` to about 1e-37: `C1` and `C2` have 33 significant bits.
const C1: f64 = 1.570_796_326_734_125_6;
const C2: f64 = 6.077_100_506_303_966e-11;
const C3: f64 = 2.022_266_248_795_950_6e-21;

/// `1 / n!` for `n = 0 ..= 16`, built by repeated division (each entry within a few ulps).
const INV_FACTORIAL: [f64; 17] = {
    let mut t = [1.0; 17];
    let mut n = 1;
    while n < 17 {
        t[n] = t[n - 1] / n as f64;
        n += 1;
    }
    t
};

/// `(sin x, cos x)`, within about one ulp of the correctly rounded values for
/// `|x| <= REDUCED_LIMIT` (tested against the platform's functions).
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    // one comparison, false for NaN as for infinities and large angles (the negated form
    // is the point: `x.abs() > REDUCED_LIMIT` would let NaN through)
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    if !(x.abs() <= REDUCED_LIMIT) {
        return x.sin_cos();
    }
    // k = nearest integer to x 2/pi by the 1.5 2^52 shift (no rounding instruction needed
    // on baseline x86-64; exact for |x 2/pi| < 2^51). The shifted value lies in
    // [2^52, 2^53), where the unit in the last place is 1: its low mantissa bits are
    // 2^51 + k, so they hold k mod 4 without a conversion to an integer.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let shifted = x * std::f64::consts::FRAC_2_PI + SHIFT;
    let k = shifted - SHIFT;
    let r = ((x - k * C1) - k * C2) - k * C3;
    let z = r * r;
    let f = &INV_FACTORIAL;
    // sin r = r (1 - z/3! + z^2/5! - ... + z^7/15!), cos r = 1 - z/2! + ... + z^8/16!:
    // the first omitted terms are below 6e-17 relative for |r| <= pi/4
    let s = f[15];
    let s = f[13] - z * s;
    let s = f[11] - z * s;
    let s = f[9] - z * s;
    let s = f[7] - z * s;
    let s = f[5] - z * s;
    let s = f[3] - z * s;
    let sin_r = r - (r * z) * s;
    let c = f[16];
    let c = f[14] - z * c;
    let c = f[12] - z * c;
    let c = f[10] - z * c;
    let c = f[8] - z * c;
    let c = f[6] - z * c;
    let c = f[4] - z * c;
    let c = f[2] - z * c;
    let cos_r = 1.0 - z * c;
    // The quadrant k mod 4 rotates (sin r, cos r): 0 -> (s, c), 1 -> (c, -s),
    // 2 -> (-s, -c), 3 -> (-c, s), i.e. (sin x, cos x) = (s, c) A + (c, s) B lane by lane,
    // with A and B from the quadrant's row of 0s and 1s: every product and sum is exact. A
    // table and four packed operations, not a branch (across followers the quadrant is as
    // good as random, so a branch is mispredicted about half the time) nor a select and
    // sign flips (more operations for the same bits).
    const ROTATION: [[f64; 4]; 4] = [
        [1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0],
        [-1.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, 1.0],
    ];
    let t = &ROTATION[(shifted.to_bits() & 3) as usize];
    (sin_r * t[0] + cos_r * t[2], cos_r * t[1] + sin_r * t[3])
}

#[cfg(test)]
mod tests {
    use super::*;
    use bearing_linalg::Rng;

    /// Within two units of `eps |b|` (relative, also near the zeros: the reduction keeps
    /// `r` to a relative ~1e-16 there).
    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 2.0 * f64::EPSILON * b.abs().max(f64::MIN_POSITIVE)
    }

    #[test]
    fn matches_the_platform_within_two_ulps() {
        let mut rng = Rng::new(9);
        let mut worst: f64 = 0.0;
        for scale in [1.0, 10.0, 1e3, 1e5, REDUCED_LIMIT] {
            for _ in 0..20_000 {
                let x = rng.symmetric(scale);
                let (s, c) = sin_cos(x);
                let (s0, c0) = x.sin_cos();
                assert!(close(s, s0), "sin({x}) = {s} vs {s0}");
                assert!(close(c, c0), "cos({x}) = {c} vs {c0}");
                worst = worst.max((s - s0).abs()).max((c - c0).abs());
            }
        }
        assert!(worst <= 4.0 * f64::EPSILON, "worst absolute error {worst}");
    }

    #[test]
    fn exact_where_the_values_are_exact_and_identities_hold() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        // quadrant boundaries and negative arguments
        for k in -8..=8 {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(
                (s - s0).abs() <= 1e-15 && (c - c0).abs() <= 1e-15,
                "k = {k}"
            );
        }
        let mut rng = Rng::new(10);
        for _ in 0..10_000 {
            let x = rng.symmetric(100.0);
            let (s, c) = sin_cos(x);
            assert!((s * s + c * c - 1.0).abs() <= 4.0 * f64::EPSILON);
            let (sn, cn) = sin_cos(-x);
            assert_eq!((sn, cn), (-s, c), "odd sine, even cosine at {x}");
        }
    }

    #[test]
    fn falls_back_beyond_the_reduction_limit_and_for_non_finite() {
        for x in [2.0 * REDUCED_LIMIT, -1e300, 1e17] {
            assert_eq!(sin_cos(x), x.sin_cos());
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
        let (s, c) = sin_cos(f64::INFINITY);
        assert!(s.is_nan() && c.is_nan());
    }
}
