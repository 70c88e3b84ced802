//! ln x in plain arithmetic (no calls, no branches), so loops over samples vectorise: the
//! responsibilities and the log-likelihood take one logarithm per sample and iteration, and the
//! libm call cost more than the arithmetic around it.
//!
//! fdlibm's method (x = 2^k m with m in [sqrt(2)/2, sqrt(2)), ln m = 2 atanh(f / (2 + f)) with
//! f = m - 1, a degree-14 polynomial), within 1 ulp. Only IEEE adds, multiplies, one division,
//! comparisons and bit moves, each exactly rounded and none fused, so every instruction set
//! gives the same bits.

/// ln 2 split so that k * LN2_HI is exact for |k| < 2^11 (fdlibm's constants).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
/// fdlibm's Lg1..Lg7: ln(1 + f) = 2s + s R(s^2) with s = f / (2 + f), R = sum LG[j] z^(j+1).
const LG: [f64; 7] = [
    f64::from_bits(0x3fe5_5555_5555_5593),
    f64::from_bits(0x3fd9_9999_9997_fa04),
    f64::from_bits(0x3fd2_4924_9422_9359),
    f64::from_bits(0x3fcc_71c5_1d8e_78af),
    f64::from_bits(0x3fc7_4664_96cb_03de),
    f64::from_bits(0x3fc3_9a09_d078_c69f),
    f64::from_bits(0x3fc2_f112_df3e_5244),
];
/// 2^54, to scale subnormal inputs into the normal range.
const TWO54: f64 = 18_014_398_509_481_984.0;
/// Bits of 2^52: or-ing an integer below 2^52 into them and subtracting 2^52 converts it.
const TWO52_BITS: u64 = 0x4330_0000_0000_0000;

/// ln x within 1 ulp: -inf at 0, NaN below 0 or for NaN, +inf at +inf.
#[inline(always)]
pub(crate) fn ln(x: f64) -> f64 {
    let subnormal = x < f64::MIN_POSITIVE;
    let xs = if subnormal { x * TWO54 } else { x };
    let bits = xs.to_bits();
    let mantissa = bits & 0x000f_ffff_ffff_ffff;
    // Set when m >= about sqrt(2): then m is halved and k raised by one.
    let up = (mantissa + 0x0009_5f64_0000_0000) & 0x0010_0000_0000_0000;
    let m = f64::from_bits(mantissa | (up ^ 0x3ff0_0000_0000_0000));
    let biased = f64::from_bits(TWO52_BITS | ((bits >> 52) & 0x7ff)) - f64::from_bits(TWO52_BITS);
    let k = biased - 1023.0 + if up != 0 { 1.0 } else { 0.0 } - if subnormal { 54.0 } else { 0.0 };
    let f = m - 1.0;
    let s = f / (2.0 + f);
    let z = s * s;
    let w = z * z;
    let t1 = w * (LG[1] + w * (LG[3] + w * LG[5]));
    let t2 = z * (LG[0] + w * (LG[2] + w * (LG[4] + w * LG[6])));
    let r = t2 + t1;
    let hfsq = 0.5 * f * f;
    let y = k * LN2_HI - ((hfsq - (s * (hfsq + r) + k * LN2_LO)) - f);
    if x == 0.0 {
        f64::NEG_INFINITY
    } else if x == f64::INFINITY {
        x
    } else if x > 0.0 {
        y
    } else {
        f64::NAN
    }
}

/// ln x of every element, in place.
pub(crate) fn ln_in_place(xs: &mut [f64]) {
    crate::fastexp::map_in_place(xs, ln);
}

#[cfg(test)]
mod tests {
    use super::ln;
    use crate::fastexp::ulps;
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn agrees_with_std_to_one_ulp() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst = 0;
        for _ in 0..200_000 {
            // Uniform in the exponent, so every binade is tried, subnormals included.
            let x = 2f64.powf(rng.random_range(-1074.0..1024.0));
            if x.is_finite() && x > 0.0 {
                worst = worst.max(ulps(ln(x), x.ln()));
            }
        }
        for _ in 0..200_000 {
            let x: f64 = rng.random_range(0.5..2.0);
            worst = worst.max(ulps(ln(x), x.ln()));
        }
        assert!(worst <= 1, "worst error {worst} ulp");
    }

    #[test]
    fn special_values() {
        assert_eq!(ln(1.0), 0.0);
        assert_eq!(ln(0.0), f64::NEG_INFINITY);
        assert_eq!(ln(-0.0), f64::NEG_INFINITY);
        assert!(ln(-1.0).is_nan());
        assert!(ln(f64::NAN).is_nan());
        assert_eq!(ln(f64::INFINITY), f64::INFINITY);
        assert!(ln(f64::NEG_INFINITY).is_nan());
        for x in [f64::MAX, f64::MIN_POSITIVE, f64::from_bits(1), std::f64::consts::E] {
            assert!(ulps(ln(x), x.ln()) <= 1, "{x}");
        }
    }
}
