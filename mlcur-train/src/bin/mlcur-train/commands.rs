//! What each subcommand does.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::Mat;
use indicatif::{ProgressBar, ProgressStyle};
use mlcur_core::{ModelSource, ScalarType};
use mlcur_train::output::{Outputs, check_target, same_target};
use mlcur_train::synthetic::{Shape, random_model};
use mlcur_train::{
    Ablation, Alpha, CommonParams, EffectiveSamples, EmParams, FitReport, GatingModel, Init,
    MixtureModel, MlCurParams, Overcommit, SampleSet, em, knn::Knn, mlcur,
};
use rand::SeedableRng;

use crate::{AblationArg, Command, FitArgs, InitArg, Method, inputs};

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Fit(args) => fit(&args),
        Command::Predict { model, contexts, contexts_name, sample, peak, seed, out } => {
            let rule = match (sample, peak) {
                (true, _) => Rule::Sample,
                (false, true) => Rule::Peak,
                (false, false) => Rule::Mode,
            };
            predict(&model, &contexts, &contexts_name, rule, seed, &out)
        }
        Command::Eval { model, knn, train, data, contexts_name, samples_name, json } => {
            for (flag, path) in [("--data", Some(&data)), ("--train", train.as_ref())] {
                if let Some(p) = path.filter(|p| p.extension().is_none_or(|e| e != "npz")) {
                    bail!(
                        "{}: {flag} takes an .npz archive with '{contexts_name}' and \
                         '{samples_name}' arrays (numpy: np.savez(path, contexts=C, samples=W))",
                        p.display()
                    );
                }
            }
            let test = SampleSet::from_file(&data, &contexts_name, &samples_name)?;
            eval(
                model.as_deref(),
                knn,
                train.as_deref(),
                &test,
                &contexts_name,
                &samples_name,
                json,
            )
        }
        Command::Inspect { model } => inspect(&model),
        Command::Convert { model, out, scalar, no_covariance, no_log_det } => {
            check_target(&out).with_context(|| format!("--out {}", out.display()))?;
            let mut m = MixtureModel::load(&model)?;
            if no_covariance {
                m = m.without_covariance();
            }
            if no_log_det {
                m = m.without_log_det();
            }
            m.save(&out, scalar.into())?;
            println!("wrote {} ({} bytes)", out.display(), std::fs::metadata(&out)?.len());
            Ok(())
        }
        Command::Synth { out, components, context, joints, basis, covariance, scalar, seed } => {
            check_target(&out).with_context(|| format!("--out {}", out.display()))?;
            let w = (joints as u64).checked_mul(basis.max(1) as u64);
            let values = w.and_then(|w| {
                let cov = if covariance { w.checked_mul(w)? } else { 0 };
                (components as u64)
                    .checked_mul(w.checked_mul(context as u64 + 1)?.checked_add(cov)?)
            });
            mlcur_train::memory::check(
                || {
                    format!(
                        "a synthetic model of K = {components}, C = {context}, D = {joints}, B = {basis}"
                    )
                },
                values.and_then(|v| v.checked_mul(4)).and_then(mlcur_train::memory::f64s),
            )?;
            let model =
                random_model(Shape { components, context, joints, basis, covariance }, seed);
            model.save(&out, scalar.into())?;
            println!("wrote {} ({} bytes)", out.display(), std::fs::metadata(&out)?.len());
            Ok(())
        }
        Command::Demo { out, context, steps } => demo(out.as_deref(), &context, steps),
    }
}

/// "100" is a count, "0.1" a fraction, "10%" a percentage.
fn parse_n_eff(s: &str) -> Result<EffectiveSamples> {
    let bad = || {
        anyhow::anyhow!("--n-eff '{s}': give a count (100), a fraction (0.1) or a percentage (10%)")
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
        bail!("--n-eff {v}: a fraction must be in (0, 1]; write a count without a decimal point");
    }
    Ok(EffectiveSamples::Fraction(v))
}

