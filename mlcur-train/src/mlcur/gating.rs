//! The gating refitted to the experts ([`crate::GatingFit::Responsibilities`] and
//! [`crate::GatingFit::Widened`], not in the paper).
//!
//! The paper fits each context Gaussian p(c|o) to its component's curriculum. Where a context
//! lies outside every curriculum, the Gaussians' tails choose the expert, and the broader one
//! wins there whether or not its expert ever reproduced a demonstration like it. This refit
//! keeps the experts and fits each context Gaussian to the demonstrations its expert explains,
//! weighted by
//!
//!   p(o | w_i, c_i) = p(w_i | c_i, o) / sum_k p(w_i | c_i, k)     (equal priors, as eq. 6's),
//!
//! the E-step of a mixture whose experts are held fixed. Every demonstration then counts for
//! some component, so the Gaussians cover the data, and each covers the part its expert fits.
//!
//! Widened, the weights are (1 - s) nu_o / sum nu_o + s r_o / sum r_o, with r_o those
//! responsibilities and s [`crate::WIDENING_SHARE`]: the curriculum keeps each Gaussian where
//! the paper puts it, and the share of explained demonstrations gives it tails where its expert
//! reproduced data outside every curriculum.

use crate::batch::Whitening;
use crate::component::{Component, Prepared};
use crate::error::TrainError;
use crate::fastexp::log_sum_exp;

/// Below this many demonstrations' worth of responsibility a component keeps its curriculum's
/// context Gaussian: fewer cannot place a Gaussian (and the component then explains almost
/// nothing better than the others).
const MIN_EXPLAINED: f64 = 1.0;

