//! How a mixture's start decides the optimum it finds, on the planar reacher: every start
//! policy (kind of start and number of restarts) for ML-Cur and EM with K = 2, over shares of
//! the three ways, data sizes and seeds. The measurement behind the learners' default start.

use std::time::Instant;

use mlcur_core::ScalarType;
use mlcur_train::{
    Alpha, CommonParams, EffectiveSamples, EmParams, GatingFit, Init, MlCurParams, SampleSet, em,
    mlcur,
};
use serde::Serialize;

use super::demonstrator::Demonstrator;
use super::experiment::{CorePredictor, contexts, sample_set, score};
use crate::core_model::load_planar;
use crate::evaluate::evaluate;

/// A way to start: the kind of start and how many restarts, the best objective kept. `None`
/// for either is the learners' default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StartPolicy {
    /// Kind of start.
    pub init: Option<InitName>,
    /// Restarts.
    pub n_init: Option<usize>,
    /// Keep the restart with the fewest test collisions (ties: the shorter mean distance)
    /// instead of the best objective. No learner can do this, since it looks at the test
    /// targets: it bounds what any rule for choosing among the same restarts could reach.
    pub oracle: bool,
}

/// [`Init`] by name, for the tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum InitName {
    /// [`Init::KMeansPlusPlus`].
    KMeansPlusPlus,
    /// [`Init::Random`].
    Random,
    /// [`Init::KMeansBest`].
    KMeansBest,
    /// [`Init::Mixed`].
    Mixed,
    /// [`Init::Local`].
    Local,
    /// [`Init::KMeansSamples`].
    KMeansSamples,
    /// [`Init::KMeansResiduals`].
    KMeansResiduals,
}

impl InitName {
    fn of(init: Init) -> InitName {
        match init {
            Init::KMeansPlusPlus => InitName::KMeansPlusPlus,
            Init::KMeansBest => InitName::KMeansBest,
            Init::Random => InitName::Random,
            Init::Mixed => InitName::Mixed,
            Init::Local => InitName::Local,
            Init::KMeansSamples => InitName::KMeansSamples,
            Init::KMeansResiduals => InitName::KMeansResiduals,
        }
    }

    fn init(self) -> Init {
        match self {
            InitName::KMeansPlusPlus => Init::KMeansPlusPlus,
            InitName::KMeansBest => Init::KMeansBest,
            InitName::Random => Init::Random,
            InitName::Mixed => Init::Mixed,
            InitName::Local => Init::Local,
            InitName::KMeansSamples => Init::KMeansSamples,
            InitName::KMeansResiduals => Init::KMeansResiduals,
        }
    }
}

impl StartPolicy {
    /// The learners' default.
    pub const DEFAULT: StartPolicy = StartPolicy { init: None, n_init: None, oracle: false };

    /// A policy other than the default.
    pub const fn of(init: InitName, n_init: usize) -> StartPolicy {
        StartPolicy { init: Some(init), n_init: Some(n_init), oracle: false }
    }

    /// `n_init` restarts of `init` (seeded as a fit's restarts are), the one with the fewest
    /// test collisions kept (see [`StartPolicy::oracle`]).
    pub const fn oracle(init: InitName, n_init: usize) -> StartPolicy {
        StartPolicy { init: Some(init), n_init: Some(n_init), oracle: true }
    }

    /// A label such as "k-means++ x1", "random x10 (oracle)" or "default".
    pub fn label(&self) -> String {
        let label = self.start_label();
        if self.oracle { format!("{label} (oracle)") } else { label }
    }

    fn start_label(&self) -> String {
        match (self.init, self.n_init) {
            (None, None) => "default".into(),
            (init, n) => format!(
                "{} x{}",
                init.map_or("default", |i| i.init().label()),
                n.map_or("default".into(), |n| n.to_string())
            ),
        }
    }

