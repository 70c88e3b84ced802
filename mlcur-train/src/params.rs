//! Hyper-parameters, validated once into checked structs (the linfa pattern): `MlCurParams` ->
//! `check()` -> `MlCurValidParams`, then `fit`. Every rejected value has its own test.

use crate::error::TrainError;

/// Desired effective samples per component, n_eff (H_min = ln n_eff).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EffectiveSamples {
    /// A number of samples.
    Count(usize),
    /// A fraction of N, in (0, 1].
    Fraction(f64),
}

impl std::str::FromStr for EffectiveSamples {
    type Err = TrainError;

    /// "100" is a count, "0.1" a fraction, "10%" a percentage.
    fn from_str(s: &str) -> Result<Self, TrainError> {
        let bad = || {
            TrainError::param(
                "n-eff",
                format!("'{s}': give a count (100), a fraction (0.1) or a percentage (10%)"),
            )
        };
        if let Some(p) = s.strip_suffix('%') {
            let v: f64 = p.trim().parse().map_err(|_| bad())?;
            return Ok(EffectiveSamples::Fraction(v / 100.0));
        }
        if let Ok(n) = s.parse::<usize>() {
            return Ok(EffectiveSamples::Count(n));
        }
        let v: f64 = s.parse().map_err(|_| bad())?;
        if v >= 1.0 {
            return Err(TrainError::param(
                "n-eff",
                format!("{v}: a fraction must be in (0, 1]; write a count without a decimal point"),
            ));
        }
        Ok(EffectiveSamples::Fraction(v))
    }
}

impl EffectiveSamples {
    /// n_eff for N samples.
    pub fn resolve(&self, n: usize) -> f64 {
        match *self {
            EffectiveSamples::Count(c) => c as f64,
            EffectiveSamples::Fraction(f) => f * n as f64,
        }
    }
}

/// The entropy scale alpha.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Alpha {
    /// Autotuned per component from the minimum number of effective samples (the dual).
    Auto(EffectiveSamples),
    /// One static alpha shared by all components (weights ~ p^(K / alpha)).
    Static(f64),
}

/// What to do when K * n_eff > N: the entropy constraint cannot hold for every component (each
/// component's responsibilities cover about N / K samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overcommit {
    /// Refuse to fit, saying so.
    Error,
    /// Lower n_eff to 0.9 N / K and report it in the fit report.
    Adjust,
}

/// What ML-Cur fits each component's context Gaussian p(c|o), its gating, to. Serialised by the
/// names the CLI's `--gating` and Python's `gating` take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GatingFit {
    /// The paper's: to the component's curriculum (eq. 7). Outside every curriculum the
    /// Gaussians' tails decide, which can send a context to an expert that never saw its like.
    Curricula,
    /// Not in the paper: after the fit, to the demonstrations each expert explains, weighted by
    /// p(o | w_i, c_i) proportional to p(w_i | c_i, o). The experts stay as fitted; a context
    /// goes to the expert that reproduced the demonstrations near it.
    Responsibilities,
    /// Not in the paper: after the fit, to the curriculum with a share
    /// ([`WIDENING_SHARE`](crate::WIDENING_SHARE)) of [`GatingFit::Responsibilities`]'
    /// weights mixed in. Each Gaussian stays where its curriculum is, and reaches as far as
    /// the demonstrations its expert explains, so a context outside every curriculum goes to
    /// the expert that reproduced its like rather than to the broadest tail. The default
    /// ([`DEFAULT_GATING`](crate::DEFAULT_GATING)).
    #[default]
    Widened,
}

