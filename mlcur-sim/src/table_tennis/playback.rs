//! Trajectories of ProMP weights as the controller's reference: from the trainer's f64 settings
//! (the projected demonstrations), or from a model file decoded by `mlcur-core` in f32, step by
//! step as firmware evaluates it.

use crate::demonstration::demonstration;
use mlcur_core::basis;
use mlcur_core::promp::{phase_of_step, steps_at_rate};
use mlcur_core::table_tennis::{JOINTS, Model};
use mlcur_train::promp_fit::{BasisSpec, Projection, ProjectionParams, project};
use mlcur_train::{Demonstration, ProMpSettings};

use super::demonstrator::TableTennisDemo;
use super::episode::{Reference, Sample};

/// The demonstrations in `mlcur-train`'s form (positions sampled every `period` s).
pub fn to_demonstrations(demos: &[TableTennisDemo]) -> Vec<Demonstration> {
    demos.iter().map(|d| demonstration(&d.trajectory, &d.context)).collect()
}

/// ProMP projection of the demonstrations with `basis` functions per joint.
pub fn projection(
    demos: &[TableTennisDemo],
    period: f64,
    basis: usize,
) -> anyhow::Result<Projection> {
    let params = ProjectionParams {
        basis: BasisSpec { count: basis, ..BasisSpec::default() },
        sample_period: Some(period),
        ..ProjectionParams::default()
    };
    Ok(project(&to_demonstrations(demos), &params)?)
}

/// The reference of ProMP weights `w` (joint-major) under f64 `settings`: positions and
/// velocities at every control step of the movement's duration. Non-finite weights give an
/// empty reference (which the episode rejects).
pub fn reference_f64(settings: &ProMpSettings, w: &[f64], period: f64) -> Vec<Sample> {
    let duration = settings.duration.unwrap_or(1.0);
    let steps = steps_at_rate(duration, 1.0 / period);
    let b = settings.centres.len();
    let (mut phi, mut dphi) = (vec![0.0; b], vec![0.0; b]);
    let mut out = Vec::with_capacity(steps);
    for t in 0..steps {
        let z: f64 = phase_of_step(t, steps);
        if basis::evaluate(&settings.centres, settings.width, z, &mut phi, Some(&mut dphi)).is_err()
        {
            return Vec::new();
        }
        let q = std::array::from_fn(|j| (0..b).map(|i| phi[i] * w[j * b + i]).sum());
        let qd =
            std::array::from_fn(|j| (0..b).map(|i| dphi[i] * w[j * b + i]).sum::<f64>() / duration);
        out.push((q, qd));
    }
    if out.iter().flat_map(|(q, qd)| q.iter().chain(qd)).all(|v| v.is_finite()) {
        out
    } else {
        Vec::new()
    }
}

/// The reference of f32 weights `w` as firmware plays them: `mlcur-core`'s ProMP, step by
/// step, over the model's duration at the control rate.
pub fn reference_core<const K: usize>(
    model: &Model<f32, K>,
    w: &[f32; mlcur_core::table_tennis::WEIGHTS],
    period: f64,
) -> Vec<Sample> {
    let duration = f64::from(model.promp().duration().unwrap_or(1.0));
    let steps = steps_at_rate(duration, 1.0 / period);
    match model.promp().steps(w, None, steps) {
        Ok(it) => it.map(|s| (s.position.map(f64::from), s.velocity.map(f64::from))).collect(),
        Err(_) => Vec::new(),
    }
}

/// The reference's positions only, as a demonstration stores them.
pub fn positions(reference: &Reference) -> Vec<[f64; JOINTS]> {
    reference.iter().map(|(q, _)| *q).collect()
}
