//! The `mlcur-train` command line: fit, predict, eval, inspect, convert.

mod commands;
mod inputs;
mod networks;
mod progress;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use mlcur_core::ScalarType;

/// mimalloc (the `mimalloc` feature, on by default): see mlcur-train's Cargo.toml. With the
/// `python` feature the library sets it (for the Python module), and a program has one.
#[cfg(all(feature = "mimalloc", not(feature = "python")))]
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

#[derive(Parser)]
#[command(
    name = "mlcur-train",
    version,
    about = "Train ML-Cur models and write model files for robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Memory limit: bytes or a size such as 8G. Reading, projection and fitting estimate
    /// their memory from the shapes first and refuse above it. Default: 75% of physical memory.
    #[arg(long, global = true, value_name = "SIZE")]
    max_memory: Option<String>,
}

#[derive(Clone, Copy, ValueEnum, Debug)]
enum Scalar {
    F32,
    F64,
}

impl From<Scalar> for ScalarType {
    fn from(s: Scalar) -> Self {
        match s {
            Scalar::F32 => ScalarType::F32,
            Scalar::F64 => ScalarType::F64,
        }
    }
}

#[derive(Clone, Copy, ValueEnum, Debug, PartialEq)]
enum Method {
    /// ML-Cur (curriculum mixture of linear experts, context-Gaussian gating).
    Mlcur,
    /// EM for the standard mixture of experts (softmax gating).
    Em,
    /// Expected Information Maximisation: a mixture of linear experts (softmax gating)
    /// fitted by the I-projection with a discriminator; a model file like EM's.
    Eim,
    /// Mixture density network: an MLP from the context to K diagonal Gaussians; a host
    /// model (safetensors), not for firmware.
    Mdn,
    /// Conditional normalising flow (monotone coupling layers); a host model
    /// (safetensors), not for firmware.
    Flow,
}

impl Method {
    /// The name the CLI and the summaries use.
    fn name(self) -> &'static str {
        match self {
            Method::Mlcur => "mlcur",
            Method::Em => "em",
            Method::Eim => "eim",
            Method::Mdn => "mdn",
            Method::Flow => "flow",
        }
    }

    /// Whether it writes a host model (safetensors) rather than a model file.
    fn host(self) -> bool {
        matches!(self, Method::Mdn | Method::Flow)
    }

    /// Whether it trains a network (EIM's discriminator included).
    fn is_network(self) -> bool {
        matches!(self, Method::Eim | Method::Mdn | Method::Flow)
    }
}

/// The network learners' settings (and EIM's discriminator's).
#[derive(clap::Args, Debug, Default)]
#[command(next_help_heading = "Network learners (--method mdn, flow, eim)")]
struct NetArgs {
    /// Hidden layer widths, comma separated. Default: 64,64.
    #[arg(long, value_delimiter = ',', value_name = "WIDTHS")]
    hidden: Option<Vec<usize>>,
    /// Adam's step size. Default: 1e-3.
    #[arg(long)]
    learning_rate: Option<f64>,
    /// Epoch limit (mdn, flow). Default: 3000.
    #[arg(long)]
    epochs: Option<usize>,
    /// Samples per gradient step. Default: 64.
    #[arg(long)]
    batch_size: Option<usize>,
    /// Share of the data held out to stop early, in [0, 0.5] (mdn, flow); 0 trains every
    /// epoch. Default: 0.1.
    #[arg(long)]
    validation: Option<f64>,
    /// Epochs without a better validation loss before stopping (mdn, flow). Default: 300.
    #[arg(long)]
    patience: Option<usize>,
    /// Coupling layers of the flow. Default: 4.
    #[arg(long)]
    couplings: Option<usize>,
}

impl NetArgs {
    fn given(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        let flags = [
            ("--hidden", self.hidden.is_some()),
            ("--learning-rate", self.learning_rate.is_some()),
            ("--epochs", self.epochs.is_some()),
            ("--batch-size", self.batch_size.is_some()),
            ("--validation", self.validation.is_some()),
            ("--patience", self.patience.is_some()),
            ("--couplings", self.couplings.is_some()),
        ];
        for (flag, on) in flags {
            if on {
                v.push(flag);
            }
        }
        v
    }
}