fn fit(a: &FitArgs) -> Result<()> {
    let started = Instant::now();
    if a.trace.as_ref().is_some_and(|t| same_target(t, &a.out)) {
        bail!("--trace and --out name the same file, {}: give the trace its own", a.out.display());
    }
    // Before the work: a path that cannot be written fails now, not after the fit.
    for (flag, path) in [("--out", Some(&a.out)), ("--trace", a.trace.as_ref())] {
        if let Some(p) = path {
            check_target(p).with_context(|| format!("{flag} {}", p.display()))?;
        }
    }
    if a.data.demos.is_some() {
        a.promp.check(a.scalar.into())?;
    }
    let loaded = a.data.load(&a.promp)?;
    if let Some(p) = &loaded.projection {
        p.settings.check(a.scalar.into())?;
    }
    let set = &loaded.set;
    let defaults = MlCurParams::new(a.components).common;
    let init = match a.init {
        Some(InitArg::Kmeans) => Init::KMeansPlusPlus,
        Some(InitArg::Random) => Init::Random,
        Some(InitArg::Mixed) => Init::Mixed,
        Some(InitArg::Local) => Init::Local,
        Some(InitArg::KmeansSamples) => Init::KMeansSamples,
        None => defaults.init,
    };
    let n_init = a.n_init.unwrap_or(defaults.n_init);
    let bar = if a.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(a.max_iter.saturating_mul(n_init) as u64)
    };
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} {msg} [{bar:30}] {pos}/{len} iterations ({elapsed})",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    // Restarts run in parallel, so the bar counts iterations done over all of them.
    let observe = |restart: usize, it: &mlcur_train::Iteration| {
        bar.inc(1);
        bar.set_message(format!("restart {} objective {:.4}", restart + 1, it.objective));
    };
    let common = CommonParams {
        n_components: a.components,
        max_iter: a.max_iter,
        tol: a.tol,
        n_init,
        init,
        seed: a.seed,
        reg_covar: a.reg_covar,
        store_covariance: !a.no_covariance,
    };
    let (mut model, report) = match a.method {
        Method::Mlcur => {
            let defaults = MlCurParams::new(a.components);
            let alpha = match (a.alpha, &a.n_eff) {
                (Some(_), Some(_)) => {
                    bail!("--alpha sets a static alpha and --n-eff tunes it: give one")
                }
                (Some(v), None) => Alpha::Static(v),
                (None, Some(n_eff)) => Alpha::Auto(parse_n_eff(n_eff)?),
                (None, None) => defaults.alpha,
            };
            let ablation = Ablation {
                no_data_weights: a.ablation.contains(&AblationArg::NoDataWeights),
                no_context_components: a.ablation.contains(&AblationArg::NoContextComponents),
                no_responsibilities: a.ablation.contains(&AblationArg::NoResponsibilities),
            };
            let params = MlCurParams { common, ..MlCurParams::new(a.components) }
                .alpha(alpha)
                .overcommit(if a.adjust_n_eff { Overcommit::Adjust } else { Overcommit::Error })
                .ablation(ablation)
                .check()?;
            let fit = mlcur::fit_observed(set, &params, &observe)?;
            (fit.model, fit.report)
        }
        Method::Em => {
            if !a.ablation.is_empty() || a.alpha.is_some() || a.n_eff.is_some() || a.adjust_n_eff {
                bail!(
                    "--ablation, --alpha, --n-eff and --adjust-n-eff are ML-Cur options; drop them for --method em"
                );
            }
            let params = EmParams { common, ..EmParams::new(a.components) }
                .gating_l2(a.gating_l2)
                .check()?;
            let fit = em::fit_observed(set, &params, &observe)?;
            (fit.model, fit.report)
        }
    };
    bar.finish_and_clear();
    if let Some(p) = &loaded.projection {
        model.promp = Some(p.settings.clone());
    }
    // Every output is written and synced before any is put in place: all of them, or none.
    let bytes = model.to_bytes(a.scalar.into())?;
    let mut outputs = Outputs::new();
    outputs.stage(&a.out, &bytes)?;
    if let Some(path) = &a.trace {
        outputs.stage(path, report.trace_csv().as_bytes())?;
    }
    outputs.commit()?;
    if a.quiet {
        for w in &report.warnings {
            eprintln!("warning: {w}");
        }
        return Ok(());
    }
    summary(a, &loaded, &report, started.elapsed().as_secs_f64())
}

