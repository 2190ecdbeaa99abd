//! Two `f64` lanes held in one SSE2 register on x86-64, for the planar neighbour loop.
//!
//! The engine otherwise leaves vectorisation to the compiler. In the neighbour loop that
//! choice is unstable: whether the running sums of the projections stay packed from one
//! neighbour to the next or are taken apart and packed again at every neighbour flips with
//! unrelated changes elsewhere in the sweep (docs/performance.md, "The engine"). A pair type makes the sums vectors in the compiler's own representation, so
//! there is nothing left to choose.
//!
//! Every operation is the IEEE operation on each lane, in the same order as scalar code
//! would do it, so results are bit-identical to the scalar law (tested). On other
//! architectures the pair is a plain array and the same code compiles to scalar or
//! auto-vectorised arithmetic.

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod sse2 {
    use std::arch::x86_64::{
        __m128d, _mm_add_pd, _mm_loadu_pd, _mm_mul_pd, _mm_set1_pd, _mm_storeu_pd, _mm_sub_pd,
        _mm_unpackhi_pd, _mm_unpacklo_pd,
    };

    /// Two lanes, `[lo, hi]`.
    #[derive(Clone, Copy)]
    pub struct Pair(__m128d);

    // SAFETY (every `unsafe` block below): SSE2 is part of the x86-64 baseline and is
    // enabled for this build (`target_feature = "sse2"` above), so its intrinsics are
    // defined on every machine the code runs on; the loads and stores touch exactly the
    // two elements of a slice whose length is checked first.
    #[allow(unsafe_code)]
    impl Pair {
        /// The first two values of `v`.
        #[inline(always)]
        pub fn load(v: &[f64]) -> Self {
            let v = &v[..2];
            Pair(unsafe { _mm_loadu_pd(v.as_ptr()) })
        }
        /// Both lanes `x`.
        #[inline(always)]
        pub fn splat(x: f64) -> Self {
            Pair(unsafe { _mm_set1_pd(x) })
        }
        /// Writes the lanes into the first two values of `out`.
        #[inline(always)]
        pub fn store(self, out: &mut [f64]) {
            let out = &mut out[..2];
            unsafe { _mm_storeu_pd(out.as_mut_ptr(), self.0) }
        }
        /// `([a.lo, b.lo], [a.hi, b.hi])`: the lanes of two pairs regrouped (a 2 x 2
        /// transpose).
        #[inline(always)]
        pub fn interleave(a: Self, b: Self) -> (Self, Self) {
            unsafe {
                (
                    Pair(_mm_unpacklo_pd(a.0, b.0)),
                    Pair(_mm_unpackhi_pd(a.0, b.0)),
                )
            }
        }
    }

    /// Lane-wise `+`, `-`, `*` by the SSE2 instruction of each.
    macro_rules! lanewise {
        ($($trait:ident $method:ident $instruction:ident),*) => {$(
            #[allow(unsafe_code)]
            impl std::ops::$trait for Pair {
                type Output = Pair;
                #[inline(always)]
                fn $method(self, o: Pair) -> Pair {
                    Pair(unsafe { $instruction(self.0, o.0) })
                }
            }
        )*};
    }
    lanewise!(Add add _mm_add_pd, Sub sub _mm_sub_pd, Mul mul _mm_mul_pd);
}

// Compiled for the tests everywhere, so that it is checked against the SSE2 one.
#[cfg(any(test, not(all(target_arch = "x86_64", target_feature = "sse2"))))]
mod portable {
    /// Two lanes, `[lo, hi]`.
    #[derive(Clone, Copy)]
    pub struct Pair([f64; 2]);

    impl Pair {
        /// The first two values of `v`.
        #[inline(always)]
        pub fn load(v: &[f64]) -> Self {
            Pair([v[0], v[1]])
        }
        /// Both lanes `x`.
        #[inline(always)]
        pub fn splat(x: f64) -> Self {
            Pair([x, x])
        }
        /// Writes the lanes into the first two values of `out`.
        #[inline(always)]
        pub fn store(self, out: &mut [f64]) {
            out[..2].copy_from_slice(&self.0);
        }
        /// `([a.lo, b.lo], [a.hi, b.hi])`: the lanes of two pairs regrouped (a 2 x 2
        /// transpose).
        #[inline(always)]
        pub fn interleave(a: Self, b: Self) -> (Self, Self) {
            (Pair([a.0[0], b.0[0]]), Pair([a.0[1], b.0[1]]))
        }
    }

    /// Lane-wise `+`, `-`, `*`.
    macro_rules! lanewise {
        ($($trait:ident $method:ident $op:tt),*) => {$(
            impl std::ops::$trait for Pair {
                type Output = Pair;
                #[inline(always)]
                fn $method(self, o: Pair) -> Pair {
                    Pair([self.0[0] $op o.0[0], self.0[1] $op o.0[1]])
                }
            }
        )*};
    }
    lanewise!(Add add +, Sub sub -, Mul mul *);
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
pub use portable::Pair;
#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
pub use sse2::Pair;

#[cfg(test)]
mod tests {
    use super::*;
    use bearing_linalg::Rng;

    /// Each operation of `$pair` against the scalar operations, bit for bit.
    macro_rules! check_lanes {
        ($pair:ty) => {{
            let mut rng = Rng::new(21);
            for _ in 0..10_000 {
                let a = [rng.symmetric(10.0), rng.symmetric(1e-3)];
                let b = [rng.symmetric(1e3), rng.symmetric(1.0)];
                let (pa, pb) = (<$pair>::load(&a), <$pair>::load(&b));
                let mut out = [0.0; 2];
                let bits = |v: [f64; 2]| v.map(f64::to_bits);
                (pa + pb).store(&mut out);
                assert_eq!(bits(out), bits([a[0] + b[0], a[1] + b[1]]));
                (pa - pb).store(&mut out);
                assert_eq!(bits(out), bits([a[0] - b[0], a[1] - b[1]]));
                (pa * pb).store(&mut out);
                assert_eq!(bits(out), bits([a[0] * b[0], a[1] * b[1]]));
                let (lo, hi) = <$pair>::interleave(pa, pb);
                lo.store(&mut out);
                assert_eq!(bits(out), bits([a[0], b[0]]));
                hi.store(&mut out);
                assert_eq!(bits(out), bits([a[1], b[1]]));
                <$pair>::splat(b[1]).store(&mut out);
                assert_eq!(out, [b[1]; 2]);
            }
            // signed zeros and NaN go through as in scalar arithmetic
            let mut out = [0.0; 2];
            (<$pair>::load(&[-0.0, f64::NAN]) + <$pair>::splat(-0.0)).store(&mut out);
            assert!(out[0] == 0.0 && out[0].is_sign_negative() && out[1].is_nan());
        }};
    }

    #[test]
    fn lanes_are_the_scalar_operations_bit_for_bit() {
        check_lanes!(Pair);
        check_lanes!(super::portable::Pair);
    }

    #[test]
    fn load_and_store_take_the_first_two_values() {
        let v = [1.0, 2.0, 3.0];
        let mut out = [0.0; 3];
        Pair::load(&v[1..]).store(&mut out[1..]);
        assert_eq!(out, [0.0, 2.0, 3.0]);
    }
}