/// How components start. Serialised by the names the CLI's `--init` and Python's `init` take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Init {
    /// As the reference: random expert matrices, K distinct data contexts as context means.
    Random,
    /// k-means++ on the standardised [c, w], then weighted fits (0.95 / 0.05 weights).
    #[serde(rename = "kmeans")]
    KMeansPlusPlus,
    /// k-means++ on the standardised [c, w] as [`Init::KMeansPlusPlus`], but
    /// [`KMEANS_SEEDINGS`](crate::KMEANS_SEEDINGS) seedings, keeping the clustering with the
    /// lowest within-cluster sum of squares: one seeding often stops in a poor clustering, and
    /// the curricula inherit it.
    #[serde(rename = "kmeans-best")]
    KMeansBest,
    /// Restarts alternate the two kinds: k-means++ first, then random, and so on. k-means++
    /// clusters split the data where it is densest, which can put two ways around an obstacle
    /// into one cluster; random starts do not share that bias, and the best objective decides.
    Mixed,
    /// k-means++ seeds in the standardised [c, w]; each component starts on the n_eff samples
    /// nearest its seed (N / K for EM), so every start is local in contexts and samples.
    Local,
    /// k-means++ on the standardised samples w alone, which separate the ways of a task
    /// where the contexts do not.
    #[serde(rename = "kmeans-samples")]
    KMeansSamples,
    /// k-means++ on the standardised [c, r], r = w - A^T [c; 1] the residuals of one linear
    /// expert fitted to all the data: with the context trend taken out of w, the clusters
    /// follow the ways of a task rather than the contexts, and the contexts keep them local.
    #[serde(rename = "kmeans-residuals")]
    KMeansResiduals,
}

impl GatingFit {
    /// Every choice, in the order the CLI lists them.
    pub const ALL: [GatingFit; 3] =
        [GatingFit::Curricula, GatingFit::Responsibilities, GatingFit::Widened];

    /// The name the CLI's `--gating` and Python's `gating` take.
    pub fn name(self) -> &'static str {
        match self {
            GatingFit::Curricula => "curricula",
            GatingFit::Responsibilities => "responsibilities",
            GatingFit::Widened => "widened",
        }
    }
}

impl std::fmt::Display for GatingFit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for GatingFit {
    type Err = TrainError;

    /// [`GatingFit::name`]'s names.
    fn from_str(s: &str) -> Result<Self, TrainError> {
        GatingFit::ALL.into_iter().find(|g| g.name() == s).ok_or_else(|| {
            TrainError::param(
                "gating",
                format!("'{s}': give curricula, responsibilities or widened"),
            )
        })
    }
}

impl std::str::FromStr for Init {
    type Err = TrainError;

    /// The CLI's names: kmeans, kmeans-best, random, mixed, local, kmeans-samples,
    /// kmeans-residuals.
    fn from_str(s: &str) -> Result<Self, TrainError> {
        Ok(match s {
            "kmeans" => Init::KMeansPlusPlus,
            "kmeans-best" => Init::KMeansBest,
            "random" => Init::Random,
            "mixed" => Init::Mixed,
            "local" => Init::Local,
            "kmeans-samples" => Init::KMeansSamples,
            "kmeans-residuals" => Init::KMeansResiduals,
            _ => {
                return Err(TrainError::param(
                    "init",
                    format!(
                        "'{s}': give kmeans, kmeans-best, random, mixed, local, kmeans-samples or \
                         kmeans-residuals"
                    ),
                ));
            }
        })
    }
}

impl Init {
    /// Every start, in the order `--init` lists them.
    pub const ALL: [Init; 7] = [
        Init::KMeansPlusPlus,
        Init::KMeansBest,
        Init::Random,
        Init::Mixed,
        Init::Local,
        Init::KMeansSamples,
        Init::KMeansResiduals,
    ];

    /// How summaries and tables name the start.
    pub fn label(self) -> &'static str {
        match self {
            Init::KMeansPlusPlus => "k-means++",
            Init::KMeansBest => "best-of-10 k-means++",
            Init::Random => "random",
            Init::Mixed => "mixed",
            Init::Local => "local",
            Init::KMeansSamples => "k-means++ on w",
            Init::KMeansResiduals => "k-means++ on residuals",
        }
    }

    /// The kind of start restart `r` (0-based) makes.
    pub fn for_restart(self, r: usize) -> Init {
        match self {
            Init::Mixed if r.is_multiple_of(2) => Init::KMeansPlusPlus,
            Init::Mixed => Init::Random,
            other => other,
        }
    }
}

/// The paper's ablations (Table I); all off is ML-Cur.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ablation {
    /// Every sample equally weighted for every component.
    pub no_data_weights: bool,
    /// No context distributions during training (fitted afterwards): the locality violation.
    pub no_context_components: bool,
    /// Per-component entropy H(nu_o) instead of responsibilities.
    pub no_responsibilities: bool,
}

