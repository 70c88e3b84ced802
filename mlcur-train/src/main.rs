//! The `mlcur-train` command line.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use mlcur_core::ScalarType;
use mlcur_train::MixtureModel;
use mlcur_train::synthetic::{Shape, random_model};

/// The model shape of the Franka Panda obstacle task, as firmware instantiates it.
type PandaModel = mlcur_core::ProMpModel<f32, 12, 4, 5, 7, 20, 140, 0>;

#[derive(Parser)]
#[command(name = "mlcur-train", version, about = "Train ML-Cur models and write model files")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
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

#[derive(Subcommand)]
enum Command {
    /// Write a random valid model of a given shape (for firmware sizing and format tests).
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
    /// Build the Panda-shaped model file, decode it with the firmware's code path (f32, fixed
    /// sizes) and print the trajectory for one context.
    Demo {
        /// Where to write the model file.
        #[arg(long, default_value = "models/panda-synthetic-f32.mlcur")]
        out: PathBuf,
        /// Context (4 numbers in [0, 1]).
        #[arg(long, num_args = 4, default_values_t = [0.3, 0.6, 0.5, 0.4])]
        context: Vec<f32>,
        /// Number of trajectory steps to print.
        #[arg(long, default_value_t = 10)]
        steps: usize,
    },
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Synth { out, components, context, joints, basis, covariance, scalar, seed } => {
            let shape = Shape { components, context, joints, basis, covariance };
            let model = random_model(shape, seed);
            model.save(&out, scalar.into())?;
            println!("wrote {} ({} bytes)", out.display(), std::fs::metadata(&out)?.len());
        }
        Command::Demo { out, context, steps } => demo(&out, &context, steps)?,
    }
    Ok(())
}

fn demo(out: &std::path::Path, context: &[f32], steps: usize) -> Result<()> {
    let model: MixtureModel = random_model(Shape::PANDA, 0);
    model.save(out, ScalarType::F32)?;
    let bytes = std::fs::read(out).with_context(|| format!("reading {}", out.display()))?;
    println!("wrote {} ({} bytes, K=12 C=4 D=7 B=20, f32)", out.display(), bytes.len());

    let mut m = Box::new(PandaModel::zeroed());
    m.decode_into(&bytes).context("decoding with mlcur-core")?;
    let ctx: [f32; 4] = context.try_into().context("the context has 4 entries")?;
    let mut gating = [0.0f32; 12];
    let best = m.mixture().gating(&ctx, &mut gating).map_err(anyhow::Error::msg)?;
    println!("context {ctx:?}: component {best} (p = {:.3})", gating[best]);
    let steps = steps.max(1);
    let (mut q, mut qd) = (vec![[0.0f32; 7]; steps], vec![[0.0f32; 7]; steps]);
    m.trajectory(&ctx, None, &mut q, &mut qd).map_err(anyhow::Error::msg)?;
    let duration = m.promp().duration().unwrap_or(1.0);
    println!("{:>6}  {:>55}  {:>55}", "t [s]", "joint positions [rad]", "joint velocities [rad/s]");
    for (t, (p, v)) in q.iter().zip(&qd).enumerate() {
        let time = duration * mlcur_core::promp::phase_of_step::<f32>(t, steps);
        let fmt = |x: &[f32; 7]| x.iter().map(|a| format!("{a:7.3}")).collect::<Vec<_>>().join(" ");
        println!("{time:6.2}  {}  {}", fmt(p), fmt(v));
    }
    Ok(())
}
