//! `mlcur-sim`: runs the tasks' experiments.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Parser, Subcommand};
use mlcur_sim::core_model::{VectorModel, load_planar};
use mlcur_sim::evaluate::table;
use mlcur_sim::panda::fits::{self as panda_fits, PandaConfig};
use mlcur_sim::panda::playback::Execution;
use mlcur_sim::panda::plot as panda_plot;
use mlcur_sim::panda::run as panda_run;
use mlcur_sim::panda::seeds::{self as panda_seeds, SeedRow, SeedStore};
use mlcur_sim::planar::experiment::{self, PlanarConfig};
use mlcur_sim::planar::plot;
use mlcur_train::{Ablation, write_atomically};

mod progress;
mod table_tennis;

/// The trainer's allocator: the baselines allocate their tensors anew at every step, which
/// glibc's malloc serves from fresh, zeroed pages; the results are the same (BENCHMARKS.md,
/// "Network crate").
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
        /// Also run K in {1, 2, 4, 8} over this many seeds (mean +- std) into results.json.
        #[arg(long)]
        sweep: Option<usize>,
        /// Evaluate this model file (a vector model from the 2-D target to the 10 joint angles,
        /// e.g. from `mlcur-train fit --samples out/planar/train.npz`, any method, host models
        /// too) on the test targets instead of fitting EM and ML-Cur.
        #[arg(long, value_name = "FILE", conflicts_with = "sweep")]
        model: Option<PathBuf>,
        /// Also fit and score the paper's other baselines: EIM, MDN (both with K components)
        /// and the conditional flow (minutes rather than seconds).
        #[arg(long, conflicts_with_all = ["sweep", "model"])]
        baselines: bool,
        #[command(flatten)]
        output: Output,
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
        /// ML-Cur's n_eff instead of the default 10 % of N, comma separated to compare several
        /// (a count "30", a fraction "0.2" or a percentage "20%"); EM runs once.
        #[arg(long, value_delimiter = ',')]
        n_eff: Vec<String>,
        /// What ML-Cur's context Gaussians are fitted to ("curricula", the paper's,
        /// "responsibilities" or "widened", the learner's default), comma separated to compare
        /// several; EM runs once.
        #[arg(long, value_delimiter = ',')]
        gating: Vec<String>,
    },
    /// Fit time of EM and ML-Cur (default settings) against the data size and the component
    /// count, on planar-reacher data: fit-times.png and results.json.
    FitTimes {
        /// Folder for the picture and results.json.
        #[arg(long, default_value = "out/fit-times")]
        out: PathBuf,
        /// Training set sizes, comma separated.
        #[arg(long, value_delimiter = ',', default_values_t = [300, 890, 1780, 3560])]
        sizes: Vec<usize>,
        /// Component counts, comma separated.
        #[arg(short = 'k', long, value_delimiter = ',', default_values_t = [1, 2, 4, 8])]
        components: Vec<usize>,
        /// Seeds per cell.
        #[arg(long, default_value_t = 3)]
        seeds: usize,
        #[command(flatten)]
        output: Output,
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
        /// Also run this many seeds from --seed on and summarise them (mean +- std) into
        /// results.json. Each finished seed is kept in OUT/seeds, so an interrupted comparison
        /// resumes where it stopped (the same program and options reuse a kept seed).
        #[arg(long)]
        compare: Option<usize>,
        /// Execute trajectories in the physics (PD tracking) instead of kinematic playback.
        #[arg(long)]
        physics: bool,
        /// Fit both mixtures with the learners' defaults (the best of ten k-means++ clusterings,
        /// one start, and ML-Cur's widened gating) instead of the one k-means++ start and the
        /// paper's gating the shipped models were trained with.
        #[arg(long, conflicts_with_all = ["ship", "ship_checked"])]
        default_start: bool,
        /// Start both mixtures this way (kmeans, kmeans-best, random, mixed, local, kmeans-samples
        /// or kmeans-residuals): one start.
        #[arg(long, value_name = "INIT", value_parser = parse_init, conflicts_with_all = ["ship", "ship_checked"])]
        init: Option<mlcur_train::Init>,
        /// What ML-Cur's context Gaussians are fitted to: curricula (the paper's, as the
        /// shipped models), responsibilities or widened (the learner's default).
        #[arg(long, value_name = "GATING", value_parser = parse_gating, conflicts_with_all = ["ship", "ship_checked"])]
        gating: Option<mlcur_train::GatingFit>,
        /// Also run the firmware check at safety distances from 0 to 20 mm (safety.png, and
        /// "safety" in results.json).
        #[arg(long)]
        safety_sweep: bool,
        /// Evaluate this model file (a ProMP model from the 4-D context to 7 joints, e.g. from
        /// `mlcur-train fit --demos out/panda/train-demos.npz --sample-period 0.01`, any
        /// method, host models too) on the test contexts in MuJoCo instead of fitting the
        /// methods.
        #[arg(long, value_name = "FILE", conflicts_with_all = ["compare", "ship", "ship_checked", "default_start", "init", "gating", "safety_sweep"])]
        model: Option<PathBuf>,
        /// Also fit and play the paper's other baselines: EIM and MDN (12 components) and the
        /// conditional flow (minutes per seed).
        #[arg(long, conflicts_with = "model")]
        baselines: bool,
        #[command(flatten)]
        output: Output,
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

/// How a run reports: the text table, or the results as JSON, and the progress bar.
#[derive(Debug, Clone, Copy, clap::Args)]
struct Output {
    /// Print the results (configuration and table rows) as JSON on stdout; the text goes to
    /// stderr.
    #[arg(long)]
    json: bool,
    /// No progress bar.
    #[arg(long, short = 'q')]
    quiet: bool,
}

impl Output {
    /// A line of the text report: stdout, or stderr when stdout carries the JSON.
    fn say(&self, text: &str) {
        if self.json {
            eprint!("{text}");
        } else {
            print!("{text}");
        }
    }

    /// Writes `results` to `out`/results.json, and to stdout with `--json`.
    fn finish(&self, out: &Path, results: &serde_json::Value) -> anyhow::Result<()> {
        let text = serde_json::to_string_pretty(results)?;
        write(&out.join("results.json"), text.as_bytes())?;
        if self.json {
            println!("{text}");
        }
        self.say(&format!("wrote {}\n", out.display()));
        Ok(())
    }
}

fn write(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomically(path, bytes).with_context(|| format!("writing {}", path.display()))
}

fn planar(out: &Path, cfg: &PlanarConfig, sweep: Option<usize>, o: Output) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let run = experiment::run(cfg)?;
    write(&out.join("train.npz"), &experiment::sample_set(&run.train).to_npz_bytes())?;
    write(&out.join("test.npz"), &experiment::sample_set(&run.test).to_npz_bytes())?;
    let k = cfg.components;
    write(&out.join(format!("ml-cur-k{k}.mlcur")), &run.ml_cur.bytes)?;
    write(&out.join(format!("em-k{k}.mlcur")), &run.em.bytes)?;
    o.say(&format!(
        "planar reacher: {} training demonstrations, {} test targets, K = {k}, seed {}\n",
        cfg.n_train, cfg.n_test, cfg.seed
    ));
    o.say(&table(&run.rows, "links"));
    let em = load_planar(&run.em.bytes)?;
    let cur = load_planar(&run.ml_cur.bytes)?;
    plot::arms_of_run(out, &run, &[("EM", em.as_ref()), ("ML-Cur", cur.as_ref())], k)?;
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
    let mut json = serde_json::json!({ "config": planar_config(cfg), "rows": run.rows });
    if let Some(seeds) = sweep {
        const KS: [usize; 4] = [1, 2, 4, 8];
        let bar = progress::bar(o.quiet, (seeds * KS.len() * 2) as u64, "sweep");
        let rows = experiment::sweep(cfg, &KS, seeds, &|| bar.inc(1))?;
        bar.finish_and_clear();
        o.say(&format!("\nsweep over {seeds} seeds (mode predictions, mean +- std):\n"));
        o.say(&format!(
            "{:<8} {:>3} {:>18} {:>18} {:>20} {:>16}\n",
            "method", "K", "collision rate", "mean distance", "sample collisions", "fit (ms)"
        ));
        for r in &rows {
            o.say(&format!(
                "{:<8} {:>3} {:>8.3} +- {:<6.3} {:>8.3} +- {:<6.3} {:>10.3} +- {:<6.3} {:>7.1} +- {:<5.1}\n",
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
            ));
        }
        plot::sweep(out, &rows)?;
        json["sweep"] = serde_json::to_value(&rows)?;
    }
    o.finish(out, &json)
}

