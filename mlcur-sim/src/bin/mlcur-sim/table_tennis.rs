//! `mlcur-sim table-tennis`: the run over seeds with a progress bar, its files and pictures.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use anyhow::Context;
use clap::Args;
use mlcur_sim::evaluate::Spread;
use mlcur_sim::kept::Kept;
use mlcur_sim::table_tennis::demonstrator::Stroke;
use mlcur_sim::table_tennis::playback::to_demonstrations;
use mlcur_sim::table_tennis::plot;
use mlcur_sim::table_tennis::run::{
    ABLATION_COMPONENTS, N_EFF_SWEEP_COMPONENTS, SeedRun, StrikeRow, Summary, TableTennisConfig,
    Tick, run_seed, shipped_models, summarise,
};
use mlcur_sim::table_tennis::scene::Scene;

use crate::write;

/// Options of `mlcur-sim table-tennis`; each one not given comes from the small default run
/// or, with `--full`, from the paper's.
#[derive(Debug, Args)]
pub struct TableTennisArgs {
    /// Folder for the demonstrations, the models, the pictures and results.json.
    #[arg(long, default_value = "out/table-tennis")]
    out: PathBuf,
    /// The paper's sizes and experiments: 5000 demonstrations, 500 test contexts,
    /// K in {1,2,6,10,20,30,60}, the n_eff sweep (K = 15) on 10 seeds, the ablations (K = 20),
    /// 20 seeds. Options given as well override it.
    #[arg(long)]
    full: bool,
    /// Training demonstrations, valid strikes kept [default: 300; --full: 5000].
    #[arg(long)]
    train: Option<usize>,
    /// Test contexts [default: 100; --full: 500].
    #[arg(long)]
    test: Option<usize>,
    /// Component counts of both mixtures, from 1, 2, 6, 10, 15, 20, 30, 60
    /// [default: 1,2,6; --full: 1,2,6,10,20,30,60].
    #[arg(short = 'k', long, value_delimiter = ',')]
    components: Option<Vec<usize>>,
    /// ML-Cur's minimum effective samples per component, as a share of N [default: 0.1].
    #[arg(long)]
    n_eff: Option<f64>,
    /// ML-Cur with K = 15 at these minimum effective sample counts (the paper's Fig. 4)
    /// [default: none; --full: 1,2,5,10,25,50,100,200,400].
    #[arg(long, value_delimiter = ',')]
    n_eff_sweep: Option<Vec<usize>>,
    /// ML-Cur with K = 20 and each of its three ablations (the paper's Table I) [--full: on].
    #[arg(long)]
    ablations: bool,
    /// Also the paper's other baselines: EIM and the MDN at every K, and the conditional
    /// flow (drawn in components.png as a level across K, having no components). Their fits
    /// take minutes, so every finished row is kept in OUT/seeds and reused by a rerun of the
    /// same program with the same sizes and seed.
    #[arg(long)]
    baselines: bool,
    /// Seeds to average [default: 1; --full: 20, with the n_eff sweep on the first 10].
    #[arg(long)]
    seeds: Option<usize>,
    /// The first seed (of the demonstrations, the test contexts and the fits).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// No progress bar.
    #[arg(long, short = 'q')]
    quiet: bool,
    /// Print the results (results.json: configuration, every seed's rows, their summary) as JSON
    /// on stdout; the text goes to stderr.
    #[arg(long)]
    json: bool,
}

impl TableTennisArgs {
    fn config(&self) -> TableTennisConfig {
        let base = if self.full { TableTennisConfig::full() } else { TableTennisConfig::default() };
        let seeds = self.seeds.unwrap_or(base.seeds);
        TableTennisConfig {
            n_train: self.train.unwrap_or(base.n_train),
            n_test: self.test.unwrap_or(base.n_test),
            components: self.components.clone().unwrap_or(base.components),
            n_eff: self.n_eff.unwrap_or(base.n_eff),
            n_eff_seeds: if self.n_eff_sweep.is_some() && !self.full {
                seeds
            } else {
                base.n_eff_seeds.min(seeds)
            },
            n_eff_sweep: self.n_eff_sweep.clone().unwrap_or(base.n_eff_sweep),
            ablations: self.ablations || base.ablations,
            baselines: self.baselines,
            seed: self.seed,
            seeds,
            ..base
        }
    }
}