    /// Sets the policy's start on a learner's shared settings (both learners use one policy).
    fn apply(&self, mut common: CommonParams, seed: u64) -> CommonParams {
        common.seed = seed;
        common.init = self.init.map_or(common.init, InitName::init);
        common.n_init = self.n_init.unwrap_or(common.n_init);
        common
    }

    /// ML-Cur's settings: this start, with n_eff when one is given (the default otherwise) and
    /// the gating fit.
    fn ml_cur(&self, seed: u64, setting: Setting) -> MlCurParams {
        let p = MlCurParams::new(2);
        let alpha = setting.n_eff.map_or(p.alpha, Alpha::Auto);
        MlCurParams { common: self.apply(p.common.clone(), seed), alpha, ..p }
            .gating(setting.gating)
    }

    fn em(&self, seed: u64) -> EmParams {
        let p = EmParams::new(2);
        EmParams { common: self.apply(p.common.clone(), seed), ..p }
    }
}

/// What besides the start an ML-Cur row varies (EM has neither).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Setting {
    /// n_eff; `None` is the learner's default.
    n_eff: Option<EffectiveSamples>,
    gating: GatingFit,
}

/// One cell of the study: a share of the ways, a data size, a method and a policy over seeds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StartsRow {
    /// Shares of the three ways (over, between, below).
    pub shares: [f64; 3],
    /// Training demonstrations.
    pub n_train: usize,
    /// "ML-Cur" or "EM".
    pub method: String,
    /// The start policy's label.
    pub policy: String,
    /// The start policy.
    pub start: StartPolicy,
    /// ML-Cur's n_eff as given ("10%", "0.2", "30"); "default" for the learner's default, and
    /// for EM, which has none.
    pub n_eff: String,
    /// What ML-Cur's context Gaussians were fitted to ("curricula", "responsibilities",
    /// "widened"); "-" for EM.
    pub gating: String,
    /// Collision rate of the mode predictions, per seed.
    pub collision_rate: Vec<f64>,
    /// Mean end-effector distance of the mode predictions (links), per seed.
    pub mean_distance: Vec<f64>,
    /// Fit time per seed (s).
    pub fit_seconds: Vec<f64>,
    /// Final objective of the kept restart, per seed.
    pub objective: Vec<f64>,
    /// Share of the test targets at which every component's mean collides, per seed: the
    /// collision rate of a gating that always picked the best of the fitted experts, so the
    /// least any gating could reach with them.
    pub all_experts_collide: Vec<f64>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn worst(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

impl StartsRow {
    /// Mean collision rate over the seeds.
    pub fn collisions_mean(&self) -> f64 {
        mean(&self.collision_rate)
    }
    /// Worst seed's collision rate.
    pub fn collisions_worst(&self) -> f64 {
        worst(&self.collision_rate)
    }
    /// Mean distance over the seeds.
    pub fn distance_mean(&self) -> f64 {
        mean(&self.mean_distance)
    }
    /// Worst seed's share of targets at which every expert collides.
    pub fn all_experts_collide_worst(&self) -> f64 {
        worst(&self.all_experts_collide)
    }
    /// Median fit time over the seeds (s).
    pub fn fit_median(&self) -> f64 {
        let mut t = self.fit_seconds.clone();
        t.sort_by(f64::total_cmp);
        t.get(t.len() / 2).copied().unwrap_or(f64::NAN)
    }
}

/// What the study varies.
#[derive(Debug, Clone, PartialEq)]
pub struct StartsConfig {
    /// Shares of the ways.
    pub shares: Vec<[f64; 3]>,
    /// Training set sizes.
    pub sizes: Vec<usize>,
    /// Seeds 0..seeds (data and fits seeded alike).
    pub seeds: u64,
    /// Test targets per seed.
    pub n_test: usize,
    /// The policies compared.
    pub policies: Vec<StartPolicy>,
    /// The methods: "ML-Cur", "EM" or both.
    pub methods: Vec<String>,
    /// ML-Cur's n_eff values, each with its text; `None` is the learner's default. Every ML-Cur
    /// policy runs with each; EM runs once.
    pub n_eff: Vec<Option<(String, EffectiveSamples)>>,
    /// What ML-Cur's context Gaussians are fitted to; every ML-Cur policy and n_eff runs with
    /// each.
    pub gatings: Vec<GatingFit>,
}

impl Default for StartsConfig {
    fn default() -> Self {
        use InitName::*;
        StartsConfig {
            shares: vec![[0.7, 0.2, 0.1], [0.5, 0.3, 0.2], [0.34, 0.33, 0.33], [0.8, 0.15, 0.05]],
            sizes: vec![300, 1780],
            seeds: 10,
            n_test: 200,
            policies: vec![
                StartPolicy::DEFAULT,
                StartPolicy::of(KMeansPlusPlus, 1),
                StartPolicy::of(Random, 1),
                StartPolicy::of(KMeansPlusPlus, 10),
                StartPolicy::of(Random, 10),
                StartPolicy::of(Mixed, 4),
                StartPolicy::of(Mixed, 10),
                StartPolicy::of(Local, 1),
                StartPolicy::of(Local, 4),
                StartPolicy::of(KMeansSamples, 1),
                StartPolicy::of(KMeansSamples, 10),
                StartPolicy::of(KMeansSamples, 20),
                StartPolicy::oracle(KMeansPlusPlus, 10),
                StartPolicy::oracle(Random, 10),
                StartPolicy::oracle(KMeansPlusPlus, 30),
                StartPolicy::of(KMeansResiduals, 1),
                StartPolicy::of(KMeansResiduals, 10),
                StartPolicy::of(KMeansBest, 1),
                StartPolicy::of(KMeansBest, 10),
            ],
            methods: vec!["ML-Cur".into(), "EM".into()],
            n_eff: vec![None],
            gatings: vec![mlcur_train::DEFAULT_GATING],
        }
    }
}

/// What [`score_fit`] measures of one fit.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Scored {
    collision_rate: f64,
    mean_distance: f64,
    fit_seconds: f64,
    objective: f64,
    all_experts_collide: f64,
}