/// Restarts by default: one, from [`DEFAULT_INIT`]. Every restart of that start finds the same
/// clustering on the planar reacher, so more add time and nothing else there (BENCHMARKS.md,
/// "Starts"); give more for data where they differ.
pub const DEFAULT_N_INIT: usize = 1;

/// The start by default, for ML-Cur and EM alike: the best of [`KMEANS_SEEDINGS`] k-means++
/// clusterings. With [`DEFAULT_GATING`] it is the only setting measured whose worst seed
/// stays at or under 2 % collisions in every cell of the planar grid (BENCHMARKS.md, "Starts").
pub const DEFAULT_INIT: Init = Init::KMeansBest;

/// ML-Cur's gating by default: [`GatingFit::Widened`], not the paper's curricula alone,
/// which send contexts outside every curriculum to the broadest tail (BENCHMARKS.md,
/// "Starts"). [`GatingFit::Curricula`] gives the paper's.
pub const DEFAULT_GATING: GatingFit = GatingFit::Widened;

/// The k-means++ seedings [`Init::KMeansBest`] compares, as scikit-learn's `KMeans(n_init=10)`.
pub const KMEANS_SEEDINGS: usize = 10;

/// The share of the experts' responsibilities in [`GatingFit::Widened`]'s weights, the rest
/// the curriculum's, chosen on the planar grid (BENCHMARKS.md, "Starts"): with none the
/// broadest tail decides outside the curricula, and a larger share pulls the Gaussians off
/// them.
pub const WIDENING_SHARE: f64 = 0.1;

/// The most restarts a fit takes.
pub const MAX_N_INIT: usize = 10_000;

/// The most components a fit takes.
pub const MAX_COMPONENTS: usize = 10_000;

/// The highest iteration limit.
pub const MAX_ITER: usize = 1_000_000;

/// Parameters shared by the mixture learners.
#[derive(Debug, Clone, PartialEq)]
pub struct CommonParams {
    /// Number of components K.
    pub n_components: usize,
    /// Iteration limit.
    pub max_iter: usize,
    /// Relative change of the objective that counts as converged.
    pub tol: f64,
    /// Restarts, run in parallel where cores allow; the one with the best objective is kept
    /// (default [`DEFAULT_N_INIT`], restart r seeded with seed + r).
    pub n_init: usize,
    /// Initialisation.
    pub init: Init,
    /// Seed of every random choice.
    pub seed: u64,
    /// Added to every covariance diagonal (keeps them positive definite).
    pub reg_covar: f64,
    /// Keep the expert covariances in the model (needed for sampling and likelihoods).
    pub store_covariance: bool,
}

impl CommonParams {
    fn new(n_components: usize) -> Self {
        CommonParams {
            n_components,
            max_iter: 50,
            tol: 1e-6,
            n_init: DEFAULT_N_INIT,
            init: DEFAULT_INIT,
            seed: 0,
            reg_covar: 1e-6,
            store_covariance: true,
        }
    }

    fn check(&self) -> Result<(), TrainError> {
        if self.n_components == 0 {
            return Err(TrainError::param("components", "must be at least 1"));
        }
        if self.n_components > MAX_COMPONENTS {
            return Err(TrainError::param(
                "components",
                format!("{} components: at most {MAX_COMPONENTS}", self.n_components),
            ));
        }
        if self.max_iter == 0 {
            return Err(TrainError::param("max-iter", "must be at least 1"));
        }
        if self.max_iter > MAX_ITER {
            return Err(TrainError::param(
                "max-iter",
                format!("{} iterations: at most {MAX_ITER}", self.max_iter),
            ));
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return Err(TrainError::param("tol", format!("{} must be finite and >= 0", self.tol)));
        }
        if self.n_init == 0 {
            return Err(TrainError::param("n-init", "must be at least 1"));
        }
        // Every restart keeps its result until the best is chosen.
        if self.n_init > MAX_N_INIT {
            return Err(TrainError::param(
                "n-init",
                format!("{} restarts: at most {MAX_N_INIT}", self.n_init),
            ));
        }
        if !(self.reg_covar.is_finite() && self.reg_covar >= 0.0) {
            return Err(TrainError::param(
                "reg-covar",
                format!("{} must be finite and >= 0", self.reg_covar),
            ));
        }
        Ok(())
    }
}

