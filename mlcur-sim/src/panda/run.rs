//! The Panda task end to end: demonstrations in MuJoCo, ProMP projection and ML-Cur / EM fits
//! through `mlcur-train`, model files decoded by `mlcur-core` in f32 (the firmware's type and code
//! path) and played back step by step in MuJoCo, with 1-NN, 10-NN and the demonstrations as
//! reference rows.

use mlcur_core::panda::SAFETY;
use mlcur_core::{Rule, ScalarType};
use mlcur_train::MixtureModel;
use mlcur_train::knn::Knn;
use mlcur_train::nn::AnyModel;
use mlcur_train::predict::{Choice, play_predictions};

use super::demonstrator::{PandaDemo, PandaDemonstrator};
use super::fits::{
    K, K_CHECKED, N_EFF_CHECKED, PandaConfig, PandaModel, firmware_model, fit_em, fit_ml_cur,
    projection,
};
use super::geometry;
use super::playback::{core_trajectory, execute, weights32};
use super::scene::{JOINTS, Scene, SceneError};
use super::selection::Selection;
use crate::baselines;
use crate::evaluate::{Metrics, Outcome, Row};

/// Everything one run produced.
#[derive(Debug)]
pub struct PandaRun {
    /// Training demonstrations.
    pub train: Vec<PandaDemo>,
    /// Test demonstrations (their contexts are the test contexts).
    pub test: Vec<PandaDemo>,
    /// One row per method.
    pub rows: Vec<Row>,
    /// ML-Cur's model file (f32, firmware type).
    pub ml_cur: Vec<u8>,
    /// The model file behind the firmware check ([`K_CHECKED`] components, f32).
    pub ml_cur_checked: Vec<u8>,
    /// EM's model file (f32, firmware type).
    pub em: Vec<u8>,
    /// RMSE of the ProMP reconstruction of the training demonstrations (rad).
    pub projection_rmse: f64,
}

fn row(method: &str, outcomes: &[Outcome], fit_seconds: Option<f64>) -> Row {
    Row { method: method.into(), mode: Metrics::from_outcomes(outcomes), sample: None, fit_seconds }
}

/// Generates the data, fits every method, plays every prediction back in MuJoCo.
pub fn run(scene: &Scene, cfg: &PandaConfig) -> anyhow::Result<PandaRun> {
    let demonstrator = PandaDemonstrator { rate: cfg.rate, ..PandaDemonstrator::default() };
    let train = demonstrator.generate(scene, cfg.n_train, cfg.seed);
    let test = demonstrator.generate(scene, cfg.n_test, cfg.seed.wrapping_add(0x5EED_0000));
    let p = projection(&train, cfg.rate)?;
    let cur = fit_ml_cur(&p, cfg)?;
    let em_fit = fit_em(&p, cfg)?;
    let ml_cur = cur.model.to_bytes(ScalarType::F32)?;
    let em_bytes = em_fit.model.to_bytes(ScalarType::F32)?;
    let cur_core = firmware_model::<K>(&ml_cur)?;
    let em_core = firmware_model::<K>(&em_bytes)?;
    // Every method's trajectory at every test context, executed in the scene; `None` where the
    // controller declines to move.
    let outcomes = |trajectory: &dyn Fn(&PandaDemo) -> Option<Vec<[f64; JOINTS]>>| -> Vec<Outcome> {
        test.iter()
            .map(|d| match trajectory(d) {
                Some(t) => execute(scene, &d.context, &t, cfg.rate, cfg.execution).outcome(),
                None => Outcome::REFUSED,
            })
            .collect()
    };
    let mut rows = vec![row("demonstrations", &outcomes(&|d| Some(d.trajectory.clone())), None)];
    for k in [1, 10] {
        let knn = Knn::fit(&p.samples, k)?;
        let o = outcomes(&|d| {
            Some(core_trajectory(&cur_core, &weights32(&knn.predict(&d.context)), cfg.rate))
        });
        rows.push(row(&format!("{k}-NN"), &o, None));
    }
    // The firmware's code path: the core decodes the f32 file, picks the component by the rule,
    // and evaluates the ProMP step by step.
    let chosen = |model: &PandaModel<f32, K>, selection: Selection<'_>| {
        outcomes(&|d| selection.trajectory(model, &d.context, cfg.rate).map(|(_, t)| t))
    };
    for (name, model, rule, fit) in [
        (format!("EM K={K}"), &em_core, Rule::MostLikely, Some(em_fit.fit_seconds)),
        (format!("ML-Cur K={K}"), &cur_core, Rule::MostLikely, Some(cur.fit_seconds)),
        (format!("EM K={K} peak"), &em_core, Rule::HighestPeak, None),
        (format!("ML-Cur K={K} peak"), &cur_core, Rule::HighestPeak, None),
    ] {
        rows.push(row(&name, &chosen(model, Selection::Rule(rule)), fit));
    }
    // The peak rule behind the firmware's limits guard; where no component is within the limits
    // the robot does not move.
    let limits = mlcur_core::panda::limits::<f32>()?;
    let rule = Rule::HighestPeak;
    let o = chosen(&cur_core, Selection::LimitsGuard { rule, limits: &limits });
    rows.push(row(&format!("ML-Cur K={K} peak, limits guard"), &o, None));
    // The firmware's own check of every state (limits, the chain clear of the obstacles, the
    // goal): with the paper's model, and with the model made for it.
    let geometry = geometry::PandaGeometry::from_scene(scene)?;
    let chain = geometry.chain()?;
    let check = Selection::FirmwareCheck { rule, limits: &limits, chain: &chain, safety: SAFETY };
    rows.push(row(&format!("ML-Cur K={K} peak, firmware check"), &chosen(&cur_core, check), None));
    let wide = PandaConfig { components: K_CHECKED, n_eff: N_EFF_CHECKED, ..cfg.clone() };
    let checked_fit = fit_ml_cur(&p, &wide)?;
    let ml_cur_checked = checked_fit.model.to_bytes(ScalarType::F32)?;
    let checked_core = firmware_model::<K_CHECKED>(&ml_cur_checked)?;
    let o = outcomes(&|d| check.trajectory(&*checked_core, &d.context, cfg.rate).map(|(_, t)| t));
    rows.push(row(
        &format!("ML-Cur K={K_CHECKED} peak, firmware check"),
        &o,
        Some(checked_fit.fit_seconds),
    ));
    if cfg.baselines {
        // EIM's mixture runs in the core like EM's; the networks' weights play through the
        // same ProMP as the k-NN rows.
        let e = baselines::fit_eim(&p.samples, K, cfg.seed)?;
        let eim_model =
            MixtureModel { promp: Some(p.settings.clone()), ..e.model }.without_covariance();
        let eim_core = firmware_model::<K>(&eim_model.to_bytes(ScalarType::F32)?)?;
        let o = chosen(&eim_core, Selection::Rule(Rule::MostLikely));
        rows.push(row(&format!("EIM K={K}"), &o, Some(e.fit_seconds)));
        for (name, fit) in [
            (format!("MDN K={K}"), baselines::fit_mdn(&p.samples, K, cfg.seed)?),
            ("NFlow".to_string(), baselines::fit_flow(&p.samples, cfg.seed)?),
        ] {
            let model = AnyModel::Host(fit.model);
            let o = outcomes(&|d| {
                let w = baselines::predict_one(&model, &d.context, Choice::Mode);
                Some(core_trajectory(&cur_core, &weights32(&w), cfg.rate))
            });
            rows.push(row(&name, &o, Some(fit.fit_seconds)));
        }
    }
    Ok(PandaRun {
        train,
        test,
        rows,
        ml_cur,
        ml_cur_checked,
        em: em_bytes,
        projection_rmse: p.rmse_overall(),
    })
}