/// Fits one method with one policy and scores its mode predictions. An oracle policy's fit
/// seconds are those of all its restarts.
fn score_fit(
    method: &str,
    policy: &StartPolicy,
    setting: Setting,
    set: &SampleSet,
    ctx: &[Vec<f64>],
    seed: u64,
) -> anyhow::Result<Scored> {
    if !policy.oracle {
        return score_one(method, policy, setting, set, ctx, seed);
    }
    let init = policy.init.map_or(MlCurParams::new(2).common.init, InitName::init);
    let mut best: Option<Scored> = None;
    let mut seconds = 0.0;
    for r in 0..policy.n_init.unwrap_or(1) {
        // Restart r of a fit: seed + r, and the kind of start that restart makes.
        let name = InitName::of(init.for_restart(r));
        let single = StartPolicy::of(name, 1);
        let scored = score_one(method, &single, setting, set, ctx, seed.wrapping_add(r as u64))?;
        seconds += scored.fit_seconds;
        let key = |s: &Scored| (s.collision_rate, s.mean_distance);
        if best.as_ref().is_none_or(|b| key(&scored) < key(b)) {
            best = Some(scored);
        }
    }
    let best = best.ok_or_else(|| anyhow::anyhow!("an oracle policy needs a restart"))?;
    Ok(Scored { fit_seconds: seconds, ..best })
}