/// A model file's row name: its path and what it is.
fn model_name(path: &Path, model: &mlcur_train::nn::AnyModel) -> String {
    match model {
        mlcur_train::nn::AnyModel::Mixture(m) => {
            format!("{} (K={})", path.display(), m.components())
        }
        mlcur_train::nn::AnyModel::Host(h) => format!("{} ({})", path.display(), h.kind()),
    }
}

fn planar_config(cfg: &PlanarConfig) -> serde_json::Value {
    serde_json::json!({ "n_train": cfg.n_train, "n_test": cfg.n_test, "components": cfg.components,
        "seed": cfg.seed, "max_iter": cfg.max_iter, "n_eff_fraction": cfg.n_eff })
}

/// A user's model file in the planar task.
fn planar_file(out: &Path, cfg: &PlanarConfig, model: &Path, o: Output) -> anyhow::Result<()> {
    let loaded = mlcur_train::nn::AnyModel::load(model)
        .with_context(|| format!("reading the model {}", model.display()))?;
    let name = model_name(model, &loaded);
    let rows = experiment::evaluate_file(cfg, &name, loaded)
        .with_context(|| format!("evaluating {}", model.display()))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    o.say(&format!(
        "planar reacher: {} test targets of seed {} (1-NN on {} training demonstrations)\n",
        cfg.n_test, cfg.seed, cfg.n_train
    ));
    o.say(&table(&rows, "links"));
    let mut config = planar_config(cfg);
    config["model"] = model.display().to_string().into();
    o.finish(out, &serde_json::json!({ "config": config, "rows": rows }))
}

