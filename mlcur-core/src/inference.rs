//! The mixture's inference over slices whose sizes are known at run time: the gating, the
//! highest-peak choice, the expert means and the sampling. [`crate::Mixture`] calls these with
//! its const-generic arrays and the trainer with its heap model, so both compute the same
//! numbers the same way.
//!
//! Matrices are column-major slices, as nalgebra and faer store them. Slices of mismatched
//! lengths are read as far as the shorter one goes; nothing here panics.

use crate::real::Real;

/// ln |L| - C/2 ln 2 pi, the normaliser of ln N(c | m, (L L^T)^-1) for the lower Cholesky
/// factor L of a C x C precision (column-major).
pub fn context_log_norm<T: Real>(precision_cholesky: &[T], c: usize) -> T {
    let mut log_det = T::ZERO;
    if c > 0 {
        // The diagonal: entry j of column j.
        for (j, column) in precision_cholesky.chunks_exact(c).enumerate() {
            if let Some(l) = column.get(j) {
                log_det += l.ln();
            }
        }
    }
    log_det - T::HALF * T::from_usize(c) * T::LN_2PI
}

/// ln p(c|o) + ln p(o) of a context Gaussian with mean `mean` and precision L L^T (`L` lower,
/// column-major), given ln p(o) and [`context_log_norm`]: ln p(o) + log_norm - 1/2 |L^T d|^2
/// with d = c - m. `diff` is scratch for d, as long as the context.
#[inline]
pub fn context_log_joint<T: Real>(
    context: &[T],
    mean: &[T],
    precision_cholesky: &[T],
    log_prior: T,
    log_norm: T,
    diff: &mut [T],
) -> T {
    for ((d, &c), &m) in diff.iter_mut().zip(context).zip(mean) {
        *d = c - m;
    }
    let c = context.len();
    let mut q = T::ZERO;
    if c > 0 {
        // Column j of L holds rows j..C below the diagonal: y_j = sum_{i >= j} L_ij d_i.
        for (j, column) in precision_cholesky.chunks_exact(c).enumerate() {
            let (Some(below), Some(d)) = (column.get(j..), diff.get(j..)) else { break };
            let mut y = T::ZERO;
            for (&lij, &di) in below.iter().zip(d) {
                y += lij * di;
            }
            q += y * y;
        }
    }
    log_prior + log_norm - T::HALF * q
}

/// g_o^T [c; 1], the softmax gating's logit: `weights` holds the C slopes, then the bias.
#[inline]
pub fn softmax_logit<T: Real>(weights: &[T], context: &[T]) -> T {
    let mut v = weights.get(context.len()).copied().unwrap_or(T::ZERO);
    for (&gi, &c) in weights.iter().zip(context) {
        v += gi * c;
    }
    v
}

/// The largest finite value of an unnormalised log gating, built up component by component:
/// a value that is not finite (an overflow: that component is out of reach) becomes -MAX.
#[derive(Debug, Clone, Copy)]
pub struct Reach<T> {
    max: T,
    any: bool,
}

impl<T: Real> Default for Reach<T> {
    fn default() -> Self {
        Reach { max: -T::MAX, any: false }
    }
}

impl<T: Real> Reach<T> {
    /// Takes one component's value into account: stores it in `slot`, or -MAX where it is not
    /// finite.
    #[inline(always)]
    pub fn include(&mut self, v: T, slot: &mut T) {
        if v.is_finite() {
            *slot = v;
            self.any = true;
            if v > self.max {
                self.max = v;
            }
        } else {
            *slot = -T::MAX;
        }
    }

    /// The largest finite value, or `None` when no component is in reach.
    #[inline(always)]
    pub fn max(&self) -> Option<T> {
        if self.any { Some(self.max) } else { None }
    }
}

/// [`Reach`] over a whole unnormalised log gating, in place.
#[inline]
pub fn finite_max<T: Real>(joint: &mut [T]) -> Option<T> {
    let mut reach = Reach::default();
    for v in joint.iter_mut() {
        reach.include(*v, v);
    }
    reach.max()
}

/// p(o|c) in place from the unnormalised log gating and its largest value:
/// exp(j_o - max) / sum_o' exp(j_o' - max).
#[inline]
pub fn normalise<T: Real>(values: &mut [T], max: T) {
    let mut sum = T::ZERO;
    for g in values.iter_mut() {
        *g = (*g - max).exp();
        sum += *g;
    }
    // The largest term is exp(0) = 1, so the sum is at least 1.
    let inv = T::ONE / sum;
    for g in values.iter_mut() {
        *g *= inv;
    }
}

