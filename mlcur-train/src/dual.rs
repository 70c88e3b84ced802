//! The convex 1-D dual that sets each component's entropy scale alpha_o so its curriculum keeps
//! at least n_eff effective samples:
//!
//! g(alpha) = alpha ln sum_i exp((r_i - r_max) / alpha + ln nu~_i) + r_max - alpha H_min
//!
//! g'(alpha) = H(nu) - H_min with nu_i ~ exp(r_i / alpha) nu~_i and H(nu) = -sum nu (ln nu - ln nu~),
//! the entropy of the constraint; g''(alpha) = Var_nu(r) / alpha^3 >= 0. It is minimised over
//! theta = ln alpha with argmin's L-BFGS (More-Thuente line search) inside [1e-6, 1e8], the
//! reference's bounds (argmin has no L-BFGS-B: a step that leaves them ends the run), to a
//! gradient of 1e-3, then polished by safeguarded Newton steps on g'(alpha) = 0 inside a
//! bracket, so the constraint holds to 1e-10 whenever the optimum is inside the bounds (Newton
//! converges quadratically there, which is cheaper than driving L-BFGS further; the solve starts
//! from the previous iteration's alpha).

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;

use crate::fastexp::{exp, max_of};
use crate::wide::{LANES, Wide, lane_sum, lanes};

/// Bounds of alpha.
pub const ALPHA_MIN: f64 = 1e-6;
/// Bounds of alpha.
pub const ALPHA_MAX: f64 = 1e8;

/// g, g', g'' and the constraint entropy at one alpha.
#[derive(Debug, Clone, Copy)]
pub(crate) struct DualValue {
    pub value: f64,
    pub slope: f64,
    pub curvature: f64,
    pub entropy: f64,
}

/// Z = sum exp(u_i - u_max), sum e_i r'_i and sum e_i r'_i^2 with r' = r - r_max and
/// u = r' / alpha + ln nu~, over 8 fixed lanes (vectorised, same bits on every instruction set).
struct Sums<'a> {
    /// r', computed once per solve.
    shifted: &'a [f64],
    log_resp: &'a [f64],
    inv_alpha: f64,
    /// The exponents, then the exponentials (reused across evaluations).
    scratch: &'a mut Vec<f64>,
}

impl pulp::WithSimd for Sums<'_> {
    type Output = (f64, [f64; 3]);

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) -> (f64, [f64; 3]) {
        // Simple loops over buffers: the form the loop vectoriser handles (lanes of a fused
        // loop with a max and three sums did not vectorise).
        let Sums { shifted: r, log_resp, inv_alpha, scratch: e } = self;
        e.clear();
        e.extend(r.iter().zip(log_resp).map(|(ri, li)| ri * inv_alpha + li));
        let u_max = max_of(e);
        for x in e.iter_mut() {
            *x = exp(*x - u_max);
        }
        // Explicit vectors: as plain loops over [[f64; 8]; 3] the vectoriser shuffled the three
        // sums together, a large share of an evaluation.
        let zero = Wide::splat(simd, 0.0);
        let (mut a0, mut a1, mut a2) = (zero, zero, zero);
        let n8 = e.len() / LANES * LANES;
        for (ec, rc) in e[..n8].chunks_exact(LANES).zip(r[..n8].chunks_exact(LANES)) {
            let (ec, rc) = (Wide::load(simd, lanes(ec, 0)), Wide::load(simd, lanes(rc, 0)));
            // e r' and (e r') r', each rounded (no fused multiply-add), as the scalar tail.
            let m = ec.mul(simd, rc);
            a0 = a0.add(simd, ec);
            a1 = a1.add(simd, m);
            a2 = a2.add(simd, m.mul(simd, rc));
        }
        let mut acc = [[0.0f64; LANES]; 3];
        a0.store(&mut acc[0]);
        a1.store(&mut acc[1]);
        a2.store(&mut acc[2]);
        for i in n8..e.len() {
            let rp = r[i];
            acc[0][i - n8] += e[i];
            acc[1][i - n8] += e[i] * rp;
            acc[2][i - n8] += e[i] * rp * rp;
        }
        (u_max, [lane_sum(&acc[0]), lane_sum(&acc[1]), lane_sum(&acc[2])])
    }
}

/// One component's dual data: r' = r - r_max (shared by every evaluation of a solve), r_max
/// and ln nu~.
struct Problem<'a> {
    shifted: &'a [f64],
    r_max: f64,
    log_resp: &'a [f64],
    h_min: f64,
}

impl<'a> Problem<'a> {
    /// The problem, with r' in `buffer` (reused from solve to solve).
    fn new(r: &[f64], log_resp: &'a [f64], h_min: f64, buffer: &'a mut Vec<f64>) -> Self {
        let r_max = max_of(r);
        buffer.clear();
        buffer.extend(r.iter().map(|x| x - r_max));
        Problem { shifted: buffer, r_max, log_resp, h_min }
    }