fn fit_times(
    out: &Path,
    sizes: &[usize],
    components: &[usize],
    seeds: usize,
    o: Output,
) -> anyhow::Result<()> {
    if sizes.is_empty() || components.is_empty() || seeds == 0 {
        anyhow::bail!("--sizes, --components and --seeds need at least one value each");
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let cpu = cpu_model();
    let bar = progress::bar(o.quiet, (sizes.len() * components.len() * 2 * seeds) as u64, "fits");
    let rows = experiment::fit_times(sizes, components, seeds, &|| bar.inc(1))?;
    bar.finish_and_clear();
    o.say(&format!(
        "fit time (s, mean +- std over {seeds} seeds) on {cpu}, {} threads\n",
        rayon::current_num_threads()
    ));
    o.say(&format!("{:<8} {:>6} {:>3} {:>20}\n", "method", "N", "K", "fit (s)"));
    for r in &rows {
        o.say(&format!(
            "{:<8} {:>6} {:>3} {:>10.3} +- {:<7.3}\n",
            r.method, r.n, r.components, r.seconds.mean, r.seconds.std
        ));
    }
    plot::fit_times(out, &rows, &cpu)?;
    let json = serde_json::json!({ "cpu": cpu, "threads": rayon::current_num_threads(),
        "seeds": seeds, "rows": rows });
    o.finish(out, &json)
}

/// The processor's model name, as `lscpu` prints it.
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown processor".into())
}