fn summary(a: &FitArgs, loaded: &inputs::Loaded, r: &FitReport, secs: f64) -> Result<()> {
    let set = &loaded.set;
    println!(
        "data       {} ({} samples, context {}, output {})",
        loaded.source,
        set.len(),
        set.context_dim(),
        set.sample_dim()
    );
    if let Some(pairing) = &loaded.pairing {
        println!("pairing    {pairing}");
    }
    if let Some(p) = &loaded.projection {
        println!(
            "promp      {} joints x {} basis functions, reconstruction RMSE {:.3e} (max |error| {:.3e}){}",
            p.settings.joints,
            p.settings.centres.len(),
            p.rmse_overall(),
            p.max_error,
            p.settings.duration.map(|d| format!(", mean duration {d:.3} s")).unwrap_or_default()
        );
    }
    let kind = |i: Init| match i {
        Init::KMeansPlusPlus => "k-means++",
        Init::Random => "random",
        Init::Mixed => "mixed",
        Init::Local => "local",
        Init::KMeansSamples => "k-means++ on w",
    };
    let starts: Vec<&str> = r.init_kinds.iter().map(|&i| kind(i)).collect();
    let count = |k: &str| starts.iter().filter(|s| **s == k).count();
    let kinds: Vec<String> = ["k-means++", "random", "local", "k-means++ on w"]
        .iter()
        .filter(|k| count(k) > 0)
        .map(|k| format!("{} {k}", count(k)))
        .collect();
    println!(
        "method     {:?}, K = {}, seed {}, {} restart(s) ({}), kept #{} ({} start)",
        a.method,
        a.components,
        r.seed,
        r.init_objectives.len(),
        kinds.join(", "),
        r.best_init + 1,
        starts.get(r.best_init).copied().unwrap_or("?")
    );
    println!(
        "fit        {} iterations, {}, objective {:.6}, train mean log-likelihood {:.4}, {:.2} s",
        r.n_iter,
        if r.converged { "converged" } else { "NOT converged (raise --max-iter or --tol)" },
        r.objective(),
        r.trace.last().map_or(f64::NAN, |t| t.avg_log_likelihood),
        secs
    );
    if a.method == Method::Mlcur {
        println!(
            "note       ML-Cur fits each expert to its own curriculum and ignores the rest on purpose, so \
             samples outside every curriculum get a very low likelihood and drag the mean down \
             (to -1e8 and below when n_eff < W): judge the model by its prediction error (eval) or \
             the task, not this number"
        );
    }
    let n = set.len();
    if let Some(n_eff) = r.n_eff {
        if n_eff >= n as f64 {
            println!(
                "n_eff      {n_eff:.1} = N: every sample weighted equally, one plain fit over all the data{}",
                if a.n_eff.is_none() {
                    " (the default for K = 1; give --n-eff to let it ignore data)"
                } else {
                    ""
                }
            );
        } else {
            println!("n_eff      {n_eff:.1} per component (of N = {n})");
        }
    }
    if let Some(t) = r.trace.last() {
        for (o, e) in t.effective_samples.iter().enumerate() {
            let bound = if t.alpha_at_bound.get(o) == Some(&true) { " (upper bound)" } else { "" };
            let alpha =
                t.alpha.get(o).map(|a| format!(", alpha {a:.4e}{bound}")).unwrap_or_default();
            println!("  component {o:>2}: effective samples {e:8.1} of {n}{alpha}");
        }
    }
    for w in &r.warnings {
        println!("warning    {w}");
    }
    println!(
        "wrote      {} ({} bytes, {:?})",
        a.out.display(),
        std::fs::metadata(&a.out)?.len(),
        a.scalar
    );
    Ok(())
}

/// What `predict` writes per context.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rule {
    Mode,
    Peak,
    Sample,
}

