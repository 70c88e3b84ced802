//! Keeping a joint reference inside the ProMP basis, so that what the demonstrator executes is
//! exactly what a model fitted to its demonstrations can reproduce.

use faer::Mat;
use mlcur_core::promp::phase_of_step;
use mlcur_core::table_tennis::JOINTS;
use mlcur_train::promp_fit::{BasisSpec, ProjectionParams};

use super::demonstrator::STEPS;
use super::episode::Sample;

/// Keeps a reference within what a ProMP of the task's basis can represent: its positions are
/// replaced by their ridge projection on the basis and its velocities by the projection's
/// derivative, so a model fitted to the demonstrations can reproduce them exactly.
pub struct Smoother {
    phi: Mat<f64>,
    dphi: Mat<f64>,
    solve: Mat<f64>,
    duration: f64,
    /// The control period (s).
    pub(crate) period: f64,
}

impl std::fmt::Debug for Smoother {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Smoother").field("basis", &self.phi.ncols()).finish()
    }
}

impl Smoother {
    /// The projection on `basis` functions per joint over [`STEPS`] control steps of `period`
    /// (the projection `mlcur-train` applies to the demonstrations).
    pub fn new(basis: usize, period: f64) -> anyhow::Result<Smoother> {
        let params = ProjectionParams {
            basis: BasisSpec { count: basis, ..BasisSpec::default() },
            ..ProjectionParams::default()
        };
        let (centres, width) = params.basis.resolve()?;
        let (mut v, mut d) = (vec![0.0; basis], vec![0.0; basis]);
        let mut phi = Mat::zeros(STEPS, basis);
        let mut dphi = Mat::zeros(STEPS, basis);
        for t in 0..STEPS {
            let z: f64 = phase_of_step(t, STEPS);
            mlcur_core::basis::evaluate(&centres, width, z, &mut v, Some(&mut d))?;
            for i in 0..basis {
                phi[(t, i)] = v[i];
                dphi[(t, i)] = d[i];
            }
        }
        let mut gram = phi.transpose() * &phi;
        for i in 0..basis {
            gram[(i, i)] += params.ridge;
        }
        let llt = gram.llt(faer::Side::Lower).map_err(|e| anyhow::anyhow!("{e:?}"))?;
        let mut solve = phi.transpose().to_owned();
        let l = llt.L();
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l,
            solve.as_mut(),
            faer::Par::Seq,
        );
        faer::linalg::triangular_solve::solve_upper_triangular_in_place(
            l.transpose(),
            solve.as_mut(),
            faer::Par::Seq,
        );
        Ok(Smoother { phi, dphi, solve, duration: (STEPS - 1) as f64 * period, period })
    }

    pub(crate) fn smooth(&self, r: &mut [Sample]) {
        if r.len() != STEPS {
            return;
        }
        for j in 0..JOINTS {
            let q = Mat::from_fn(STEPS, 1, |t, _| r[t].0[j]);
            let w = &self.solve * &q;
            let (pos, vel) = (&self.phi * &w, &self.dphi * &w);
            for t in 0..STEPS {
                r[t].0[j] = pos[(t, 0)];
                r[t].1[j] = vel[(t, 0)] / self.duration;
            }
        }
    }
}