fn planar_starts(
    out: &Path,
    seeds: u64,
    sizes: Vec<usize>,
    only: &[String],
    method: Option<String>,
    n_eff: &[String],
    gating: &[String],
) -> anyhow::Result<()> {
    use mlcur_sim::planar::starts::{self, StartsConfig};
    use mlcur_train::{Alpha, EffectiveSamples, GatingFit, MlCurParams};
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
    if !n_eff.is_empty() {
        cfg.n_eff = Vec::new();
        for text in n_eff {
            let e: EffectiveSamples = text.parse().with_context(|| format!("--n-eff '{text}'"))?;
            // The learner's own validation, before minutes of fits.
            let p = MlCurParams { alpha: Alpha::Auto(e), ..MlCurParams::new(2) };
            p.check().with_context(|| format!("--n-eff '{text}'"))?;
            cfg.n_eff.push(Some((text.clone(), e)));
        }
    }
    if !gating.is_empty() {
        cfg.gatings = gating
            .iter()
            .map(|g| g.parse::<GatingFit>().with_context(|| format!("--gating '{g}'")))
            .collect::<anyhow::Result<_>>()?;
    }
    // Only once every argument is known good: a refused run leaves nothing behind.
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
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
    extra: PandaExtras,
    o: Output,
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
    o.say(&format!(
        "Franka Panda obstacle task (MuJoCo 3.17.0): {} training demonstrations, {} test contexts, seed {}, \
         ProMP reconstruction RMSE {:.4} rad, {:.1} s\n",
        cfg.n_train,
        cfg.n_test,
        cfg.seed,
        run.projection_rmse,
        t.elapsed().as_secs_f64()
    ));
    let how = match cfg.execution {
        Execution::Kinematic => "played back kinematically",
        Execution::Tracked => "tracked by the position actuators in the physics",
    };
    o.say(&format!(
        "trajectories from the f32 model files through mlcur-core, {how} at {} Hz\n",
        cfg.rate
    ));
    o.say(&table(&run.rows, "m"));
    panda_plot::scene_views(out, &scene, cfg, &run, 3)?;
    let mut json = serde_json::json!({ "config": panda_config(cfg),
        "projection_rmse": run.projection_rmse, "rows": run.rows });
    if extra.safety_sweep {
        const SAFETY_MM: [f64; 8] = [0.0, 0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0];
        let safeties = SAFETY_MM.map(|mm| 1e-3 * mm);
        let bar = progress::bar(o.quiet, 2 * safeties.len() as u64, "safety distances");
        let rows = panda_plot::safety_sweep(&scene, cfg, &run, &safeties, &|| bar.inc(1))?;
        bar.finish_and_clear();
        o.say("\nfirmware check against its safety distance (highest peak first):\n");
        o.say(&format!(
            "{:>3} {:>12} {:>8} {:>10} {:>14}\n",
            "K", "safety (mm)", "moved", "collided", "distance (m)"
        ));
        for r in &rows {
            o.say(&format!(
                "{:>3} {:>12.1} {:>8.3} {:>10.3} {:>14.4}\n",
                r.components,
                1e3 * r.safety,
                r.moved,
                r.collided,
                r.distance
            ));
        }
        panda_plot::safety(out, &rows, run.test.len())?;
        json["safety"] = serde_json::to_value(&rows)?;
    }
    if let Some(seeds) = extra.compare {
        // The run above is the first seed of the comparison: kept, it is not run twice.
        let store = SeedStore::new(&out.join("seeds"))?;
        store.save(cfg, &run.rows.iter().map(SeedRow::of).collect::<Vec<_>>())?;
        let bar = progress::bar(o.quiet, seeds as u64, "seeds");
        let reused = std::cell::Cell::new(0);
        let rows = panda_seeds::compare(&scene, cfg, seeds, Some(&store), &|kept| {
            reused.set(reused.get() + usize::from(kept));
            bar.inc(1);
        })?;
        bar.finish_and_clear();
        // The first seed is the run above, saved just now.
        let earlier = reused.get().saturating_sub(1);
        let kept = if earlier > 0 {
            format!("; {earlier} kept in {} by an earlier run", out.join("seeds").display())
        } else {
            String::new()
        };
        o.say(&format!("\nover {seeds} seeds (mean +- std{kept}):\n"));
        let w = rows.iter().map(|r| r.method.len()).fold(16, usize::max);
        o.say(&format!(
            "{:<w$} {:>20} {:>20} {:>34} {:>20}\n",
            "method", "collision rate", "refused", "distance, collision-free (m)", "fit (s)"
        ));
        for r in &rows {
            let fit = match r.fit_seconds {
                Some([m, s]) => format!("{m:>9.1} +- {s:<7.1}"),
                None => format!("{:>20}", "-"),
            };
            o.say(&format!(
                "{:<w$} {:>9.3} +- {:<7.3} {:>9.3} +- {:<7.3} {:>20.4} +- {:<7.4} {fit}\n",
                r.method,
                r.collision_rate[0],
                r.collision_rate[1],
                r.refusal_rate[0],
                r.refusal_rate[1],
                r.distance_collision_free[0],
                r.distance_collision_free[1]
            ));
        }
        json["compare"] = serde_json::to_value(&rows)?;
    }
    o.finish(out, &json)
}

/// The optional parts of a Panda run.
#[derive(Debug, Clone, Copy)]
struct PandaExtras {
    /// Seeds to summarise.
    compare: Option<usize>,
    /// The firmware check over safety distances.
    safety_sweep: bool,
}

fn panda_config(cfg: &PandaConfig) -> serde_json::Value {
    serde_json::json!({ "n_train": cfg.n_train, "n_test": cfg.n_test, "seed": cfg.seed,
        "n_eff": cfg.n_eff, "components": panda_fits::K, "max_iter": cfg.max_iter,
        "rate_hz": cfg.rate,
        // How both mixtures started; null for the learners' default.
        "start": cfg.start.map(|(init, n_init)| serde_json::json!({ "init": init, "n_init": n_init })),
        "gating": cfg.gating })
}