fn predict(
    model: &Path,
    contexts: &Path,
    name: &str,
    rule: Rule,
    seed: u64,
    out: &Path,
) -> Result<()> {
    check_target(out).with_context(|| format!("--out {}", out.display()))?;
    let m = MixtureModel::load(model)?;
    if rule == Rule::Peak && m.experts.iter().any(|e| e.half_log_det.is_none()) {
        bail!(
            "{}: --peak compares the experts' covariance log-determinants, and this model file \
             has neither covariances nor log-determinants (a version-1 file: fit it again, or run \
             `mlcur-train convert` on the model it came from without --no-log-det)",
            model.display()
        );
    }
    if rule == Rule::Sample && m.experts.iter().any(|e| e.covariance_cholesky.is_none()) {
        bail!(
            "{}: --sample draws the weights from each expert's Gaussian, and this model file has \
             no expert covariances (written with --no-covariance): sample from the model it came \
             from, or predict the mode (no flag) or the highest peak (--peak)",
            model.display()
        );
    }
    let ctx = inputs::read_contexts(contexts, name)?;
    if ctx.ncols() != m.context_dim {
        bail!(
            "{}: contexts have {} columns, the model expects {}",
            contexts.display(),
            ctx.ncols(),
            m.context_dim
        );
    }
    // The rows, the matrix and its bytes on the way out.
    mlcur_train::memory::check(
        || format!("{} predictions of {} values", ctx.nrows(), m.output_dim),
        (ctx.nrows() as u64)
            .checked_mul(m.output_dim as u64)
            .and_then(|v| v.checked_mul(3))
            .and_then(mlcur_train::memory::f64s),
    )?;
    let mut rng = rand::rngs::ChaCha8Rng::seed_from_u64(seed);
    let rows: Option<Vec<Vec<f64>>> = (0..ctx.nrows())
        .map(|i| {
            let c: Vec<f64> = (0..ctx.ncols()).map(|j| ctx[(i, j)]).collect();
            match rule {
                Rule::Mode => Some(m.predict(&c).1),
                Rule::Sample => Some(m.sample(&c, &mut rng).1),
                Rule::Peak => m.predict_peak(&c).map(|p| p.1),
            }
        })
        .collect();
    let rows = rows.context("the model has no expert covariances")?;
    let pred = Mat::from_fn(rows.len(), m.output_dim, |i, j| rows[i][j]);
    inputs::write_matrix(out, &pred)?;
    println!(
        "wrote {} ({} x {}, {})",
        out.display(),
        pred.nrows(),
        pred.ncols(),
        match rule {
            Rule::Mode => "modes",
            Rule::Peak => "highest peaks",
            Rule::Sample => "samples",
        }
    );
    Ok(())
}