/// [`score_fit`] of a policy that keeps the best objective.
fn score_one(
    method: &str,
    policy: &StartPolicy,
    setting: Setting,
    set: &SampleSet,
    ctx: &[Vec<f64>],
    seed: u64,
) -> anyhow::Result<Scored> {
    let t = Instant::now();
    let (model, objective) = if method == "EM" {
        let fit = em::fit(set, &policy.em(seed).check()?)?;
        (fit.model, fit.report.objective())
    } else {
        let fit = mlcur::fit(set, &policy.ml_cur(seed, setting).check()?)?;
        (fit.model, fit.report.objective())
    };
    let seconds = t.elapsed().as_secs_f64();
    let mut p = CorePredictor(load_planar(&model.to_bytes(ScalarType::F64)?)?);
    let row = evaluate(method, &mut p, ctx, &score, seed.wrapping_add(1));
    let collide_everywhere =
        |c: &Vec<f64>| (0..model.components()).all(|o| score(c, &model.expert_mean(o, c)).collided);
    let all_experts_collide =
        ctx.iter().filter(|c| collide_everywhere(c)).count() as f64 / ctx.len().max(1) as f64;
    Ok(Scored {
        collision_rate: row.mode.collision_rate,
        mean_distance: row.mode.mean_distance,
        fit_seconds: seconds,
        objective,
        all_experts_collide,
    })
}

/// Runs the study; `progress` hears of every finished (shares, size, seed).
pub fn study(
    cfg: &StartsConfig,
    progress: &mut dyn FnMut(&[f64; 3], usize, u64),
) -> anyhow::Result<Vec<StartsRow>> {
    let mut rows = Vec::new();
    for shares in &cfg.shares {
        let demonstrator = Demonstrator { shares: *shares, ..Demonstrator::default() };
        for &n in &cfg.sizes {
            let first = rows.len();
            let mut settings = Vec::new();
            for method in &cfg.methods {
                // EM has no n_eff and no gating fit: it runs once.
                let em = method == "EM";
                let n_effs = if em { &[None][..] } else { &cfg.n_eff[..] };
                let gatings = if em { &[GatingFit::Curricula][..] } else { &cfg.gatings[..] };
                for (n_eff, &gating) in
                    n_effs.iter().flat_map(|e| gatings.iter().map(move |g| (e, g)))
                {
                    for policy in &cfg.policies {
                        settings.push(Setting { n_eff: n_eff.as_ref().map(|e| e.1), gating });
                        rows.push(StartsRow {
                            shares: *shares,
                            n_train: n,
                            method: method.clone(),
                            policy: policy.label(),
                            start: *policy,
                            n_eff: n_eff.as_ref().map_or("default".into(), |e| e.0.clone()),
                            gating: if em { "-".into() } else { gating.to_string() },
                            collision_rate: Vec::new(),
                            mean_distance: Vec::new(),
                            fit_seconds: Vec::new(),
                            objective: Vec::new(),
                            all_experts_collide: Vec::new(),
                        });
                    }
                }
            }
            for seed in 0..cfg.seeds {
                let train = demonstrator.generate(n, seed);
                let test = demonstrator.generate(cfg.n_test, seed.wrapping_add(0x5EED_0000));
                let (set, ctx) = (sample_set(&train), contexts(&test));
                for (row, setting) in rows[first..].iter_mut().zip(&settings) {
                    let s = score_fit(&row.method, &row.start, *setting, &set, &ctx, seed)?;
                    row.collision_rate.push(s.collision_rate);
                    row.mean_distance.push(s.mean_distance);
                    row.fit_seconds.push(s.fit_seconds);
                    row.objective.push(s.objective);
                    row.all_experts_collide.push(s.all_experts_collide);
                }
                progress(shares, n, seed);
            }
        }
    }
    Ok(rows)
}

