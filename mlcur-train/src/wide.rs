//! Eight f64 lanes in the registers of whatever instruction set pulp picks, with every lane
//! computed the same way on each: the kernels' unit of work. Sums kept per lane and added in
//! a fixed tree give the same bits whatever the register width.

/// Values per [`Wide`]: one AVX-512 register, two AVX2 ones, or eight scalars.
pub(crate) const LANES: usize = 8;

/// What a [`Wide`] loads and stores.
pub(crate) type Lanes = [f64; LANES];

/// LANES values in the registers of the instruction set pulp picked (only the first
/// `LANES / S::F64_LANES` parts are used; pulp has no f64 vectors wider than 8). Lane l holds
/// value l on every instruction set, so all give the same bits.
#[derive(Clone, Copy)]
pub(crate) struct Wide<S: pulp::Simd>([S::f64s; LANES]);

impl<S: pulp::Simd> Wide<S> {
    const PARTS: usize = LANES / S::F64_LANES;

    #[inline(always)]
    pub fn splat(simd: S, x: f64) -> Self {
        Wide([simd.splat_f64s(x); LANES])
    }

    #[inline(always)]
    pub fn load(simd: S, x: &Lanes) -> Self {
        let (parts, _) = S::as_simd_f64s(x);
        let mut out = Self::splat(simd, 0.0);
        out.0[..Self::PARTS].copy_from_slice(&parts[..Self::PARTS]);
        out
    }

    /// self * b + c, fused.
    #[inline(always)]
    pub fn mul_add(self, simd: S, b: Self, c: Self) -> Self {
        let mut out = c;
        for h in 0..Self::PARTS {
            out.0[h] = simd.mul_add_f64s(self.0[h], b.0[h], c.0[h]);
        }
        out
    }

    #[inline(always)]
    pub fn mul(self, simd: S, b: Self) -> Self {
        let mut out = b;
        for h in 0..Self::PARTS {
            out.0[h] = simd.mul_f64s(self.0[h], b.0[h]);
        }
        out
    }

    #[inline(always)]
    pub fn add(self, simd: S, b: Self) -> Self {
        let mut out = b;
        for h in 0..Self::PARTS {
            out.0[h] = simd.add_f64s(self.0[h], b.0[h]);
        }
        out
    }

    #[inline(always)]
    pub fn store(self, out: &mut Lanes) {
        let (parts, _) = S::as_mut_simd_f64s(out);
        parts[..Self::PARTS].copy_from_slice(&self.0[..Self::PARTS]);
    }
}

/// The LANES values of `x` from `at`, as an array.
#[inline(always)]
pub(crate) fn lanes(x: &[f64], at: usize) -> &Lanes {
    x[at..at + LANES].try_into().unwrap_or(&[0.0; LANES])
}

const _: () = assert!(LANES == 8, "lane_sum adds 8 lanes");

/// The lanes' sum in a fixed order.
#[inline(always)]
pub(crate) fn lane_sum(a: &Lanes) -> f64 {
    ((a[0] + a[1]) + (a[2] + a[3])) + ((a[4] + a[5]) + (a[6] + a[7]))
}

/// Lane t of the result is [`lane_sum`] of `x[t]` (the same additions in the same tree), done
/// as three rounds of adjacent pairs across eight vectors at once, which compile to vector
/// shuffles and adds instead of 56 scalar additions.
#[inline(always)]
pub(crate) fn lane_sums(x: [&Lanes; LANES]) -> Lanes {
    #[inline(always)]
    fn pairs(a: &Lanes, b: &Lanes) -> Lanes {
        core::array::from_fn(|j| {
            let (v, j) = if j < LANES / 2 { (a, j) } else { (b, j - LANES / 2) };
            v[2 * j] + v[2 * j + 1]
        })
    }
    let l1 = [pairs(x[0], x[1]), pairs(x[2], x[3]), pairs(x[4], x[5]), pairs(x[6], x[7])];
    let l2 = [pairs(&l1[0], &l1[1]), pairs(&l1[2], &l1[3])];
    pairs(&l2[0], &l2[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lane_sums_are_lane_sum_bit_for_bit() {
        // Values whose sums round differently in other trees.
        let x: [Lanes; LANES] = core::array::from_fn(|t| {
            core::array::from_fn(|l| {
                ((t * 8 + l) as f64 * 0.37).sin() * 10f64.powi((l % 5) as i32 * 4)
            })
        });
        let sums = lane_sums(core::array::from_fn(|t| &x[t]));
        for t in 0..LANES {
            assert_eq!(sums[t].to_bits(), lane_sum(&x[t]).to_bits(), "vector {t}");
        }
    }
}
