//! e^x in plain arithmetic (no calls, no branches), so loops over samples vectorise. The dual
//! and the weight step evaluate millions of exponentials per fit; the libm call was a third of
//! the fit time.
//!
//! Only IEEE adds, multiplies, fused multiply-adds, comparisons, `floor` and bit moves are used,
//! each exactly rounded, so every instruction set gives the same bits and model files stay
//! reproducible. Call it from code compiled with FMA (a pulp dispatch): elsewhere `mul_add` is
//! a slow (though exact) library call.

/// 1.5 * 2^52: adding it to |v| < 2^51 rounds v to the nearest integer.
const SHIFT: f64 = 6_755_399_441_055_744.0;
/// ln 2 split so that k * LN2_HI is exact for |k| < 2^11 (fdlibm's constants).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// Above this e^x overflows.
const OVERFLOW: f64 = 709.782_712_893_384;
/// Below this e^x is subnormal: flushed to 0, because arithmetic on subnormals takes a slow
/// microcode path on x86 (whole sums ran many times slower), and no sum here needs them.
const UNDERFLOW: f64 = -708.396_418_532_264_1;

/// 2^k for an integer-valued k in [-1022, 1023], built from the exponent bits.
#[inline(always)]
fn pow2(k: f64) -> f64 {
    // k + 1023 + SHIFT holds k + 1023 in its low mantissa bits; shift them into the exponent.
    f64::from_bits((k + (SHIFT + 1023.0)).to_bits() << 52)
}

/// e^x within 2 ulp of the correctly rounded value; NaN for NaN, +inf above about 709.78, 0
/// below about -708.40 (where e^x is subnormal).
#[inline(always)]
pub(crate) fn exp(x: f64) -> f64 {
    // Clamp so the scaling below stays in range and every intermediate is a normal number
    // (NaN passes the comparisons unchanged); out-of-range results are selected at the end.
    let xc = if x > 709.8 {
        709.8
    } else if x < UNDERFLOW {
        -700.0
    } else {
        x
    };
    // x = k ln 2 + r with |r| <= ln 2 / 2.
    let k = (xc * std::f64::consts::LOG2_E + SHIFT) - SHIFT;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    // e^r by Taylor to degree 13 (the next term is below 5e-18 relative), in Estrin's scheme
    // with fused multiply-adds: a dependency chain of 5 instead of 14 keeps the pipes full.
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let p01 = r + 1.0;
    let p23 = r.mul_add(1.0 / 6.0, 0.5);
    let p45 = r.mul_add(1.0 / 120.0, 1.0 / 24.0);
    let p67 = r.mul_add(1.0 / 5_040.0, 1.0 / 720.0);
    let p89 = r.mul_add(1.0 / 362_880.0, 1.0 / 40_320.0);
    let p1011 = r.mul_add(1.0 / 39_916_800.0, 1.0 / 3_628_800.0);
    let p1213 = r.mul_add(1.0 / 6_227_020_800.0, 1.0 / 479_001_600.0);
    let q0 = p23.mul_add(r2, p01);
    let q1 = p67.mul_add(r2, p45);
    let q2 = p1011.mul_add(r2, p89);
    let s0 = q1.mul_add(r4, q0);
    let s1 = p1213.mul_add(r4, q2);
    let p = s1.mul_add(r8, s0);
    // 2^k in two halves, each a normal number for every k the clamp allows.
    let k1 = (k * 0.5).floor();
    let y = p * pow2(k1) * pow2(k - k1);
    if x > OVERFLOW {
        f64::INFINITY
    } else if x < UNDERFLOW {
        0.0
    } else {
        y
    }
}

/// f of every element, in place, compiled for the best instruction set pulp finds (f is
/// inlined into the loop, so it vectorises).
#[inline(always)]
pub(crate) fn map_in_place<F: Fn(f64) -> f64>(xs: &mut [f64], f: F) {
    struct Task<'a, F>(&'a mut [f64], F);
    impl<F: Fn(f64) -> f64> pulp::WithSimd for Task<'_, F> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) {
            for x in self.0.iter_mut() {
                *x = (self.1)(*x);
            }
        }
    }
    pulp::Arch::new().dispatch(Task(xs, f));
}

/// e^x of every element, in place.
pub(crate) fn exp_in_place(xs: &mut [f64]) {
    map_in_place(xs, exp);
}

