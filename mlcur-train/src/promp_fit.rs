//! ProMP projection (paper eq. 1): every demonstration, over its own phase z = t / T_i in [0, 1]
//! (so lengths may differ), becomes a weight vector w_i = (Phi^T Phi + lambda I)^-1 Phi^T tau_i.
//! Phi is built with `mlcur_core::basis`, the same definition the firmware plays back with.

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use mlcur_core::basis;

use crate::data::{Demonstration, SampleSet};
use crate::error::TrainError;
use crate::linalg::solve_spd_in_place;
use crate::model::ProMpSettings;

/// Basis layout: `count` centres evenly spread over [-margin, 1 + margin], width h =
/// spacing^2 / `bandwidth_factor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasisSpec {
    /// Basis functions per joint B.
    pub count: usize,
    /// How far the outer centres sit outside [0, 1].
    pub margin: f64,
    /// Overlap of neighbouring functions (2 to 3 is smooth).
    pub bandwidth_factor: f64,
}

impl Default for BasisSpec {
    fn default() -> Self {
        BasisSpec { count: 20, margin: 0.05, bandwidth_factor: 2.0 }
    }
}

/// The most basis functions per joint (far above any smooth movement's need; the Gram matrix
/// grows with its square).
pub const MAX_BASIS: usize = 1000;

/// The widest margin of the outer centres outside [0, 1], in phase units.
pub const MAX_MARGIN: f64 = 10.0;

impl BasisSpec {
    /// The centres and width this layout gives.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] when the basis size or width are out of range.
    pub fn resolve(&self) -> Result<(Vec<f64>, f64), TrainError> {
        if self.count == 0 {
            return Err(TrainError::param("basis", "needs at least one basis function"));
        }
        if self.count > MAX_BASIS {
            return Err(TrainError::param(
                "basis",
                format!("{} basis functions per joint: at most {MAX_BASIS}", self.count),
            ));
        }
        if !(self.margin.is_finite() && self.margin > -0.5 && self.margin <= MAX_MARGIN) {
            return Err(TrainError::param(
                "basis-margin",
                format!("{} must be finite, > -0.5 and at most {MAX_MARGIN}", self.margin),
            ));
        }
        if !(self.bandwidth_factor.is_finite() && self.bandwidth_factor > 0.0) {
            return Err(TrainError::param("bandwidth-factor", "must be finite and > 0"));
        }
        let mut centres = vec![0.0; self.count];
        basis::uniform_centres(self.margin, &mut centres);
        let width = basis::width_from_spacing(self.count, self.margin, self.bandwidth_factor);
        Ok((centres, width))
    }
}

/// Settings of the projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionParams {
    /// The basis.
    pub basis: BasisSpec,
    /// Ridge lambda (keeps short demonstrations, T < B, well-posed).
    pub ridge: f64,
    /// Sample period in seconds of demonstrations without timestamps (for the duration).
    pub sample_period: Option<f64>,
}

impl Default for ProjectionParams {
    fn default() -> Self {
        ProjectionParams { basis: BasisSpec::default(), ridge: 1e-6, sample_period: None }
    }
}

/// Projected demonstrations: the sample set to train on, the ProMP settings to store with the
/// model, and how well the weights reproduce each demonstration.
#[derive(Debug, Clone)]
pub struct Projection {
    /// Contexts and weights (joint-major: joint j uses weights j B .. (j + 1) B).
    pub samples: SampleSet,
    /// Basis, joints and mean duration.
    pub settings: ProMpSettings,
    /// Root-mean-square reconstruction error of each demonstration (joint units).
    pub rmse: Vec<f64>,
    /// Largest absolute reconstruction error over all demonstrations and joints.
    pub max_error: f64,
}

impl Projection {
    /// RMSE over all demonstrations.
    pub fn rmse_overall(&self) -> f64 {
        (self.rmse.iter().map(|r| r * r).sum::<f64>() / self.rmse.len().max(1) as f64).sqrt()
    }
}

/// The phases of a demonstration's rows (from its timestamps, else equally spaced), and its
/// duration if known (from the timestamps, else from `sample_period`).
pub fn phases(demo: &Demonstration, sample_period: Option<f64>) -> (Vec<f64>, Option<f64>) {
    let t = demo.trajectory.nrows();
    match &demo.timestamps {
        Some(ts) if t > 1 => {
            let (t0, t1) = (ts[0], ts[t - 1]);
            (ts.iter().map(|x| (x - t0) / (t1 - t0)).collect(), Some(t1 - t0))
        }
        _ => (
            (0..t).map(|k| mlcur_core::promp::phase_of_step::<f64>(k, t)).collect(),
            sample_period.filter(|_| t > 1).map(|dt| dt * (t - 1) as f64),
        ),
    }
}