/// The rows as a Markdown table.
pub fn markdown(rows: &[StartsRow]) -> String {
    let mut out = String::from(
        "| shares | N | method | start | n_eff | gating | collisions, mean | worst seed | mean distance (links) | every expert collides, worst seed | fit (ms, median) |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {:.0}/{:.0}/{:.0} | {} | {} | {} | {} | {} | {:.3} | {:.3} | {:.3} | {:.3} | {:.1} |\n",
            100.0 * r.shares[0],
            100.0 * r.shares[1],
            100.0 * r.shares[2],
            r.n_train,
            r.method,
            r.policy,
            r.n_eff,
            r.gating,
            r.collisions_mean(),
            r.collisions_worst(),
            r.distance_mean(),
            r.all_experts_collide_worst(),
            1e3 * r.fit_median()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_label_is_unique_and_passes_through_the_comma_separated_only() {
        let labels: Vec<String> =
            StartsConfig::default().policies.iter().map(|p| p.label()).collect();
        assert!(labels.iter().all(|l| !l.contains(',')), "{labels:?}");
        let mut unique = labels.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), labels.len(), "{labels:?}");
        assert_eq!(StartPolicy::oracle(InitName::Random, 10).label(), "random x10 (oracle)");
    }

    #[test]
    fn the_oracle_keeps_the_restart_with_the_fewest_collisions() {
        let demonstrator = Demonstrator { shares: [0.34, 0.33, 0.33], ..Demonstrator::default() };
        let train = demonstrator.generate(300, 4);
        let test = demonstrator.generate(100, 99);
        let (set, ctx) = (sample_set(&train), contexts(&test));
        let seed = 4;
        let singles: Vec<Scored> = (0..4)
            .map(|r| {
                let one = StartPolicy::of(InitName::Random, 1);
                score_one("ML-Cur", &one, Setting::default(), &set, &ctx, seed + r).unwrap()
            })
            .collect();
        let oracle = score_fit(
            "ML-Cur",
            &StartPolicy::oracle(InitName::Random, 4),
            Setting::default(),
            &set,
            &ctx,
            seed,
        )
        .unwrap();
        let key = |s: &Scored| (s.collision_rate, s.mean_distance);
        let best = singles.iter().min_by(|a, b| key(a).partial_cmp(&key(b)).unwrap()).unwrap();
        assert_eq!(Scored { fit_seconds: 0.0, ..oracle }, Scored { fit_seconds: 0.0, ..*best });
        // The restarts differ, so the choice is a real one.
        assert!(singles.iter().any(|s| s.objective != singles[0].objective), "{singles:?}");
    }

    #[test]
    fn the_expert_bound_counts_only_targets_every_component_misses_and_the_refit_reaches_it() {
        // The study's worst cell for ten k-means++ starts (34/33/33, N = 300, seed 4): the
        // paper's gating sends the lowest targets to the component over the upper box, whose
        // mean collides, while the other component's mean reaches them.
        let ten = StartPolicy::of(InitName::KMeansPlusPlus, 10);
        let demonstrator = Demonstrator { shares: [0.34, 0.33, 0.33], ..Demonstrator::default() };
        let seed = 4;
        let train = demonstrator.generate(300, seed);
        let test = demonstrator.generate(200, seed.wrapping_add(0x5EED_0000));
        let (set, ctx) = (sample_set(&train), contexts(&test));
        for method in ["ML-Cur", "EM"] {
            let s = score_one(method, &ten, Setting::default(), &set, &ctx, seed).unwrap();
            assert!(s.all_experts_collide <= s.collision_rate, "{method}: {s:?}");
        }
        // The gating refitted to the experts: the same experts, so the same floor, and it
        // reaches the floor.
        let with = |gating| {
            let setting = Setting { gating, ..Setting::default() };
            score_one("ML-Cur", &ten, setting, &set, &ctx, seed).unwrap()
        };
        let (paper, refit) = (with(GatingFit::Curricula), with(GatingFit::Responsibilities));
        assert_eq!(paper.objective, refit.objective);
        assert_eq!(paper.all_experts_collide, refit.all_experts_collide);
        assert!(paper.collision_rate > 0.02 && paper.all_experts_collide == 0.0, "{paper:?}");
        assert_eq!(refit.collision_rate, refit.all_experts_collide, "{refit:?}");
        // Widened: the same experts again, and the curricula's Gaussians with tails where the
        // experts explain demonstrations, which reach the floor here too.
        let widened = with(GatingFit::Widened);
        assert_eq!(paper.objective, widened.objective);
        assert_eq!(widened.collision_rate, widened.all_experts_collide, "{widened:?}");
    }
}