/// Stable ln sum exp of a slice (-inf for an empty slice or all -inf), vectorised.
pub fn log_sum_exp(values: &[f64]) -> f64 {
    struct Task<'a>(&'a [f64], f64, &'a mut Vec<f64>);
    impl pulp::WithSimd for Task<'_> {
        type Output = f64;
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) -> f64 {
            let (v, max, e) = (self.0, self.1, self.2);
            // The exponentials in a plain loop of their own, then the sums: with exp inside
            // the 8-lane sum loop it did not vectorise, and inside a closure it lost the
            // dispatch's FMA (several times slower).
            e.clear();
            e.extend_from_slice(v);
            for x in e.iter_mut() {
                *x = exp(*x - max);
            }
            let mut acc = [0.0f64; 8];
            let mut chunks = e.chunks_exact(8);
            for c in &mut chunks {
                for l in 0..8 {
                    acc[l] += c[l];
                }
            }
            let mut tail = 0.0;
            for x in chunks.remainder() {
                tail += x;
            }
            ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail
        }
    }
    thread_local! {
        static SCRATCH: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
    }
    let max = max_of(values);
    if !max.is_finite() {
        return max;
    }
    let sum = SCRATCH.with_borrow_mut(|e| pulp::Arch::new().dispatch(Task(values, max, e)));
    max + sum.ln()
}

/// The largest element (-inf for an empty slice; NaN if any element is NaN).
#[inline(always)]
pub(crate) fn max_of(values: &[f64]) -> f64 {
    // 8 lanes of maxima (a NaN never wins a comparison) and of sums of 0 x, which is 0 for
    // finite x and NaN otherwise: both vectorise. Only a non-finite element (rare) costs a second look,
    // to tell NaN from infinity.
    let (mut acc, mut finite) = ([f64::NEG_INFINITY; 8], [0.0f64; 8]);
    let mut chunks = values.chunks_exact(8);
    for c in &mut chunks {
        for l in 0..8 {
            acc[l] = if c[l] > acc[l] { c[l] } else { acc[l] };
            finite[l] += c[l] * 0.0;
        }
    }
    let mut tail_finite = 0.0;
    for &x in chunks.remainder() {
        acc[0] = if x > acc[0] { x } else { acc[0] };
        tail_finite += x * 0.0;
    }
    let suspect = finite.iter().any(|f| f.is_nan()) || tail_finite.is_nan();
    if suspect && values.iter().any(|x| x.is_nan()) {
        return f64::NAN;
    }
    acc.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

/// Distance in units in the last place.
#[cfg(test)]
pub(crate) fn ulps(a: f64, b: f64) -> u64 {
    (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
}

#[cfg(test)]
mod tests {
    use super::{exp, ulps};
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn agrees_with_std_to_two_ulp() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut worst = 0;
        for _ in 0..200_000 {
            let x: f64 = rng.random_range(-708.39..709.7);
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        for _ in 0..200_000 {
            let x: f64 = rng.random_range(-2.0..2.0);
            worst = worst.max(ulps(exp(x), x.exp()));
        }
        assert!(worst <= 2, "worst error {worst} ulp");
    }

    #[test]
    fn log_sum_exp_is_stable() {
        assert_eq!(super::log_sum_exp(&[-1e4, -1e4]), -1e4 + 2f64.ln());
        assert_eq!(super::log_sum_exp(&[]), f64::NEG_INFINITY);
        let v: Vec<f64> = (0..21).map(|i| i as f64 * 0.5 - 3.0).collect();
        let direct = v.iter().map(|x| x.exp()).sum::<f64>().ln();
        assert!((super::log_sum_exp(&v) - direct).abs() < 1e-14);
        assert!(super::log_sum_exp(&[1.0, f64::NAN]).is_nan());
    }

    #[test]
    fn max_of_tells_nan_from_infinity() {
        use super::max_of;
        let mut v: Vec<f64> = (0..21).map(|i| (i * 7 % 11) as f64).collect();
        assert_eq!(max_of(&v), 10.0);
        assert_eq!(max_of(&[]), f64::NEG_INFINITY);
        v[3] = f64::INFINITY;
        assert_eq!(max_of(&v), f64::INFINITY);
        v[3] = f64::NEG_INFINITY;
        assert_eq!(max_of(&v), 10.0);
        for at in [2, 19] {
            // In a full group of 8 and in the tail.
            let mut w = v.clone();
            w[at] = f64::NAN;
            assert!(max_of(&w).is_nan());
        }
        assert_eq!(max_of(&[f64::NEG_INFINITY; 9]), f64::NEG_INFINITY);
    }

    #[test]
    fn special_values() {
        assert_eq!(exp(0.0), 1.0);
        assert!(exp(f64::NAN).is_nan());
        assert_eq!(exp(f64::INFINITY), f64::INFINITY);
        assert_eq!(exp(710.0), f64::INFINITY);
        assert_eq!(exp(f64::NEG_INFINITY), 0.0);
        assert_eq!(exp(-746.0), 0.0);
        // Subnormal results are flushed; the smallest normal ones are accurate.
        assert_eq!(exp(-709.0), 0.0);
        assert!(ulps(exp(-708.3), (-708.3f64).exp()) <= 2);
        assert!(exp(-708.3) >= f64::MIN_POSITIVE);
        assert!(exp(709.7).is_finite());
    }
}