/// Loads the scene, with the setup hint if MuJoCo or the model is missing.
pub fn scene() -> Result<Scene, SceneError> {
    Scene::load()
}

/// A user's model file in the task: the trainer's model (any component count and basis) picks
/// and plays the trajectory of every test context of `cfg`'s seed through the core's ProMP, at
/// the task's rate over the model's duration, and the scene executes it. Rows: the
/// demonstrations, then the model's modes, and its highest peaks when the file allows them.
pub fn evaluate_file(
    scene: &Scene,
    cfg: &PandaConfig,
    name: &str,
    model: &AnyModel,
) -> anyhow::Result<Vec<Row>> {
    let (c, _, promp) = model.shape();
    let joints = promp.map(|p| p.joints);
    if c != 4 || joints != Some(JOINTS) {
        anyhow::bail!(
            "the Panda task needs a ProMP model from 4 context values (three obstacles' y and the \
             goal's y, m) to {JOINTS} joints; this one has {c} context values and {}",
            joints.map_or("no ProMP".to_string(), |j| format!("{j} joints"))
        );
    }
    let duration = promp.and_then(|p| p.duration).ok_or_else(|| {
        anyhow::anyhow!(
            "the model stores no movement duration, so its trajectories have no timing: fit it \
             from demonstrations with timestamps or --sample-period"
        )
    })?;
    let steps = mlcur_core::promp::steps_at_rate(duration, cfg.rate);
    let demonstrator = PandaDemonstrator { rate: cfg.rate, ..PandaDemonstrator::default() };
    let test = demonstrator.generate(scene, cfg.n_test, cfg.seed.wrapping_add(0x5EED_0000));
    let play = |d: &PandaDemo, t: &[[f64; JOINTS]]| {
        execute(scene, &d.context, t, cfg.rate, cfg.execution).outcome()
    };
    let demos: Vec<Outcome> = test.iter().map(|d| play(d, &d.trajectory)).collect();
    let mut rows = vec![row("demonstrations", &demos, None)];
    let mut rules = vec![(name.to_string(), Choice::Mode)];
    let peak = match model {
        AnyModel::Mixture(m) => m.supports(Choice::Peak).is_ok(),
        AnyModel::Host(h) => h.kind() == "mdn",
    };
    if peak {
        rules.push((format!("{name} peak"), Choice::Peak));
    }
    let contexts = faer::Mat::from_fn(test.len(), c, |i, j| test[i].context[j]);
    for (label, choice) in rules {
        let predictions = model.predict_all(&contexts, choice)?;
        let t = play_predictions(promp, predictions, steps, None)?;
        let per = steps * JOINTS;
        let outcomes: Vec<Outcome> = test
            .iter()
            .enumerate()
            .map(|(i, d)| {
                let positions: Vec<[f64; JOINTS]> = t.positions[i * per..(i + 1) * per]
                    .chunks_exact(JOINTS)
                    .map(|q| std::array::from_fn(|j| q[j]))
                    .collect();
                play(d, &positions)
            })
            .collect();
        rows.push(row(&label, &outcomes, None));
    }
    Ok(rows)
}