    /// The dual in one pass over the samples (and one for the largest exponent).
    fn evaluate(&self, alpha: f64) -> DualValue {
        thread_local! {
            static SCRATCH: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
        }
        let (u_max, [z, m1, m2]) = SCRATCH.with_borrow_mut(|scratch| {
            pulp::Arch::new().dispatch(Sums {
                shifted: self.shifted,
                log_resp: self.log_resp,
                inv_alpha: 1.0 / alpha,
                scratch,
            })
        });
        let log_z = u_max + z.ln();
        let (mean, second) = (m1 / z, m2 / z);
        let var = (second - mean * mean).max(0.0);
        let entropy = log_z - mean / alpha;
        DualValue {
            value: alpha * log_z + self.r_max - alpha * self.h_min,
            slope: entropy - self.h_min,
            curvature: var / (alpha * alpha * alpha),
            entropy,
        }
    }
}

/// Evaluates the dual at `alpha`.
#[cfg(test)]
pub(crate) fn evaluate(r: &[f64], log_resp: &[f64], h_min: f64, alpha: f64) -> DualValue {
    Problem::new(r, log_resp, h_min, &mut Vec::new()).evaluate(alpha)
}

/// The dual over theta = ln alpha, for argmin. Cost and gradient share one evaluation.
struct Dual<'a> {
    problem: &'a Problem<'a>,
    cache: RefCell<Option<(f64, DualValue)>>,
}

impl Dual<'_> {
    /// The dual at alpha = exp(theta). Outside the bounds (or at a non-finite theta, which a
    /// degenerate quasi-Newton step can produce) it is an error: argmin stops, and the polish
    /// below settles the bounds by bracketing.
    fn at(&self, theta: f64) -> Result<DualValue, argmin::core::Error> {
        if let Some((t, v)) = *self.cache.borrow()
            && t == theta
        {
            return Ok(v);
        }
        let alpha = theta.exp();
        if !(alpha.is_finite() && (ALPHA_MIN..=ALPHA_MAX).contains(&alpha)) {
            return Err(argmin::core::Error::msg("alpha left its bounds"));
        }
        let v = self.problem.evaluate(alpha);
        *self.cache.borrow_mut() = Some((theta, v));
        Ok(v)
    }
}

impl CostFunction for Dual<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.at(p[0])?.value)
    }
}

impl Gradient for Dual<'_> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        // d/dtheta = alpha d/dalpha.
        Ok(vec![p[0].exp() * self.at(p[0])?.slope])
    }
}

/// The solution for one component.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlphaSolution {
    /// alpha_o.
    pub alpha: f64,
    /// Constraint entropy H(nu_o) at alpha_o.
    pub entropy: f64,
    /// alpha hit a bound: at the upper one the constraint cannot be met (too few samples for
    /// this component); at the lower one it is inactive.
    pub at_bound: bool,
}

/// Minimises the dual starting from `alpha0` (the previous iteration's alpha).
pub(crate) fn solve(r: &[f64], log_resp: &[f64], h_min: f64, alpha0: f64) -> AlphaSolution {
    thread_local! {
        static SHIFTED: RefCell<Vec<f64>> = const { RefCell::new(Vec::new()) };
    }
    SHIFTED.with_borrow_mut(|buffer| solve_with(&Problem::new(r, log_resp, h_min, buffer), alpha0))
}

fn solve_with(data: &Problem<'_>, alpha0: f64) -> AlphaSolution {
    let problem = Dual { problem: data, cache: RefCell::new(None) };
    let theta0 = alpha0.clamp(ALPHA_MIN, ALPHA_MAX).ln();
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 5)
        .with_tolerance_grad(1e-3)
        .and_then(|s| s.with_tolerance_cost(1e-9));
    let result = solver.ok().and_then(|s| {
        Executor::new(problem, s)
            .configure(|state| state.param(vec![theta0]).max_iters(50))
            .run()
            .ok()
    });
    let (theta, last) = match result {
        Some(mut res) => {
            let best = res.state().get_best_param().map(|p| p[0]).filter(|t| t.is_finite());
            let last = res.problem.problem.take().and_then(|d| d.cache.into_inner());
            (best.unwrap_or(theta0), last)
        }
        None => (theta0, None),
    };
    let alpha = theta.exp().clamp(ALPHA_MIN, ALPHA_MAX);
    // L-BFGS usually ends on its best point: its evaluation there starts the polish.
    let known = last.filter(|(t, _)| *t == theta && theta.exp() == alpha).map(|(_, v)| v);
    polish(data, alpha, known)
}