/// Runs `mlcur-sim table-tennis`.
pub fn table_tennis(args: &TableTennisArgs) -> anyhow::Result<()> {
    let cfg = args.config();
    cfg.check()?;
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let scene = Scene::load()?;
    let started = std::time::Instant::now();
    let bar = crate::progress::bar(args.quiet, cfg.work(), "seed 1");
    let mut rows: Vec<Vec<StrikeRow>> = Vec::new();
    let mut demos = Vec::new();
    let mut first: Option<SeedRun> = None;
    let kept = Kept::new(&out.join("seeds"))?;
    let reused = AtomicUsize::new(0);
    for index in 0..cfg.seeds {
        bar.set_message(format!("seed {}/{}", index + 1, cfg.seeds));
        let run = run_seed(&scene, &cfg, index, cfg.baselines.then_some(&kept), &|t| match t {
            Tick::Demonstrations(n) => bar.inc(n as u64),
            Tick::Row => bar.inc(1),
            Tick::Reused => {
                reused.fetch_add(1, Ordering::Relaxed);
                bar.inc(1);
            }
        })?;
        // A seed that kept fewer demonstrations than asked leaves its share of the bar.
        bar.inc(cfg.n_train.saturating_sub(run.train.len()) as u64);
        let forehand = run.train.iter().filter(|d| d.stroke == Stroke::Forehand).count();
        demos.push(serde_json::json!({
            "seed": run.seed, "kept": run.train.len(), "forehand": forehand, "tried": run.tried,
            "seconds": run.demo_seconds }));
        rows.push(run.rows.clone());
        if first.is_none() {
            save_data(out, &cfg, &run)?;
            first = Some(run);
        }
        // After every seed, so a long run that stops keeps the seeds it finished.
        let seconds = started.elapsed().as_secs_f64();
        save_results(out, &cfg, &summarise(&rows), &rows, &demos, seconds)?;
    }
    bar.finish_and_clear();
    let Some(first) = first else { anyhow::bail!("no seed ran") };
    let summary = summarise(&rows);
    let text = summary_text(&cfg, &first, &summary, started.elapsed().as_secs_f64());
    plot::all(out, &scene, &cfg, &first, &summary)?;
    let text = match reused.into_inner() {
        0 => format!("{text}wrote {}\n", out.display()),
        n => format!(
            "{text}{n} baseline rows kept in {} by an earlier run; wrote {}\n",
            kept.dir().display(),
            out.display()
        ),
    };
    if args.json {
        eprint!("{text}");
        let results = out.join("results.json");
        let json = std::fs::read_to_string(&results)
            .with_context(|| format!("reading {}", results.display()))?;
        println!("{json}");
    } else {
        print!("{text}");
    }
    Ok(())
}

fn summary_text(
    cfg: &TableTennisConfig,
    first: &SeedRun,
    summary: &[Summary],
    seconds: f64,
) -> String {
    use std::fmt::Write;
    let mut out = String::new();
    let forehand = first.train.iter().filter(|d| d.stroke == Stroke::Forehand).count();
    let _ = writeln!(
        out,
        "seed {}: {} demonstrations ({forehand} forehand, {} backhand) from {} candidate contexts in {:.1} s on {} threads",
        first.seed,
        first.train.len(),
        first.train.len() - forehand,
        first.tried,
        first.demo_seconds,
        rayon::current_num_threads()
    );
    let _ = writeln!(
        out,
        "{} seeds, {} test contexts each, {:.0} s; mean +- std over the seeds:",
        cfg.seeds, cfg.n_test, seconds
    );
    let _ = writeln!(out, "{:44} {:>6} {:>16} {:>18}", "method", "seeds", "valid", "distance (m)");
    for s in summary {
        let _ = writeln!(
            out,
            "{:44} {:>6} {:>7.3} +- {:<6.3} {:>8.3} +- {:<6.3}",
            s.method, s.seeds, s.valid_rate.mean, s.valid_rate.std, s.distance.mean, s.distance.std
        );
    }
    out
}