/// A user's model file in the Panda task.
fn panda_file(out: &Path, cfg: &PandaConfig, model: &Path, o: Output) -> anyhow::Result<()> {
    let loaded = mlcur_train::nn::AnyModel::load(model)
        .with_context(|| format!("reading the model {}", model.display()))?;
    let scene = panda_run::scene()?;
    let name = model_name(model, &loaded);
    let rows = panda_run::evaluate_file(&scene, cfg, &name, &loaded)
        .with_context(|| format!("evaluating {}", model.display()))?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    o.say(&format!(
        "Franka Panda obstacle task (MuJoCo 3.17.0): {} test contexts of seed {}, the model's \
         trajectories through mlcur-core at {} Hz\n",
        cfg.n_test, cfg.seed, cfg.rate
    ));
    o.say(&table(&rows, "m"));
    let mut config = panda_config(cfg);
    config["model"] = model.display().to_string().into();
    o.finish(out, &serde_json::json!({ "config": config, "rows": rows }))
}

/// Sends MuJoCo's messages (an unstable simulation, a full contact buffer) to stderr. Its own
/// handler prints them on stdout, where `--json` writes the results, and appends them to
/// MUJOCO_LOG.TXT in the working directory.
fn mujoco_messages_to_stderr() {
    fn to_stderr(message: &mujoco_rs::prelude::MjLogMessage) {
        use mujoco_rs::mujoco_c::mjtLogLevel::*;
        let level = match message.level() {
            mjLOG_DEBUG => return,
            mjLOG_INFO => "info",
            mjLOG_WARNING => "warning",
            mjLOG_ERROR => "error",
        };
        eprintln!("mlcur-sim: MuJoCo {level}: {}", message.subject());
    }
    // SAFETY: called first in `main`, before any thread exists that could use MuJoCo.
    #[allow(unsafe_code)]
    unsafe {
        // Installing the handler turns on every topic of MuJoCo's timing messages: the
        // configuration before it (MUJOCO_LOG_TOPICS, none by default) is put back.
        let config = mujoco_rs::prelude::log_config();
        mujoco_rs::logging::set_log_handler(to_stderr);
        mujoco_rs::prelude::set_log_config(config);
    }
}

/// A start kind by the name `mlcur-train fit --init` takes.
fn parse_init(s: &str) -> Result<mlcur_train::Init, mlcur_train::TrainError> {
    s.parse()
}

fn parse_gating(s: &str) -> Result<mlcur_train::GatingFit, mlcur_train::TrainError> {
    s.parse()
}

fn main() -> std::process::ExitCode {
    mujoco_messages_to_stderr();
    mlcur_train::pipe::exit_quietly_on_broken_pipe();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Planar { out, train, test, components, seed, sweep, model, baselines, output } => {
            let cfg = PlanarConfig {
                n_train: train,
                n_test: test,
                components,
                seed,
                baselines,
                ..Default::default()
            };
            match model {
                Some(model) => planar_file(&out, &cfg, &model, output),
                None => planar(&out, &cfg, sweep, output),
            }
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
            init,
            gating,
            safety_sweep,
            model,
            baselines,
            output,
        } => {
            let execution = if physics { Execution::Tracked } else { Execution::Kinematic };
            let mut cfg = PandaConfig {
                n_train: train,
                n_test: test,
                seed,
                execution,
                baselines,
                ..Default::default()
            };
            if default_start {
                cfg.start = None;
                cfg.gating = mlcur_train::DEFAULT_GATING;
            }
            if let Some(init) = init {
                cfg.start = Some((init, mlcur_train::DEFAULT_N_INIT));
            }
            if let Some(gating) = gating {
                cfg.gating = gating;
            }
            match model {
                Some(model) => panda_file(&out, &cfg, &model, output),
                None => {
                    let extra = PandaExtras { compare, safety_sweep };
                    panda(&out, &cfg, ship.as_deref(), ship_checked.as_deref(), extra, output)
                }
            }
        }
        Command::FitTimes { out, sizes, components, seeds, output } => {
            fit_times(&out, &sizes, &components, seeds, output)
        }
        Command::PlanarStarts { out, seeds, sizes, only, method, n_eff, gating } => {
            planar_starts(&out, seeds, sizes, &only, method, &n_eff, &gating)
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