/// Projects every demonstration onto the ProMP basis.
///
/// # Errors
///
/// [`TrainError::InvalidParameter`] for a basis size or width out of range;
/// [`TrainError::Infeasible`] when the demonstrations cannot be projected (no timing, too few
/// samples for the basis).
pub fn project(
    demos: &[Demonstration],
    params: &ProjectionParams,
) -> Result<Projection, TrainError> {
    let (centres, width) = params.basis.resolve()?;
    project_onto(demos, centres, width, params)
}

/// [`project`] onto a given basis (`centres` and `width`, e.g. a model's, to score test
/// demonstrations in its weight space); `params.basis` is not used.
///
/// # Errors
///
/// [`TrainError::Shape`] when the demonstrations' joints differ from the model's;
/// [`TrainError::Infeasible`] for a model without a ProMP or demonstrations without timing.
pub fn project_onto(
    demos: &[Demonstration],
    centres: Vec<f64>,
    width: f64,
    params: &ProjectionParams,
) -> Result<Projection, TrainError> {
    if !(params.ridge.is_finite() && params.ridge >= 0.0) {
        return Err(TrainError::param("ridge", "must be finite and >= 0"));
    }
    if let Some(dt) = params.sample_period
        && !(dt.is_finite() && dt > 0.0)
    {
        return Err(TrainError::param(
            "sample-period",
            format!("{dt} must be finite and > 0 seconds"),
        ));
    }
    let first = demos.first().ok_or_else(|| TrainError::Infeasible("no demonstrations".into()))?;
    let (b, d, c) = (centres.len(), first.trajectory.ncols(), first.context.len());
    // The weights (N x D B), one demonstration's basis matrix (T x B), its Gram matrix and
    // right-hand side, and the sample set's copy of the weights.
    let longest = demos.iter().map(|x| x.trajectory.nrows()).max().unwrap_or(0) as u64;
    let (n64, b64, d64) = (demos.len() as u64, b as u64, d as u64);
    let values = (|| {
        n64.checked_mul(d64.checked_mul(b64)?.checked_mul(2)?)?
            .checked_add(longest.checked_mul(b64 + d64)?)?
            .checked_add(b64.checked_mul(b64 + d64)?)
    })();
    crate::memory::check(
        || {
            format!(
                "the ProMP projection ({} demonstrations, {d} joints, {b} basis functions)",
                n64
            )
        },
        values.and_then(crate::memory::f64s),
    )?;
    let mut weights = Mat::<f64>::zeros(demos.len(), d * b);
    let mut contexts = Mat::<f64>::zeros(demos.len(), c);
    let mut rmse = Vec::with_capacity(demos.len());
    let mut max_error = 0.0f64;
    let mut durations = Vec::new();
    for (i, demo) in demos.iter().enumerate() {
        let (z, duration) = phases(demo, params.sample_period);
        durations.extend(duration);
        let t = z.len();
        let mut phi = Mat::<f64>::zeros(t, b);
        let mut row = vec![0.0; b];
        for (k, &zk) in z.iter().enumerate() {
            basis::evaluate(&centres, width, zk, &mut row, None)
                .map_err(|e| TrainError::Infeasible(e.to_string()))?;
            for (j, v) in row.iter().enumerate() {
                phi[(k, j)] = *v;
            }
        }
        let mut gram = Mat::<f64>::zeros(b, b);
        matmul(gram.as_mut(), Accum::Replace, phi.transpose(), phi.as_ref(), 1.0, Par::Seq);
        for j in 0..b {
            gram[(j, j)] += params.ridge;
        }
        let mut w = Mat::<f64>::zeros(b, d);
        matmul(
            w.as_mut(),
            Accum::Replace,
            phi.transpose(),
            demo.trajectory.as_ref(),
            1.0,
            Par::Seq,
        );
        solve_spd_in_place(gram.as_ref(), w.as_mut())?;
        let mut recon = Mat::<f64>::zeros(t, d);
        matmul(recon.as_mut(), Accum::Replace, phi.as_ref(), w.as_ref(), 1.0, Par::Seq);
        let mut sq = 0.0;
        for k in 0..t {
            for j in 0..d {
                let e = recon[(k, j)] - demo.trajectory[(k, j)];
                sq += e * e;
                max_error = max_error.max(e.abs());
            }
        }
        rmse.push((sq / (t * d) as f64).sqrt());
        for j in 0..d {
            for k in 0..b {
                weights[(i, j * b + k)] = w[(k, j)];
            }
        }
        for (j, v) in demo.context.iter().enumerate() {
            contexts[(i, j)] = *v;
        }
    }
    let duration =
        (!durations.is_empty()).then(|| durations.iter().sum::<f64>() / durations.len() as f64);
    let samples = SampleSet::new(contexts, weights, std::path::Path::new("demonstrations"))?;
    Ok(Projection {
        samples,
        settings: ProMpSettings { joints: d, centres, width, duration },
        rmse,
        max_error,
    })
}