macro_rules! common_setters {
    () => {
        /// Iteration limit.
        pub fn max_iter(mut self, v: usize) -> Self {
            self.common.max_iter = v;
            self
        }
        /// Convergence tolerance (relative change of the objective).
        pub fn tol(mut self, v: f64) -> Self {
            self.common.tol = v;
            self
        }
        /// Number of restarts.
        pub fn n_init(mut self, v: usize) -> Self {
            self.common.n_init = v;
            self
        }
        /// Initialisation.
        pub fn init(mut self, v: Init) -> Self {
            self.common.init = v;
            self
        }
        /// Seed of every random choice.
        pub fn seed(mut self, v: u64) -> Self {
            self.common.seed = v;
            self
        }
        /// Covariance floor.
        pub fn reg_covar(mut self, v: f64) -> Self {
            self.common.reg_covar = v;
            self
        }
        /// Keep expert covariances in the model.
        pub fn store_covariance(mut self, v: bool) -> Self {
            self.common.store_covariance = v;
            self
        }
    };
}

/// ML-Cur parameters, unchecked.
#[derive(Debug, Clone, PartialEq)]
pub struct MlCurParams {
    /// Shared settings.
    pub common: CommonParams,
    /// The entropy scale.
    pub alpha: Alpha,
    /// Policy when K * n_eff > N.
    pub overcommit: Overcommit,
    /// Ablations.
    pub ablation: Ablation,
    /// What the context Gaussians (the gating) are fitted to.
    pub gating: GatingFit,
}

/// ML-Cur parameters that passed [`MlCurParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct MlCurValidParams(pub(crate) MlCurParams);

impl MlCurValidParams {
    /// The checked parameters.
    pub fn get(&self) -> &MlCurParams {
        &self.0
    }
}

impl MlCurParams {
    /// Defaults: autotuned alpha with n_eff = 10% of N (the paper's planar reacher setting),
    /// or every sample weighted equally for a single component (K = 1 is then one plain fit
    /// over all the data, which is what one component is expected to be; give n_eff to let it
    /// ignore data), [`DEFAULT_N_INIT`] start from [`DEFAULT_INIT`], the gating
    /// [`DEFAULT_GATING`], 50 iterations, tol 1e-6, seed 0.
    pub fn new(n_components: usize) -> Self {
        let n_eff = if n_components == 1 { 1.0 } else { 0.1 };
        MlCurParams {
            common: CommonParams::new(n_components),
            alpha: Alpha::Auto(EffectiveSamples::Fraction(n_eff)),
            overcommit: Overcommit::Error,
            ablation: Ablation::default(),
            gating: DEFAULT_GATING,
        }
    }

    common_setters!();

    /// The entropy scale.
    pub fn alpha(mut self, v: Alpha) -> Self {
        self.alpha = v;
        self
    }

    /// Policy when K * n_eff > N.
    pub fn overcommit(mut self, v: Overcommit) -> Self {
        self.overcommit = v;
        self
    }

    /// Ablations.
    pub fn ablation(mut self, v: Ablation) -> Self {
        self.ablation = v;
        self
    }

    /// What the context Gaussians (the gating) are fitted to.
    pub fn gating(mut self, v: GatingFit) -> Self {
        self.gating = v;
        self
    }

    /// Checks every parameter.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] naming the first parameter outside its domain (K, n_eff,
    /// alpha, iterations, tolerance, restarts, regularisation).
    pub fn check(self) -> Result<MlCurValidParams, TrainError> {
        self.common.check()?;
        match self.alpha {
            Alpha::Static(a) if !(a.is_finite() && a > 0.0) => {
                return Err(TrainError::param("alpha", format!("{a} must be finite and > 0")));
            }
            Alpha::Auto(EffectiveSamples::Count(0)) => {
                return Err(TrainError::param("n-eff", "must be at least 1 sample"));
            }
            Alpha::Auto(EffectiveSamples::Fraction(f)) if !(f > 0.0 && f <= 1.0) => {
                return Err(TrainError::param("n-eff", format!("fraction {f} must be in (0, 1]")));
            }
            // A subnormal share is zero to within rounding, and a count of 0 is refused.
            Alpha::Auto(EffectiveSamples::Fraction(f)) if !f.is_normal() => {
                return Err(TrainError::param(
                    "n-eff",
                    format!("fraction {f:e} is too small to be a share of N: at least 1 sample"),
                ));
            }
            _ => {}
        }
        Ok(MlCurValidParams(self))
    }
}