/// The first seed's demonstrations and ML-Cur models of the K sweep.
fn save_data(out: &Path, cfg: &TableTennisConfig, first: &SeedRun) -> anyhow::Result<()> {
    let npz = mlcur_train::data::demos_to_npz_bytes(&to_demonstrations(&first.train));
    write(&out.join("train-demos.npz"), &npz)?;
    for (method, bytes) in &first.models {
        let k = method.components();
        if method.family() == "ML-Cur" && method.in_component_sweep() && cfg.components.contains(&k)
        {
            write(&out.join(format!("ml-cur-k{k}.mlcur")), bytes)?;
        }
    }
    Ok(())
}

/// results.json: the configuration, every seed's rows and their summary.
fn save_results(
    out: &Path,
    cfg: &TableTennisConfig,
    summary: &[Summary],
    rows: &[Vec<StrikeRow>],
    demos: &[serde_json::Value],
    seconds: f64,
) -> anyhow::Result<()> {
    let results = serde_json::json!({
        "config": { "train": cfg.n_train, "test": cfg.n_test, "components": cfg.components,
                    "n_eff": cfg.n_eff, "n_eff_sweep": cfg.n_eff_sweep,
                    "n_eff_sweep_components": N_EFF_SWEEP_COMPONENTS,
                    "n_eff_seeds": cfg.n_eff_seeds, "ablations": cfg.ablations,
                    "ablation_components": ABLATION_COMPONENTS, "max_iter": cfg.max_iter,
                    "seed": cfg.seed, "seeds": cfg.seeds },
        "threads": rayon::current_num_threads(),
        "demonstrations": demos,
        "summary": summary,
        "rows": rows,
        "seconds": seconds,
    });
    write(&out.join("results.json"), serde_json::to_string_pretty(&results)?.as_bytes())
}

/// Runs `mlcur-sim table-tennis-models`.
pub fn models(out: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    for (k, bytes) in shipped_models(&Scene::load()?)? {
        let path = out.join(format!("table-tennis-k{k}.mlcur"));
        write(&path, &bytes)?;
        println!("wrote {} ({} bytes)", path.display(), bytes.len());
    }
    Ok(())
}

/// Runs `mlcur-sim table-tennis-figures`: Figs. 3 and 4 again from a run's results.json.
pub fn figures(results: &Path, out: &Path) -> anyhow::Result<()> {
    let text = std::fs::read_to_string(results)
        .with_context(|| format!("reading {}", results.display()))?;
    let json: serde_json::Value = serde_json::from_str(&text)
        .with_context(|| format!("{} is not JSON", results.display()))?;
    let bad = || {
        anyhow::anyhow!("{} is not the results.json of `mlcur-sim table-tennis`", results.display())
    };
    let config = json.get("config").ok_or_else(bad)?;
    let counts = |key: &str| -> Option<Vec<usize>> {
        config.get(key)?.as_array()?.iter().map(|v| v.as_u64().map(|n| n as usize)).collect()
    };
    let cfg = TableTennisConfig {
        n_train: config.get("train").and_then(|v| v.as_u64()).ok_or_else(bad)? as usize,
        components: counts("components").ok_or_else(bad)?,
        n_eff_sweep: counts("n_eff_sweep").unwrap_or_default(),
        ..TableTennisConfig::default()
    };
    // NaN is written as null.
    let spread = |v: Option<&serde_json::Value>| -> Option<Spread> {
        let v = v?;
        let get = |k: &str| v.get(k).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
        Some(Spread { mean: get("mean"), std: get("std") })
    };
    let nan = Spread { mean: f64::NAN, std: f64::NAN };
    let summary: Vec<Summary> = json
        .get("summary")
        .and_then(|s| s.as_array())
        .ok_or_else(bad)?
        .iter()
        .map(|s| {
            let text = |k: &str| s.get(k).and_then(|v| v.as_str()).map(str::to_string);
            Some(Summary {
                method: text("method")?,
                family: text("family")?,
                components: s.get("components")?.as_u64()? as usize,
                seeds: s.get("seeds")?.as_u64()? as usize,
                valid_rate: spread(s.get("valid_rate")).unwrap_or(nan),
                distance: spread(s.get("distance")).unwrap_or(nan),
                n_eff: spread(s.get("n_eff")).filter(|v| v.mean.is_finite()),
                fit_seconds: spread(s.get("fit_seconds")).filter(|v| v.mean.is_finite()),
            })
        })
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    plot::figures(out, &cfg, &summary)?;
    println!("wrote {}", out.display());
    Ok(())
}