/// Refits the context Gaussians of `components` (whose log-density maps are `maps`) to the
/// experts' responsibilities, mixed with `curricula` = (the curriculum weights nu_o, the
/// responsibilities' share: 1 for responsibilities alone). Components that explain fewer than
/// [`MIN_EXPLAINED`] demonstrations keep theirs, with a warning.
pub(super) fn refit_to_experts(
    prepared: &Prepared<'_>,
    components: &mut [Component],
    maps: &[Whitening],
    curricula: (&[&[f64]], f64),
    reg_covar: f64,
    warnings: &mut Vec<String>,
) -> Result<(), TrainError> {
    let (nu, share) = curricula;
    let mut terms = Vec::new();
    prepared.log_densities_of(maps, &mut terms);
    let (k, n) = (components.len(), prepared.data.len());
    let mut resp = vec![vec![0.0; n]; k];
    let mut column = vec![0.0; k];
    for i in 0..n {
        for (o, (expert, _)) in terms.iter().enumerate() {
            column[o] = expert[i];
        }
        let total = log_sum_exp(&column);
        for o in 0..k {
            resp[o][i] = (column[o] - total).exp();
        }
    }
    let mut refit = Vec::with_capacity(k);
    for (o, row) in resp.iter_mut().enumerate() {
        let mass: f64 = row.iter().sum();
        if mass.is_finite() && mass >= MIN_EXPLAINED {
            row.iter_mut().for_each(|r| *r /= mass);
            if share < 1.0 {
                let total: f64 = nu[o].iter().sum();
                for (r, v) in row.iter_mut().zip(nu[o]) {
                    *r = share * *r + (1.0 - share) * v / total;
                }
            }
            refit.push(o);
        } else {
            warnings.push(format!(
                "gating responsibilities: component {o}'s expert explains {mass:.2} \
                 demonstrations better than the others, too few to fit its context Gaussian to; \
                 it keeps its curriculum's"
            ));
        }
    }
    let weights: Vec<&[f64]> = refit.iter().map(|&o| resp[o].as_slice()).collect();
    let fitted = prepared.fit(&weights, reg_covar)?;
    for (&o, fit) in refit.iter().zip(fitted) {
        components[o].context_mean = fit.context_mean;
        components[o].context_cholesky = fit.context_cholesky;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use faer::Mat;

    use super::*;
    use crate::data::SampleSet;

    /// n samples of w = 2c exactly, c evenly over [0, 1).
    fn line(n: usize) -> SampleSet {
        let c = Mat::from_fn(n, 1, |i, _| i as f64 / n as f64);
        let w = Mat::from_fn(n, 1, |i, _| 2.0 * c[(i, 0)]);
        SampleSet { contexts: c, samples: w }
    }

    /// A component whose expert is w = 2c + bias, its context Gaussian at `mean`, sd 0.1.
    fn component(bias: f64, mean: f64) -> Component {
        Component {
            context_mean: vec![mean],
            context_cholesky: Mat::from_fn(1, 1, |_, _| 0.1),
            expert: Mat::from_fn(2, 1, |i, _| if i == 0 { 2.0 } else { bias }),
            expert_cholesky: Mat::from_fn(1, 1, |_, _| 0.5),
        }
    }

    #[test]
    fn a_component_that_explains_nothing_keeps_its_curriculum_gaussian_and_says_so() {
        // Expert 0 is the data's map, expert 1 is off by 100 everywhere.
        let n = 50;
        let data = line(n);
        let prepared = Prepared::new(&data);
        let mut comps = vec![component(0.0, 0.9), component(100.0, 0.2)];
        let maps = prepared.maps(&comps);
        let mut warnings = Vec::new();
        refit_to_experts(&prepared, &mut comps, &maps, (&[], 1.0), 1e-6, &mut warnings).unwrap();
        // Component 0 explains every sample: its Gaussian is the contexts' mean and spread.
        let mean = (0..n).map(|i| i as f64 / n as f64).sum::<f64>() / n as f64;
        assert!((comps[0].context_mean[0] - mean).abs() < 1e-12, "{:?}", comps[0].context_mean);
        let var = (0..n).map(|i| (i as f64 / n as f64 - mean).powi(2)).sum::<f64>() / n as f64;
        let sd = comps[0].context_cholesky[(0, 0)];
        assert!((sd * sd - var - 1e-6).abs() < 1e-12, "{sd}");
        // Component 1 keeps what it had, and the warning names it.
        assert_eq!(comps[1].context_mean, vec![0.2]);
        assert_eq!(comps[1].context_cholesky[(0, 0)], 0.1);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(warnings[0].contains("component 1's expert explains 0.00"), "{warnings:?}");
    }

    #[test]
    fn widened_weights_mix_the_curriculum_with_the_explained_share() {
        // Expert 0 explains every sample; its curriculum holds the first fifth only.
        let n = 50;
        let data = line(n);
        let prepared = Prepared::new(&data);
        let mut comps = vec![component(0.0, 0.5), component(100.0, 0.5)];
        let maps = prepared.maps(&comps);
        let curriculum: Vec<f64> = (0..n).map(|i| if i < 10 { 0.1 } else { 0.0 }).collect();
        let nu = [curriculum.as_slice(), curriculum.as_slice()];
        let share = crate::WIDENING_SHARE;
        let mut warnings = Vec::new();
        refit_to_experts(&prepared, &mut comps, &maps, (&nu, share), 1e-6, &mut warnings).unwrap();
        // The weights are linear in the two, so the mean is their means' mix.
        let all = (0..n).map(|i| i as f64 / n as f64).sum::<f64>() / n as f64;
        let fifth = (0..10).map(|i| i as f64 / n as f64).sum::<f64>() / 10.0;
        let expected = share * all + (1.0 - share) * fifth;
        assert!((comps[0].context_mean[0] - expected).abs() < 1e-12, "{:?}", comps[0].context_mean);
        // Between the curriculum's mean and the data's, nearer the curriculum's.
        assert!(fifth < comps[0].context_mean[0] && comps[0].context_mean[0] < (fifth + all) / 2.0);
        assert_eq!(comps[1].context_mean, vec![0.5]);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
    }
}