/// EM parameters (standard mixture of experts with softmax gating), unchecked.
#[derive(Debug, Clone, PartialEq)]
pub struct EmParams {
    /// Shared settings.
    pub common: CommonParams,
    /// L2 penalty on the softmax gating weights (keeps them finite on separable data).
    pub gating_l2: f64,
}

/// EM parameters that passed [`EmParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct EmValidParams(pub(crate) EmParams);

impl EmValidParams {
    /// The checked parameters.
    pub fn get(&self) -> &EmParams {
        &self.0
    }
}

impl EmParams {
    /// Defaults as for ML-Cur ([`DEFAULT_N_INIT`] start from [`DEFAULT_INIT`], 50 iterations,
    /// tol 1e-6, seed 0), gating L2 penalty 1e-3.
    pub fn new(n_components: usize) -> Self {
        EmParams { common: CommonParams::new(n_components), gating_l2: 1e-3 }
    }

    common_setters!();

    /// L2 penalty on the gating weights.
    pub fn gating_l2(mut self, v: f64) -> Self {
        self.gating_l2 = v;
        self
    }

    /// Checks every parameter.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] naming the first parameter outside its domain (K,
    /// iterations, tolerance, restarts, regularisation).
    pub fn check(self) -> Result<EmValidParams, TrainError> {
        self.common.check()?;
        if !(self.gating_l2.is_finite() && self.gating_l2 >= 0.0) {
            return Err(TrainError::param("gating-l2", "must be finite and >= 0"));
        }
        Ok(EmValidParams(self))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A report's start names are what `--init` and Python's `init` take back.
    #[test]
    fn every_start_parses_from_the_name_it_is_serialised_by() {
        for init in Init::ALL {
            let name = serde_json::to_value(init).unwrap();
            assert_eq!(name.as_str().unwrap().parse::<Init>().unwrap(), init, "{name}");
        }
        for gating in GatingFit::ALL {
            let name = serde_json::to_value(gating).unwrap();
            assert_eq!(name.as_str().unwrap().parse::<GatingFit>().unwrap(), gating, "{name}");
        }
    }

    #[test]
    fn every_rejected_parameter_is_named() {
        let name = |r: Result<MlCurValidParams, TrainError>| match r {
            Err(TrainError::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(MlCurParams::new(0).check()), "components");
        assert_eq!(name(MlCurParams::new(2).max_iter(0).check()), "max-iter");
        assert_eq!(name(MlCurParams::new(2).tol(f64::NAN).check()), "tol");
        assert_eq!(name(MlCurParams::new(2).tol(-1.0).check()), "tol");
        assert_eq!(name(MlCurParams::new(2).n_init(0).check()), "n-init");
        assert_eq!(name(MlCurParams::new(2).n_init(usize::MAX).check()), "n-init");
        assert_eq!(name(MlCurParams::new(2).reg_covar(-1e-3).check()), "reg-covar");
        assert_eq!(name(MlCurParams::new(2).alpha(Alpha::Static(0.0)).check()), "alpha");
        assert_eq!(name(MlCurParams::new(2).alpha(Alpha::Static(f64::INFINITY)).check()), "alpha");
        assert_eq!(
            name(MlCurParams::new(2).alpha(Alpha::Auto(EffectiveSamples::Count(0))).check()),
            "n-eff"
        );
        assert_eq!(
            name(MlCurParams::new(2).alpha(Alpha::Auto(EffectiveSamples::Fraction(1.5))).check()),
            "n-eff"
        );
        assert_eq!(
            name(MlCurParams::new(2).alpha(Alpha::Auto(EffectiveSamples::Fraction(0.0))).check()),
            "n-eff"
        );
        assert!(MlCurParams::new(2).check().is_ok());
        assert!(matches!(
            EmParams::new(2).gating_l2(-1.0).check(),
            Err(TrainError::InvalidParameter { name: "gating-l2", .. })
        ));
        assert!(EmParams::new(3).check().is_ok());
    }
}