/// ln p(o|c) in place from the unnormalised log gating and its largest value; a value that
/// underflows to -inf becomes -MAX.
#[inline]
pub fn log_normalise<T: Real>(values: &mut [T], max: T) {
    let mut sum = T::ZERO;
    for &g in values.iter() {
        sum += (g - max).exp();
    }
    let log_z = max + sum.ln();
    for g in values.iter_mut() {
        let v = *g - log_z;
        *g = if v.is_finite() { v } else { -T::MAX };
    }
}

/// Index of the largest value; ties go to the lowest index.
#[inline]
pub fn argmax<T: Real>(values: &[T]) -> usize {
    let mut best = 0;
    let mut top = None::<T>;
    for (i, &v) in values.iter().enumerate() {
        if top.is_none_or(|b| v > b) {
            best = i;
            top = Some(v);
        }
    }
    best
}

/// The highest-peak rule's score of every component, ln p(c|o) + ln p(o) - 1/2 ln |S_o| (it
/// ranks as ln p(o|c) - 1/2 ln |S_o| does), from the unnormalised log gating `joint` after
/// [`finite_max`]; `None` for a component out of reach, however sharp.
#[inline]
pub fn peak_scores<T: Real>(joint: &[T], half_log_det: &[T], scores: &mut [Option<T>]) {
    for ((s, &j), &h) in scores.iter_mut().zip(joint).zip(half_log_det) {
        *s = if j != -T::MAX { Some(j - h) } else { None };
    }
}

/// The component with the best score (the first of equal ones), `None` when none has one.
#[inline]
pub fn best_scored<T: Real>(scores: &[Option<T>]) -> Option<usize> {
    let mut best = None::<(usize, T)>;
    for (o, score) in scores.iter().enumerate() {
        if let Some(score) = *score
            && best.is_none_or(|(_, b)| score > b)
        {
            best = Some((o, score));
        }
    }
    best.map(|(o, _)| o)
}

/// The expert mean A_o^T [c; 1] into `out`, with `matrix` the (C + 1) x W matrix A_o
/// (column-major: each output's C slopes, then its bias).
#[inline]
pub fn expert_mean<T: Real>(matrix: &[T], context: &[T], out: &mut [T]) {
    let rows = context.len() + 1;
    for (y, column) in out.iter_mut().zip(matrix.chunks_exact(rows)) {
        let mut acc = column.get(rows - 1).copied().unwrap_or(T::ZERO);
        for (&aij, &c) in column.iter().zip(context) {
            acc += aij * c;
        }
        *y = acc;
    }
}

/// The component whose cumulative probability first exceeds `u` (clamped below at 0), never
/// one with probability 0; `fallback` when none has a positive probability.
#[inline]
pub fn pick<T: Real>(p: &[T], u: T, fallback: usize) -> usize {
    let u = if u < T::ZERO { T::ZERO } else { u };
    let mut cumulative = T::ZERO;
    let mut last_positive = fallback;
    for (o, &po) in p.iter().enumerate() {
        if po > T::ZERO {
            cumulative += po;
            last_positive = o;
            if u < cumulative {
                return o;
            }
        }
    }
    // u >= 1, or rounding left the sum just below u.
    last_positive
}

/// out += L z for the lower Cholesky factor L of an expert covariance (S x S, column-major)
/// and S standard-normal numbers z: a sample of N(out, L L^T).
#[inline]
pub fn add_noise<T: Real>(cholesky: &[T], normal: &[T], out: &mut [T]) {
    let s = normal.len();
    if s == 0 {
        return;
    }
    // Column j of L holds rows j..S.
    for (j, (column, &zj)) in cholesky.chunks_exact(s).zip(normal).enumerate() {
        for (y, &lij) in out.iter_mut().zip(column).skip(j) {
            *y += lij * zj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mismatched_or_empty_slices_give_results_without_panicking() {
        let mut out = [0.0f64; 3];
        expert_mean(&[1.0, 2.0, 3.0], &[1.0, 1.0], &mut out);
        assert_eq!(out, [6.0, 0.0, 0.0]);
        add_noise(&[1.0; 3], &[1.0, 1.0], &mut out);
        add_noise::<f64>(&[], &[], &mut out);
        assert_eq!(context_log_joint::<f64>(&[], &[], &[], -1.0, 0.5, &mut []), -0.5);
        assert_eq!(softmax_logit(&[2.0], &[3.0, 4.0]), 6.0);
        assert_eq!(argmax::<f32>(&[]), 0);
        assert_eq!(finite_max(&mut [f64::NAN, f64::INFINITY]), None);
        assert_eq!(best_scored::<f64>(&[None, Some(-1.0), Some(-1.0)]), Some(1));
        assert_eq!(pick(&[0.0, 0.0], 0.5f32, 1), 1);
    }
}