/// Safeguarded Newton on g'(alpha) = 0 (g' is increasing): keeps a bracket, falls back to
/// bisection in log alpha when a Newton step leaves it.
fn polish(problem: &Problem<'_>, alpha: f64, known: Option<DualValue>) -> AlphaSolution {
    const TOL: f64 = 1e-10;
    let eval = |a: f64| problem.evaluate(a);
    let mut a = alpha.clamp(ALPHA_MIN, ALPHA_MAX);
    let mut v = known.unwrap_or_else(|| eval(a));
    if v.slope.abs() <= TOL {
        return AlphaSolution { alpha: a, entropy: v.entropy, at_bound: false };
    }
    // Newton inside a bracket of the root of the increasing g'. A bound joins the bracket only
    // once it is evaluated, which happens when a step would reach it: if it does not bracket,
    // the constraint cannot be met inside the bounds and the bound is the answer.
    let (mut lo, mut hi) = (ALPHA_MIN, ALPHA_MAX);
    let (mut lo_known, mut hi_known) = (false, false);
    if v.slope < 0.0 {
        (lo, lo_known) = (a, true);
    } else {
        (hi, hi_known) = (a, true);
    }
    for _ in 0..200 {
        let newton = a - v.slope / v.curvature;
        let inside = newton.is_finite() && newton > lo && newton < hi;
        let bracketed = lo_known && hi_known;
        if !inside && !bracketed {
            let (bound, slope_ok): (f64, fn(f64) -> bool) =
                if lo_known { (ALPHA_MAX, |s| s > 0.0) } else { (ALPHA_MIN, |s| s < 0.0) };
            let bv = if a == bound { v } else { eval(bound) };
            if !slope_ok(bv.slope) {
                return AlphaSolution { alpha: bound, entropy: bv.entropy, at_bound: true };
            }
            (lo_known, hi_known) = (true, true);
        }
        a = if inside { newton } else { (lo * hi).sqrt() };
        v = eval(a);
        if v.slope.abs() <= TOL {
            break;
        }
        if v.slope < 0.0 {
            lo = a;
        } else {
            hi = a;
        }
    }
    AlphaSolution { alpha: a, entropy: v.entropy, at_bound: false }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data(n: usize) -> (Vec<f64>, Vec<f64>) {
        let r: Vec<f64> =
            (0..n).map(|i| -((i * 37 % 101) as f64) * 0.3 - (i as f64).sqrt()).collect();
        (r, vec![0.0; n])
    }

    #[test]
    fn optimum_meets_the_entropy_constraint() {
        let (r, lr) = data(500);
        for n_eff in [2.0, 10.0, 50.0, 250.0] {
            let h = f64::ln(n_eff);
            let s = solve(&r, &lr, h, 1.0);
            assert!(!s.at_bound);
            assert!((s.entropy - h).abs() < 1e-6, "n_eff {n_eff}: {} vs {h}", s.entropy);
            // It is the minimum: neighbours are higher.
            let g = |a: f64| evaluate(&r, &lr, h, a).value;
            assert!(g(s.alpha) <= g(s.alpha * 1.01) && g(s.alpha) <= g(s.alpha / 1.01));
        }
    }

    #[test]
    fn sums_give_the_same_bits_on_every_instruction_set() {
        // 1003 samples: whole vectors and a tail.
        let (r, lr) = data(1003);
        let lr: Vec<f64> = lr.iter().enumerate().map(|(i, _)| -((i % 5) as f64) * 0.2).collect();
        let mut buffer = Vec::new();
        let p = Problem::new(&r, &lr, 1.0, &mut buffer);
        let sums = |scratch| Sums { shifted: p.shifted, log_resp: &lr, inv_alpha: 0.7, scratch };
        let (mut e1, mut e2) = (Vec::new(), Vec::new());
        let best = pulp::Arch::new().dispatch(sums(&mut e1));
        let scalar = pulp::Simd::vectorize(pulp::Scalar::new(), sums(&mut e2));
        let bits = |(m, s): (f64, [f64; 3])| (m.to_bits(), s.map(f64::to_bits));
        assert_eq!(bits(best), bits(scalar));
    }

    #[test]
    fn infeasible_constraint_hits_the_upper_bound() {
        let (r, lr) = data(20);
        // 30 effective samples out of 20 cannot be had.
        let s = solve(&r, &lr, f64::ln(30.0), 1.0);
        assert!(s.at_bound && s.alpha == ALPHA_MAX);
        assert!(s.entropy < f64::ln(30.0));
    }

    #[test]
    fn curvature_matches_finite_differences() {
        let (r, lr) = data(50);
        let a = 3.0;
        let h = 1e-5;
        let fd =
            (evaluate(&r, &lr, 1.0, a + h).slope - evaluate(&r, &lr, 1.0, a - h).slope) / (2.0 * h);
        assert!((evaluate(&r, &lr, 1.0, a).curvature - fd).abs() < 1e-5 * (1.0 + fd.abs()));
        let gfd =
            (evaluate(&r, &lr, 1.0, a + h).value - evaluate(&r, &lr, 1.0, a - h).value) / (2.0 * h);
        assert!((evaluate(&r, &lr, 1.0, a).slope - gfd).abs() < 1e-5);
    }
}
