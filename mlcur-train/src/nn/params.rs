//! Parameters of the network learners, checked like the mixtures' (linfa's validated params):
//! a `...Params` builder, `check()` into `...ValidParams`, which alone can fit.

use crate::error::TrainError;
use crate::params::MAX_COMPONENTS;

/// The widest hidden layer a network may have.
pub const MAX_WIDTH: usize = 4096;
/// The most hidden layers a network may have.
pub const MAX_LAYERS: usize = 16;
/// The most epochs a training may run.
pub const MAX_EPOCHS: usize = 1_000_000;
/// The most coupling layers a flow may have.
pub const MAX_COUPLINGS: usize = 64;

/// How a network is trained: its shape, the optimiser, the stopping rule and the seed.
#[derive(Debug, Clone, PartialEq)]
pub struct NetParams {
    /// Widths of the hidden layers (tanh between layers).
    pub hidden: Vec<usize>,
    /// Adam's step size.
    pub learning_rate: f64,
    /// Decoupled weight decay (AdamW); 0 is plain Adam.
    pub weight_decay: f64,
    /// Epoch limit.
    pub epochs: usize,
    /// Samples per gradient step (the last batch of an epoch may be smaller).
    pub batch_size: usize,
    /// Share of the data held out to stop early, in [0, 0.5]; 0 trains every epoch and keeps
    /// the last parameters.
    pub validation: f64,
    /// Epochs without a better validation loss before training stops (the best parameters
    /// are kept).
    pub patience: usize,
    /// Seed of the initial weights, the split and the batch order.
    pub seed: u64,
}

impl Default for NetParams {
    fn default() -> Self {
        NetParams {
            hidden: vec![64, 64],
            learning_rate: 1e-3,
            weight_decay: 0.0,
            epochs: 3000,
            batch_size: 64,
            validation: 0.1,
            patience: 300,
            seed: 0,
        }
    }
}

impl NetParams {
    pub(crate) fn check(&self) -> Result<(), TrainError> {
        if self.hidden.is_empty() {
            return Err(TrainError::param("hidden", "give at least one hidden layer width"));
        }
        if self.hidden.len() > MAX_LAYERS {
            return Err(TrainError::param(
                "hidden",
                format!("{} hidden layers: at most {MAX_LAYERS}", self.hidden.len()),
            ));
        }
        if let Some(w) = self.hidden.iter().find(|&&w| w == 0 || w > MAX_WIDTH) {
            return Err(TrainError::param(
                "hidden",
                format!("a layer of width {w}: give widths from 1 to {MAX_WIDTH}"),
            ));
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0 && self.learning_rate < 1.0)
        {
            return Err(TrainError::param(
                "learning-rate",
                format!("{} must be in (0, 1)", self.learning_rate),
            ));
        }
        if !(self.weight_decay.is_finite() && (0.0..1.0).contains(&self.weight_decay)) {
            return Err(TrainError::param(
                "weight-decay",
                format!("{} must be in [0, 1)", self.weight_decay),
            ));
        }
        if self.epochs == 0 || self.epochs > MAX_EPOCHS {
            return Err(TrainError::param(
                "epochs",
                format!("{}: give 1 to {MAX_EPOCHS}", self.epochs),
            ));
        }
        if self.batch_size == 0 {
            return Err(TrainError::param("batch-size", "must be at least 1"));
        }
        if !(self.validation.is_finite() && (0.0..=0.5).contains(&self.validation)) {
            return Err(TrainError::param(
                "validation",
                format!("{} must be a share in [0, 0.5]", self.validation),
            ));
        }
        if self.patience == 0 {
            return Err(TrainError::param("patience", "must be at least 1 epoch"));
        }
        Ok(())
    }
}