#[derive(Clone, Copy, ValueEnum, Debug, PartialEq)]
enum InitArg {
    /// k-means++ clusters of the standardised [c, w].
    Kmeans,
    /// k-means++ clusters of the standardised [c, w], the best of ten seedings (the lowest
    /// within-cluster sum of squares).
    KmeansBest,
    /// The reference implementation's random start.
    Random,
    /// Restarts alternate k-means++ and random starts (k-means++ first).
    Mixed,
    /// Each component starts on the n_eff samples nearest a k-means++ seed.
    Local,
    /// k-means++ clusters of the standardised samples w alone.
    KmeansSamples,
    /// k-means++ clusters of the standardised [c, r], r the residuals of w from one linear fit
    /// to all the data: clusters that follow the ways of a task rather than the contexts.
    KmeansResiduals,
}

#[derive(Clone, Copy, ValueEnum, Debug, PartialEq)]
enum GatingArg {
    /// The paper's: each context Gaussian fitted to its component's curriculum.
    Curricula,
    /// Not in the paper: refitted after the fit to the demonstrations each expert explains
    /// (experts unchanged), so contexts outside every curriculum go to an expert that
    /// reproduced demonstrations near them.
    Responsibilities,
    /// Not in the paper, the default: refitted after the fit to the curriculum with a tenth of
    /// the responsibilities mixed in, so each Gaussian stays on its curriculum and reaches the
    /// demonstrations its expert explains outside it.
    Widened,
}

// The variants spell the CLI values (no-data-weights, ...), so they share the prefix.
#[allow(clippy::enum_variant_names)]
#[derive(Clone, Copy, ValueEnum, Debug, PartialEq)]
enum AblationArg {
    /// Every sample equally weighted for every component.
    NoDataWeights,
    /// No context components during training (the locality violation).
    NoContextComponents,
    /// Per-component entropy instead of responsibilities.
    NoResponsibilities,
}

#[derive(clap::Args, Debug)]
struct FitArgs {
    #[command(flatten)]
    data: inputs::DataArgs,
    #[command(flatten)]
    promp: inputs::ProMpArgs,
    /// Learner. The network learners (eim, mdn, flow) run on one thread unless
    /// RAYON_NUM_THREADS is set: their tensors are too small for more threads to pay.
    #[arg(long, value_enum, default_value = "mlcur")]
    method: Method,
    /// Number of components K (not for --method flow, which has none). Default: 2.
    #[arg(short = 'k', long)]
    components: Option<usize>,
    /// Minimum effective samples per component: a count (e.g. 100), a fraction of N (0.1) or a
    /// percentage (10%). ML-Cur with autotuned alpha. Default: 10%, and with -k 1 all of the
    /// data (one plain fit, every sample weighted equally).
    #[arg(long)]
    n_eff: Option<String>,
    /// Static entropy scale alpha instead of autotuning from --n-eff.
    #[arg(long)]
    alpha: Option<f64>,
    /// When K x n_eff exceeds N, lower n_eff to 0.9 N / K (reported) instead of failing.
    #[arg(long)]
    adjust_n_eff: bool,
    /// Iteration limit. Default: 50 (EIM: 100).
    #[arg(long)]
    max_iter: Option<usize>,
    /// Convergence tolerance on the objective's relative change.
    #[arg(long, default_value_t = 1e-6)]
    tol: f64,
    /// Restarts; the best objective is kept. They run in parallel where cores allow, with the
    /// same result for any thread count. Default: 1 (mlcur_train::DEFAULT_N_INIT): the default
    /// start already compares ten k-means++ seedings.
    #[arg(long)]
    n_init: Option<usize>,
    /// Initialisation. Default: kmeans-best.
    #[arg(long, value_enum)]
    init: Option<InitArg>,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Covariance floor added to every diagonal.
    #[arg(long, default_value_t = 1e-6)]
    reg_covar: f64,
    /// Ablations of ML-Cur (paper Table I), comma separated.
    #[arg(long, value_enum, value_delimiter = ',')]
    ablation: Vec<AblationArg>,
    /// What ML-Cur's context Gaussians (its gating) are fitted to. Default: widened (not the
    /// paper's; curricula is).
    #[arg(long, value_enum)]
    gating: Option<GatingArg>,
    /// L2 penalty of EM's softmax gating.
    #[arg(long, default_value_t = 1e-3)]
    gating_l2: f64,
    /// Do not store expert covariances (smaller firmware models; no sampling noise, no likelihood;
    /// their log-determinants stay, so --peak and the core's highest-peak rule still work).
    #[arg(long)]
    no_covariance: bool,
    /// Scalar type of the model file.
    #[arg(long, value_enum, default_value = "f64")]
    scalar: Scalar,
    /// Output model file.
    #[arg(long, short)]
    out: PathBuf,
    /// Also write the per-iteration trace as CSV.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Also write ML-Cur's final curriculum weights, N x K (.npy or .csv): how much each
    /// component weights each training sample (row i: sample i, in the data's order).
    #[arg(long, value_name = "FILE")]
    curricula: Option<PathBuf>,
    /// Print the summary as JSON (warnings still go to stderr).
    #[arg(long)]
    json: bool,
    /// Print nothing but warnings (to stderr) and errors: no progress bar, no summary.
    #[arg(long, short)]
    quiet: bool,
    #[command(flatten)]
    net: NetArgs,
}

