//! `mlcur-sim`: runs the tasks' experiments.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Parser, Subcommand};
use mlcur_sim::core_model::load_planar;
use mlcur_sim::evaluate::table;
use mlcur_sim::planar::experiment::{self, PlanarConfig};
use mlcur_sim::planar::plot::{self, ArmPanel};
use mlcur_train::write_atomically;

#[derive(Parser)]
#[command(name = "mlcur-sim", version, about = "Tasks and verification for mlcur models")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The planar reacher (paper Fig. 2): data, EM and ML-Cur fits, scores, pictures.
    Planar {
        /// Folder for data, models, pictures and results.json.
        #[arg(long, default_value = "out/planar")]
        out: PathBuf,
        /// Training demonstrations.
        #[arg(long, default_value_t = 1780)]
        train: usize,
        /// Test targets.
        #[arg(long, default_value_t = 200)]
        test: usize,
        /// Components of both mixtures.
        #[arg(long, short = 'k', default_value_t = 2)]
        components: usize,
        /// Seed of data and fits.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Also run K in {1, 2, 4, 8} over this many seeds (mean +- std) into sweep.json.
        #[arg(long)]
        sweep: Option<usize>,
    },
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomically(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn planar(out: &Path, cfg: &PlanarConfig, sweep: Option<usize>) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let run = experiment::run(cfg)?;
    write(&out.join("train.npz"), &experiment::sample_set(&run.train).to_npz_bytes())?;
    write(&out.join("test.npz"), &experiment::sample_set(&run.test).to_npz_bytes())?;
    let k = cfg.components;
    write(&out.join(format!("ml-cur-k{k}.mlcur")), &run.ml_cur.bytes)?;
    write(&out.join(format!("em-k{k}.mlcur")), &run.em.bytes)?;
    println!(
        "planar reacher: {} training demonstrations, {} test targets, K = {k}, seed {}",
        cfg.n_train, cfg.n_test, cfg.seed
    );
    print!("{}", table(&run.rows, "links"));
    // Pictures: 24 training demonstrations, then both models on 24 test targets.
    let shown = 24.min(run.test.targets.len());
    let demo_panel = ArmPanel {
        arms: (0..shown.min(run.train.targets.len()))
            .map(|i| (run.train.targets[i], run.train.configurations[i].to_vec()))
            .collect(),
    };
    let em = load_planar(&run.em.bytes)?;
    let cur = load_planar(&run.ml_cur.bytes)?;
    let panel = |m: &dyn mlcur_sim::core_model::VectorModel| ArmPanel {
        arms: (0..shown)
            .map(|i| {
                let t = run.test.targets[i];
                (t, m.predict(&t).unwrap_or_else(|_| vec![f64::NAN; 10]))
            })
            .collect(),
    };
    plot::arms(out, "arms", &[demo_panel, panel(em.as_ref()), panel(cur.as_ref())])?;
    // Context Gaussians of ML-Cur with K and with 6 components (the paper's Fig. 6 uses 6).
    let six = experiment::fit_ml_cur(
        &experiment::sample_set(&run.train),
        &PlanarConfig { components: 6, ..cfg.clone() },
    )?;
    let six = load_planar(&six.bytes)?;
    plot::context_gaussians(out, "contexts", &run.train, &[cur.as_ref(), six.as_ref()])?;
    let mut json = serde_json::json!({ "config": {
        "n_train": cfg.n_train, "n_test": cfg.n_test, "components": k, "seed": cfg.seed,
        "max_iter": cfg.max_iter, "n_eff_fraction": cfg.n_eff }, "rows": run.rows });
    if let Some(seeds) = sweep {
        let rows = experiment::sweep(cfg, &[1, 2, 4, 8], seeds)?;
        println!("\nsweep over {seeds} seeds (mode predictions, mean +- std):");
        println!(
            "{:<8} {:>3} {:>18} {:>18} {:>20} {:>16}",
            "method", "K", "collision rate", "mean distance", "sample collisions", "fit (ms)"
        );
        for r in &rows {
            println!(
                "{:<8} {:>3} {:>8.3} +- {:<6.3} {:>8.3} +- {:<6.3} {:>10.3} +- {:<6.3} {:>7.1} +- {:<5.1}",
                r.method,
                r.components,
                r.collision_rate.mean,
                r.collision_rate.std,
                r.mean_distance.mean,
                r.mean_distance.std,
                r.sample_collision_rate.mean,
                r.sample_collision_rate.std,
                1e3 * r.fit_seconds.mean,
                1e3 * r.fit_seconds.std
            );
        }
        json["sweep"] = serde_json::to_value(&rows)?;
    }
    write(&out.join("results.json"), serde_json::to_string_pretty(&json)?.as_bytes())?;
    println!("wrote {}", out.display());
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Planar { out, train, test, components, seed, sweep } => {
            let cfg = PlanarConfig {
                n_train: train,
                n_test: test,
                components,
                seed,
                ..Default::default()
            };
            planar(&out, &cfg, sweep)
        }
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