macro_rules! net_setters {
    () => {
        /// Hidden layer widths.
        pub fn hidden(mut self, v: Vec<usize>) -> Self {
            self.net.hidden = v;
            self
        }
        /// Adam's step size.
        pub fn learning_rate(mut self, v: f64) -> Self {
            self.net.learning_rate = v;
            self
        }
        /// Epoch limit.
        pub fn epochs(mut self, v: usize) -> Self {
            self.net.epochs = v;
            self
        }
        /// Samples per gradient step.
        pub fn batch_size(mut self, v: usize) -> Self {
            self.net.batch_size = v;
            self
        }
        /// Share held out for early stopping.
        pub fn validation(mut self, v: f64) -> Self {
            self.net.validation = v;
            self
        }
        /// Epochs without improvement before stopping.
        pub fn patience(mut self, v: usize) -> Self {
            self.net.patience = v;
            self
        }
        /// Seed.
        pub fn seed(mut self, v: u64) -> Self {
            self.net.seed = v;
            self
        }
    };
}

/// A mixture density network: an MLP from the context to the weights, means and diagonal
/// standard deviations of K Gaussians over the (standardised) samples.
#[derive(Debug, Clone, PartialEq)]
pub struct MdnParams {
    /// Components K.
    pub n_components: usize,
    /// The network and its training.
    pub net: NetParams,
}

/// [`MdnParams`] that passed [`MdnParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct MdnValidParams(pub(crate) MdnParams);

impl MdnValidParams {
    /// The parameters.
    pub fn get(&self) -> &MdnParams {
        &self.0
    }
}

impl MdnParams {
    /// Defaults for K components.
    pub fn new(n_components: usize) -> Self {
        MdnParams { n_components, net: NetParams::default() }
    }

    net_setters!();

    /// Checks every parameter.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] naming the first parameter out of its domain.
    pub fn check(self) -> Result<MdnValidParams, TrainError> {
        check_components(self.n_components)?;
        self.net.check()?;
        Ok(MdnValidParams(self))
    }
}

fn check_components(k: usize) -> Result<(), TrainError> {
    if k == 0 || k > MAX_COMPONENTS {
        return Err(TrainError::param(
            "components",
            format!("{k} components: give 1 to {MAX_COMPONENTS}"),
        ));
    }
    Ok(())
}

/// A conditional RealNVP flow: affine coupling layers over the (standardised) samples, each
/// conditioner an MLP of the kept half and the context.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowParams {
    /// Coupling layers (alternating halves; at least 2 so every value is transformed).
    pub couplings: usize,
    /// Each conditioner network and the training.
    pub net: NetParams,
}

/// [`FlowParams`] that passed [`FlowParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct FlowValidParams(pub(crate) FlowParams);

impl FlowValidParams {
    /// The parameters.
    pub fn get(&self) -> &FlowParams {
        &self.0
    }
}

impl Default for FlowParams {
    fn default() -> Self {
        FlowParams { couplings: 4, net: NetParams::default() }
    }
}

impl FlowParams {
    /// Defaults: 4 couplings.
    pub fn new() -> Self {
        Self::default()
    }

    /// Coupling layers.
    pub fn couplings(mut self, v: usize) -> Self {
        self.couplings = v;
        self
    }

    net_setters!();

    /// Checks every parameter.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] naming the first parameter out of its domain.
    pub fn check(self) -> Result<FlowValidParams, TrainError> {
        if !(2..=MAX_COUPLINGS).contains(&self.couplings) {
            return Err(TrainError::param(
                "couplings",
                format!(
                    "{}: give 2 to {MAX_COUPLINGS} (each transforms half of the values)",
                    self.couplings
                ),
            ));
        }
        self.net.check()?;
        Ok(FlowValidParams(self))
    }
}