impl FitArgs {
    /// K, or its default.
    fn k(&self) -> usize {
        self.components.unwrap_or(2)
    }

    /// The iteration limit, or its default.
    fn max_iter(&self) -> usize {
        self.max_iter.unwrap_or(50)
    }
}

#[derive(clap::Args, Debug)]
struct PredictArgs {
    /// Model file.
    #[arg(long)]
    model: PathBuf,
    /// Contexts: .npy (N x C), .npz (see --contexts-name) or .csv.
    #[arg(long)]
    contexts: PathBuf,
    /// Array name in an .npz.
    #[arg(long, default_value = "contexts")]
    contexts_name: String,
    /// Draw from the mixture instead of predicting the mode: a component from the gating,
    /// then weights from its Gaussian (needs the expert covariances: not a file written
    /// with --no-covariance).
    #[arg(long)]
    sample: bool,
    /// Predict the mean of the component with the highest peak, ln p(o|c) - 1/2 ln |S_o|,
    /// instead of the most likely one (needs the covariances or their log-determinants,
    /// which every model file of this version keeps; not a version-1 file without
    /// covariances).
    #[arg(long, conflicts_with = "sample")]
    peak: bool,
    /// Seed for --sample.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Play the predicted ProMP weights as trajectories, through mlcur-core's ProMP. --out is
    /// then an .npz with positions and velocities (N x T x D), times (T), component (N),
    /// gating (N x K) and weights (N x W).
    #[arg(long)]
    trajectory: bool,
    /// States per trajectory T, equally spaced from the start to the end of the movement.
    #[arg(long, default_value_t = 100, requires = "trajectory")]
    steps: usize,
    /// Movement duration in seconds (sets the velocities' time scale). Default: the
    /// duration stored in the model.
    #[arg(long, requires = "trajectory")]
    duration: Option<f64>,
    /// Output: .npy or .csv (the weights, N x W), or .npz (weights, component (N), gating
    /// (N x K); with --trajectory also the trajectories).
    #[arg(long, short)]
    out: PathBuf,
}

