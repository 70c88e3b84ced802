//! `mlcur-sim`: runs the tasks' experiments.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Parser, Subcommand};
use mlcur_sim::core_model::{VectorModel, load_planar};
use mlcur_sim::evaluate::table;
use mlcur_sim::panda::fits::{self as panda_fits, PandaConfig};
use mlcur_sim::panda::playback::Execution;
use mlcur_sim::panda::run as panda_run;
use mlcur_sim::planar::experiment::{self, PlanarConfig};
use mlcur_sim::planar::plot::{self, ArmPanel};
use mlcur_train::{Ablation, write_atomically};

mod table_tennis;

use table_tennis::TableTennisArgs;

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
    /// How the start decides the optimum (the measurement behind the default start): ML-Cur
    /// and EM with K = 2 on the planar reacher, every start policy over shares of the three ways,
    /// data sizes and seeds; writes starts.json and starts.md.
    PlanarStarts {
        /// Folder for starts.json and starts.md.
        #[arg(long, default_value = "out/planar-starts")]
        out: PathBuf,
        /// Seeds 0..SEEDS per cell.
        #[arg(long, default_value_t = 10)]
        seeds: u64,
        /// Training set sizes, comma separated.
        #[arg(long, value_delimiter = ',', default_values_t = [300, 1780])]
        sizes: Vec<usize>,
        /// Only these start policies, by their labels (e.g. "default,random x10").
        #[arg(long, value_delimiter = ',')]
        only: Vec<String>,
        /// Only this method (ML-Cur or EM).
        #[arg(long)]
        method: Option<String>,
    },
    /// The Franka Panda obstacle task in MuJoCo: demonstrations, ProMP + ML-Cur / EM / k-NN,
    /// playback of the core's f32 trajectories, scores.
    Panda {
        /// Folder for data, models and results.json.
        #[arg(long, default_value = "out/panda")]
        out: PathBuf,
        /// Training demonstrations.
        #[arg(long, default_value_t = 228)]
        train: usize,
        /// Test contexts.
        #[arg(long, default_value_t = 50)]
        test: usize,
        /// Seed of data and fits.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Also copy the ML-Cur model file here (e.g. models/panda-obstacles.mlcur).
        #[arg(long)]
        ship: Option<PathBuf>,
        /// Also copy the model behind the firmware check (24 components) here (e.g.
        /// models/panda-obstacles-k24.mlcur).
        #[arg(long)]
        ship_checked: Option<PathBuf>,
        /// Also run this many seeds and summarise them (mean +- std) into results.json.
        #[arg(long)]
        compare: Option<usize>,
        /// Execute trajectories in the physics (PD tracking) instead of kinematic playback.
        #[arg(long)]
        physics: bool,
        /// Start both mixtures as the learners' default does (ten k-means++ starts) instead of
        /// the one k-means++ start the shipped models were trained from.
        #[arg(long, conflicts_with_all = ["ship", "ship_checked"])]
        default_start: bool,
    },
    /// Robot table tennis in MuJoCo (the paper's headline task): demonstrations that return the
    /// ball forehand and backhand, ProMP + ML-Cur / EM / k-NN, the core's f32 trajectories
    /// tracked in the physics; valid strike rate and landing error per method over seeds
    /// (the paper's Figs. 3 and 4 and Table I), pictures.
    TableTennis(TableTennisArgs),
    /// Figs. 3 and 4 of a table tennis run drawn again from its results.json (components.png,
    /// n-eff.png and their SVGs).
    TableTennisFigures {
        /// The run's results.json.
        #[arg(long)]
        results: PathBuf,
        /// Folder for the pictures.
        #[arg(long)]
        out: PathBuf,
    },
    /// The shipped table tennis model files (ML-Cur, K = 20 and 60, from the default run's
    /// demonstrations): writes table-tennis-k20.mlcur and table-tennis-k60.mlcur.
    TableTennisModels {
        /// Folder for the model files.
        #[arg(long, default_value = "models")]
        out: PathBuf,
    },
    /// The Panda's kinematics and collision hulls from the MuJoCo model, as a data-only Rust
    /// module for firmware (tests/firmware/src/panda.rs is this; the task's limits, obstacles and
    /// goal are mlcur_core::panda).
    PandaFirmware {
        /// The module file to write.
        #[arg(long)]
        rust: PathBuf,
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
    // Context Gaussians of ML-Cur with K and with 6 components, then with 6 under each of
    // the ablations (the paper's Fig. 6).
    let six = |ablation: Ablation| -> anyhow::Result<Box<dyn VectorModel>> {
        let cfg = PlanarConfig { components: 6, ablation, ..cfg.clone() };
        Ok(load_planar(&experiment::fit_ml_cur(&experiment::sample_set(&run.train), &cfg)?.bytes)?)
    };
    let one = |f: fn(&mut Ablation)| {
        let mut a = Ablation::default();
        f(&mut a);
        a
    };
    let ablated = [
        ("ML-Cur K=6", Ablation::default()),
        ("no data weights", one(|a| a.no_data_weights = true)),
        ("locality violation", one(|a| a.no_context_components = true)),
        ("without responsibilities", one(|a| a.no_responsibilities = true)),
    ]
    .into_iter()
    .map(|(name, a)| Ok((name.to_string(), six(a)?)))
    .collect::<anyhow::Result<Vec<_>>>()?;
    plot::context_gaussians(
        out,
        "contexts",
        &run.train,
        &[(format!("ML-Cur K={k}"), cur.as_ref()), (ablated[0].0.clone(), ablated[0].1.as_ref())],
    )?;
    let named: Vec<(String, &dyn VectorModel)> =
        ablated.iter().map(|(n, m)| (n.clone(), m.as_ref())).collect();
    plot::context_gaussians(out, "ablations", &run.train, &named)?;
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

fn planar_starts(
    out: &Path,
    seeds: u64,
    sizes: Vec<usize>,
    only: &[String],
    method: Option<String>,
) -> anyhow::Result<()> {
    use mlcur_sim::planar::starts::{self, StartsConfig};
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut cfg = StartsConfig { seeds, sizes, ..Default::default() };
    if !only.is_empty() {
        let known: Vec<String> = cfg.policies.iter().map(|p| p.label()).collect();
        if let Some(bad) = only.iter().find(|o| !known.contains(o)) {
            anyhow::bail!(
                "--only: no start policy '{bad}'; the policies are: {}",
                known.join(", ")
            );
        }
        cfg.policies.retain(|p| only.contains(&p.label()));
    }
    if let Some(m) = method {
        if !cfg.methods.contains(&m) {
            anyhow::bail!("--method: '{m}' is not one of {}", cfg.methods.join(", "));
        }
        cfg.methods = vec![m];
    }
    let t = std::time::Instant::now();
    let rows = starts::study(&cfg, &mut |shares, n, seed| {
        eprintln!("shares {shares:?} N = {n} seed {seed} done ({:.0} s)", t.elapsed().as_secs_f64())
    })?;
    let md = starts::markdown(&rows);
    print!("{md}");
    write(&out.join("starts.md"), md.as_bytes())?;
    write(&out.join("starts.json"), serde_json::to_string_pretty(&rows)?.as_bytes())?;
    println!("wrote {}", out.display());
    Ok(())
}

fn panda(
    out: &Path,
    cfg: &PandaConfig,
    ship: Option<&Path>,
    ship_checked: Option<&Path>,
    compare: Option<usize>,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let scene = panda_run::scene()?;
    let t = std::time::Instant::now();
    let run = panda_run::run(&scene, cfg)?;
    let demos = panda_fits::to_demonstrations(&run.train);
    let npz = |d: &[mlcur_train::Demonstration]| mlcur_train::data::demos_to_npz_bytes(d);
    write(&out.join("train-demos.npz"), &npz(&demos))?;
    write(&out.join("test-demos.npz"), &npz(&panda_fits::to_demonstrations(&run.test)))?;
    write(&out.join("ml-cur-k12.mlcur"), &run.ml_cur)?;
    write(&out.join("em-k12.mlcur"), &run.em)?;
    write(&out.join(format!("ml-cur-k{}.mlcur", panda_fits::K_CHECKED)), &run.ml_cur_checked)?;
    if let Some(path) = ship {
        write(path, &run.ml_cur)?;
    }
    if let Some(path) = ship_checked {
        write(path, &run.ml_cur_checked)?;
    }
    println!(
        "Franka Panda obstacle task (MuJoCo 3.17.0): {} training demonstrations, {} test contexts, seed {}, \
         ProMP reconstruction RMSE {:.4} rad, {:.1} s",
        cfg.n_train,
        cfg.n_test,
        cfg.seed,
        run.projection_rmse,
        t.elapsed().as_secs_f64()
    );
    let how = match cfg.execution {
        Execution::Kinematic => "played back kinematically",
        Execution::Tracked => "tracked by the position actuators in the physics",
    };
    println!("trajectories from the f32 model files through mlcur-core, {how} at {} Hz", cfg.rate);
    print!("{}", table(&run.rows, "m"));
    let mut json = serde_json::json!({ "config": {
        "n_train": cfg.n_train, "n_test": cfg.n_test, "seed": cfg.seed, "n_eff": cfg.n_eff,
        "components": panda_fits::K, "max_iter": cfg.max_iter, "rate_hz": cfg.rate },
        "projection_rmse": run.projection_rmse, "rows": run.rows });
    if let Some(seeds) = compare {
        let rows = panda_run::compare(&scene, cfg, seeds)?;
        println!("\nover {seeds} seeds (mean +- std):");
        let w = rows.iter().map(|r| r.method.len()).fold(16, usize::max);
        println!(
            "{:<w$} {:>20} {:>20} {:>34}",
            "method", "collision rate", "refused", "distance, collision-free (m)"
        );
        for r in &rows {
            println!(
                "{:<w$} {:>9.3} +- {:<7.3} {:>9.3} +- {:<7.3} {:>20.4} +- {:<7.4}",
                r.method,
                r.collision_rate[0],
                r.collision_rate[1],
                r.refusal_rate[0],
                r.refusal_rate[1],
                r.distance_collision_free[0],
                r.distance_collision_free[1]
            );
        }
        json["compare"] = serde_json::to_value(&rows)?;
    }
    write(&out.join("results.json"), serde_json::to_string_pretty(&json)?.as_bytes())?;
    println!("wrote {}", out.display());
    Ok(())
}

fn main() -> std::process::ExitCode {
    mlcur_train::pipe::exit_quietly_on_broken_pipe();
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
        Command::TableTennis(args) => table_tennis::table_tennis(&args),
        Command::TableTennisModels { out } => table_tennis::models(&out),
        Command::TableTennisFigures { results, out } => table_tennis::figures(&results, &out),
        Command::Panda {
            out,
            train,
            test,
            seed,
            ship,
            ship_checked,
            compare,
            physics,
            default_start,
        } => {
            let execution = if physics { Execution::Tracked } else { Execution::Kinematic };
            let mut cfg =
                PandaConfig { n_train: train, n_test: test, seed, execution, ..Default::default() };
            if default_start {
                cfg.start = None;
            }
            panda(&out, &cfg, ship.as_deref(), ship_checked.as_deref(), compare)
        }
        Command::PlanarStarts { out, seeds, sizes, only, method } => {
            planar_starts(&out, seeds, sizes, &only, method)
        }
        Command::PandaFirmware { rust } => panda_run::scene()
            .map_err(anyhow::Error::from)
            .and_then(|scene| Ok(mlcur_sim::panda::geometry::PandaGeometry::from_scene(&scene)?))
            .and_then(|g| write(&rust, g.firmware_source().as_bytes())),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