/// Expected Information Maximisation for a mixture of linear experts with softmax gating
/// (see [`crate::nn::eim`]).
#[derive(Debug, Clone, PartialEq)]
pub struct EimParams {
    /// Components K.
    pub n_components: usize,
    /// EIM iterations (one discriminator, then the experts and the gating, per iteration).
    pub iterations: usize,
    /// Model samples per training context for the discriminator and the expert updates.
    pub samples_per_context: usize,
    /// Adam steps of each expert per iteration.
    pub expert_steps: usize,
    /// Adam's step size for the experts.
    pub expert_learning_rate: f64,
    /// Epochs of the discriminator per iteration (warm-started).
    pub discriminator_epochs: usize,
    /// Bound of each expert's mean KL(q_new || q_old) over the contexts per iteration: the
    /// paper's trust region (a step past it is shortened).
    pub expert_kl_bound: f64,
    /// Bound of the gating's mean KL(q_new(o|c) || q_old(o|c)) per iteration.
    pub gating_kl_bound: f64,
    /// The discriminator network (its `epochs`, `validation` and `patience` are unused: see
    /// `discriminator_epochs`), its optimiser and the seed of everything.
    pub net: NetParams,
    /// L2 penalty of the softmax gating fit.
    pub gating_l2: f64,
    /// Covariance floor of every expert.
    pub reg_covar: f64,
}

/// [`EimParams`] that passed [`EimParams::check`].
#[derive(Debug, Clone, PartialEq)]
pub struct EimValidParams(pub(crate) EimParams);

impl EimValidParams {
    /// The parameters.
    pub fn get(&self) -> &EimParams {
        &self.0
    }
}

impl EimParams {
    /// Defaults for K components.
    pub fn new(n_components: usize) -> Self {
        EimParams {
            n_components,
            iterations: 100,
            samples_per_context: 2,
            expert_steps: 10,
            expert_learning_rate: 1e-3,
            discriminator_epochs: 5,
            expert_kl_bound: 0.05,
            gating_kl_bound: 0.01,
            net: NetParams { hidden: vec![64, 64], weight_decay: 1e-3, ..NetParams::default() },
            gating_l2: 1e-3,
            reg_covar: 1e-6,
        }
    }

    net_setters!();

    /// EIM iterations.
    pub fn iterations(mut self, v: usize) -> Self {
        self.iterations = v;
        self
    }

    /// Checks every parameter.
    ///
    /// # Errors
    ///
    /// [`TrainError::InvalidParameter`] naming the first parameter out of its domain.
    pub fn check(self) -> Result<EimValidParams, TrainError> {
        check_components(self.n_components)?;
        self.net.check()?;
        if self.iterations == 0 || self.iterations > crate::params::MAX_ITER {
            return Err(TrainError::param(
                "max-iter",
                format!("{} iterations: give 1 to {}", self.iterations, crate::params::MAX_ITER),
            ));
        }
        if self.samples_per_context == 0 || self.samples_per_context > 1000 {
            return Err(TrainError::param(
                "samples-per-context",
                format!("{}: give 1 to 1000", self.samples_per_context),
            ));
        }
        if self.expert_steps == 0 || self.discriminator_epochs == 0 {
            return Err(TrainError::param(
                "expert-steps",
                "the expert steps and discriminator epochs must be at least 1",
            ));
        }
        if !(self.expert_learning_rate.is_finite()
            && self.expert_learning_rate > 0.0
            && self.expert_learning_rate < 1.0)
        {
            return Err(TrainError::param(
                "learning-rate",
                format!("expert step size {} must be in (0, 1)", self.expert_learning_rate),
            ));
        }
        for (name, v) in
            [("expert-kl-bound", self.expert_kl_bound), ("gating-kl-bound", self.gating_kl_bound)]
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(TrainError::param(name, format!("{v} must be finite and > 0")));
            }
        }
        if !(self.gating_l2.is_finite() && self.gating_l2 >= 0.0) {
            return Err(TrainError::param(
                "gating-l2",
                format!("{} must be finite and >= 0", self.gating_l2),
            ));
        }
        if !(self.reg_covar.is_finite() && self.reg_covar >= 0.0) {
            return Err(TrainError::param(
                "reg-covar",
                format!("{} must be finite and >= 0", self.reg_covar),
            ));
        }
        Ok(EimValidParams(self))
    }
}