fn eval(
    model: Option<&Path>,
    knn: Option<usize>,
    train: Option<&Path>,
    test: &SampleSet,
    contexts_name: &str,
    samples_name: &str,
    json: bool,
) -> Result<()> {
    let context =
        |i: usize| -> Vec<f64> { (0..test.context_dim()).map(|j| test.contexts[(i, j)]).collect() };
    let mut curriculum = false;
    let (label, predictions, log_lik) = match (model, knn, train) {
        (Some(path), _, _) => {
            let m = MixtureModel::load(path)?;
            if m.context_dim != test.context_dim() || m.output_dim != test.sample_dim() {
                bail!(
                    "the model maps {} -> {} dimensions, the test set has {} -> {}",
                    m.context_dim,
                    m.output_dim,
                    test.context_dim(),
                    test.sample_dim()
                );
            }
            curriculum = matches!(m.gating, GatingModel::Context { .. });
            let preds: Vec<Vec<f64>> = (0..test.len()).map(|i| m.predict(&context(i)).1).collect();
            let ll = m.log_likelihood(&test.contexts, &test.samples);
            (path.display().to_string(), preds, ll)
        }
        (None, Some(k), Some(train_path)) => {
            let train = SampleSet::from_file(train_path, contexts_name, samples_name)?;
            let knn = Knn::fit(&train, k)?;
            let preds: Vec<Vec<f64>> = (0..test.len()).map(|i| knn.predict(&context(i))).collect();
            (format!("{k}-NN on {}", train_path.display()), preds, None)
        }
        // clap requires a model, or --knn with its training set.
        _ => bail!("nothing to evaluate: no model file and no k-NN training set"),
    };
    let errors: Vec<f64> = predictions
        .iter()
        .enumerate()
        .map(|(i, p)| {
            p.iter()
                .enumerate()
                .map(|(j, v)| (v - test.samples[(i, j)]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    let mean_err = errors.iter().sum::<f64>() / errors.len() as f64;
    let mut sorted = errors.clone();
    sorted.sort_by(f64::total_cmp);
    let median_err = sorted[sorted.len() / 2];
    let mean_ll = log_lik.as_ref().map(|v| v.iter().sum::<f64>() / v.len() as f64);
    let median_ll = log_lik.as_ref().map(|v| {
        let mut v = v.clone();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    });
    if json {
        println!(
            "{{\"model\": {:?}, \"n\": {}, \"mean_error\": {mean_err}, \"median_error\": {median_err}, \"mean_log_likelihood\": {}, \"median_log_likelihood\": {}}}",
            label,
            test.len(),
            mean_ll.map_or("null".to_string(), |v| v.to_string()),
            median_ll.map_or("null".to_string(), |v| v.to_string())
        );
    } else {
        println!("model                 {label}");
        println!("test samples          {}", test.len());
        println!(
            "mode prediction error mean {mean_err:.6}, median {median_err:.6} (Euclidean, sample units)"
        );
        match (mean_ll, median_ll) {
            (Some(v), Some(med)) => {
                println!("test log-likelihood   mean {v:.6}, median {med:.6} per sample");
                if curriculum {
                    println!(
                        "note                  ML-Cur fits each expert to its own curriculum and ignores the rest on \
                         purpose: samples of ignored ways drag the mean down, the median shows a typical sample"
                    );
                }
            }
            _ => println!(
                "test log-likelihood   n/a (no expert covariances in the model, or a k-NN baseline)"
            ),
        }
    }
    Ok(())
}

fn inspect(path: &Path) -> Result<()> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let header = mlcur_core::read_header(&bytes).with_context(|| format!("{}", path.display()))?;
    let m = MixtureModel::from_bytes(&bytes).with_context(|| format!("{}", path.display()))?;
    let d = m.dims();
    println!(
        "file        {} ({} bytes, CRC-32 {:#010x} ok)",
        path.display(),
        bytes.len(),
        header.checksum
    );
    println!(
        "format      version {}, {} values, {} model, {} gating",
        header.version, header.scalar, d.kind, d.gating
    );
    println!(
        "dimensions  K={} C={} W={} S={} D={} B={}",
        d.components, d.context, d.output, d.covariance, d.joints, d.basis
    );
    let peak = if d.covariance > 0 {
        "from the covariances"
    } else if d.expert_log_det {
        "stored log-determinants"
    } else {
        "unavailable (no covariances, no log-determinants)"
    };
    println!("peak rule   {peak}");
    if let Some(p) = &m.promp {
        println!(
            "promp       {} joints x {} basis functions, width {:.4e}, centres {:.3}..{:.3}, duration {}",
            p.joints,
            p.centres.len(),
            p.width,
            p.centres.first().copied().unwrap_or(0.0),
            p.centres.last().copied().unwrap_or(0.0),
            p.duration.map(|d| format!("{d:.3} s")).unwrap_or_else(|| "unknown".into())
        );
    }
    let bounds: Vec<String> =
        m.context_bounds.iter().map(|(lo, hi)| format!("[{lo:.3}, {hi:.3}]")).collect();
    println!("contexts    training range {}", bounds.join(" "));
    match &m.gating {
        GatingModel::Context { prior, means, .. } => {
            for o in 0..m.components() {
                let mean: Vec<String> = means[o].iter().map(|v| format!("{v:.3}")).collect();
                println!(
                    "  component {o:>2}: p(o) = {:.4}, context mean [{}]",
                    prior[o],
                    mean.join(", ")
                );
            }
        }
        GatingModel::Softmax { weights } => {
            for o in 0..m.components() {
                let g: Vec<String> =
                    (0..weights.ncols()).map(|j| format!("{:.3}", weights[(o, j)])).collect();
                println!("  component {o:>2}: gating weights [{}]", g.join(", "));
            }
        }
    }
    let scalar = header.scalar.size();
    println!(
        "sizes       {} values ({} B as {}): expert means {} B, expert covariances {} B",
        d.scalar_count().unwrap_or(0),
        d.scalar_count().unwrap_or(0) * scalar,
        header.scalar,
        d.components * (d.context + 1) * d.output * scalar,
        d.components * d.covariance * (d.covariance + 1) / 2 * scalar,
    );
    Ok(())
}

/// The model shape of the Franka Panda obstacle task, as firmware instantiates it.
type PandaModel = mlcur_core::panda::Model<f32, { mlcur_core::panda::COMPONENTS }>;

/// The most trajectory steps `demo` prints.
const MAX_DEMO_STEPS: usize = 100_000;

fn demo(out: Option<&Path>, context: &[f32], steps: usize) -> Result<()> {
    if steps > MAX_DEMO_STEPS {
        bail!("--steps {steps}: at most {MAX_DEMO_STEPS}");
    }
    if let Some(out) = out {
        check_target(out).with_context(|| format!("--out {}", out.display()))?;
    }
    let model: MixtureModel = random_model(Shape::PANDA, 0);
    let bytes = model.to_bytes(ScalarType::F32)?;
    match out {
        Some(out) => {
            mlcur_train::write_atomically(out, &bytes)
                .with_context(|| format!("writing {}", out.display()))?;
            println!("wrote {} ({} bytes, K=12 C=4 D=7 B=20, f32)", out.display(), bytes.len());
        }
        None => println!("synthetic model: {} bytes, K=12 C=4 D=7 B=20, f32", bytes.len()),
    }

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