#[derive(Subcommand)]
enum Command {
    /// Train a model from demonstrations or samples and write a model file.
    Fit(Box<FitArgs>),
    /// Predict for contexts: the mode (most likely component's mean), the highest peak, or
    /// samples; as ProMP weights, or as trajectories with --trajectory.
    Predict(Box<PredictArgs>),
    /// Evaluate a model (or a k-NN baseline) on test samples, or on test demonstrations in
    /// weight and joint space.
    Eval {
        /// Model file (or --knn with --train).
        #[arg(long, required_unless_present = "knn")]
        model: Option<PathBuf>,
        /// Evaluate k-nearest neighbours on --train instead of a model.
        #[arg(long, requires = "train", conflicts_with = "demos")]
        knn: Option<usize>,
        /// Training set for --knn (.npz).
        #[arg(long)]
        train: Option<PathBuf>,
        /// Test set: .npz with contexts and samples.
        #[arg(long, required_unless_present = "demos", conflicts_with = "demos")]
        data: Option<PathBuf>,
        /// Test demonstrations (as `fit --demos` reads them), for a model over ProMP weights:
        /// projected onto the model's basis and scored in weight space, and played by
        /// mlcur-core's ProMP and scored in joint space (RMSE per joint, final position error).
        #[arg(long, value_name = "PATH")]
        demos: Option<PathBuf>,
        /// Name of the contexts array.
        #[arg(long, default_value = "contexts")]
        contexts_name: String,
        /// Name of the samples array.
        #[arg(long, default_value = "samples")]
        samples_name: String,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Show a model file's header, dimensions and components.
    Inspect {
        /// Model file.
        #[arg(required_unless_present = "model_flag", conflicts_with = "model_flag")]
        model: Option<PathBuf>,
        /// Model file, as a flag (as predict, eval and convert take it).
        #[arg(long = "model", id = "model_flag", value_name = "MODEL")]
        model_flag: Option<PathBuf>,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Rewrite a model file with another scalar type, or without expert covariances.
    Convert {
        /// Input model file.
        #[arg(long)]
        model: PathBuf,
        /// Output model file.
        #[arg(long, short)]
        out: PathBuf,
        /// Scalar type to write.
        #[arg(long, value_enum)]
        scalar: Scalar,
        /// Drop the expert covariances (their log-determinants stay, for the highest-peak rule).
        #[arg(long)]
        no_covariance: bool,
        /// Drop the stored log-determinants too: a format-version-1 file for firmware built
        /// before version 2 (no --peak on it then).
        #[arg(long, requires = "no_covariance")]
        no_log_det: bool,
    },
    /// Write a random valid model of a given shape (firmware sizing, format tests).
    Synth {
        /// Output model file.
        #[arg(long)]
        out: PathBuf,
        /// Components K.
        #[arg(long, default_value_t = 12)]
        components: usize,
        /// Context dimension C.
        #[arg(long, default_value_t = 4)]
        context: usize,
        /// Joints D.
        #[arg(long, default_value_t = 7)]
        joints: usize,
        /// Basis functions per joint B (0 for a vector model).
        #[arg(long, default_value_t = 20)]
        basis: usize,
        /// Store expert covariance factors.
        #[arg(long)]
        covariance: bool,
        /// Scalar type of the file.
        #[arg(long, value_enum, default_value = "f32")]
        scalar: Scalar,
        /// Seed of the random model.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Build the Panda-shaped synthetic model, decode it with the firmware's code path (f32,
    /// fixed sizes) and print the trajectory for one context.
    Demo {
        /// Also write the model file here (the demo itself needs no file).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Context (4 numbers in [0, 1]).
        #[arg(long, num_args = 4, default_values_t = [0.3, 0.6, 0.5, 0.4])]
        context: Vec<f32>,
        /// Number of trajectory steps to print.
        #[arg(long, default_value_t = 10)]
        steps: usize,
    },
}

/// Makes a network fit run on one thread unless the user chose a thread count. Its tensors
/// (a batch of 64 rows) are too small for candle's workers, which spin while they wait: one
/// thread is faster and gives the same bytes (BENCHMARKS.md, "Network crate").
fn one_thread_for_networks(command: &Command) {
    let network = matches!(command, Command::Fit(a) if a.method.is_network());
    let chosen =
        ["RAYON_NUM_THREADS", "CANDLE_NUM_THREADS"].iter().any(|v| std::env::var_os(v).is_some());
    if network && !chosen {
        // SAFETY: called first in `main`, before any thread exists that could read the
        // environment at the same time.
        #[allow(unsafe_code)]
        unsafe {
            std::env::set_var("RAYON_NUM_THREADS", "1");
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    one_thread_for_networks(&cli.command);
    mlcur_train::pipe::exit_quietly_on_broken_pipe();
    let limit = cli.max_memory.as_deref().map(mlcur_train::memory::parse_size).transpose();
    match limit
        .and_then(mlcur_train::memory::set_limit)
        .map_err(anyhow::Error::from)
        .and_then(|()| commands::run(cli.command))
    {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
