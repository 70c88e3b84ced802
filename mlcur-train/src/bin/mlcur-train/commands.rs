//! What each subcommand does.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use faer::Mat;
use mlcur_core::{ModelSource, ScalarType};
use mlcur_train::nn::{AnyModel, HostModel};
use mlcur_train::output::{Outputs, check_target, same_target};
use mlcur_train::predict::{Choice, predict_all, trajectories};
use mlcur_train::promp_fit::{ProjectionParams, project_onto};
use mlcur_train::scores::{JointScores, WeightScores, joint_scores, weight_scores};
use mlcur_train::synthetic::{Shape, random_model};
use mlcur_train::{
    Ablation, Alpha, CommonParams, Demonstration, EffectiveSamples, EmParams, FitReport, GatingFit,
    GatingModel, Init, MixtureModel, MlCurParams, Overcommit, SampleSet, em, knn::Knn, mlcur,
};
use serde::Serialize;

use crate::{AblationArg, Command, FitArgs, GatingArg, InitArg, Method, inputs};

pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Fit(args) => fit(&args),
        Command::Predict(p) => {
            let choice = match (p.sample, p.peak) {
                (true, _) => Choice::Sample { seed: p.seed },
                (false, true) => Choice::Peak,
                (false, false) => Choice::Mode,
            };
            predict(&PredictRequest {
                model: &p.model,
                contexts: &p.contexts,
                contexts_name: &p.contexts_name,
                choice,
                trajectory: p.trajectory.then_some((p.steps, p.duration)),
                out: &p.out,
            })
        }
        Command::Eval { model, knn, train, data, demos, contexts_name, samples_name, json } => {
            for (flag, path) in [("--data", data.as_ref()), ("--train", train.as_ref())] {
                if let Some(p) = path.filter(|p| p.extension().is_none_or(|e| e != "npz")) {
                    bail!(
                        "{}: {flag} takes an .npz archive with '{contexts_name}' and \
                         '{samples_name}' arrays (numpy: np.savez(path, contexts=C, samples=W))",
                        p.display()
                    );
                }
            }
            let names = (contexts_name.as_str(), samples_name.as_str());
            let test = match (&data, &demos, &model) {
                (Some(d), _, _) => Test::Samples(SampleSet::from_file(d, names.0, names.1)?),
                (None, Some(d), Some(m)) => Test::Demos(inputs::read_demos(d, names.0)?, m.clone()),
                (None, Some(_), None) => {
                    bail!("--demos scores a model's trajectories: give its --model")
                }
                // clap requires one of them.
                (None, None, _) => bail!("no test data: give --data or --demos"),
            };
            eval(model.as_deref(), knn, train.as_deref(), test, names, json)
        }
        Command::Inspect { model, model_flag, json } => {
            // clap requires exactly one of the two.
            let model = model.or(model_flag).context("inspect needs a model file")?;
            inspect(&model, json)
        }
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

/// "100" is a count, "0.1" a fraction, "10%" a percentage ([`EffectiveSamples`]'s `FromStr`).
fn parse_n_eff(s: &str) -> Result<EffectiveSamples> {
    s.parse::<EffectiveSamples>().map_err(|e| match e {
        mlcur_train::TrainError::InvalidParameter { reason, .. } => {
            anyhow::anyhow!("--n-eff {reason}")
        }
        e => e.into(),
    })
}

fn fit(a: &FitArgs) -> Result<()> {
    let started = Instant::now();
    let outputs_named = [
        ("--out", Some(&a.out)),
        ("--trace", a.trace.as_ref()),
        ("--curricula", a.curricula.as_ref()),
    ];
    for (i, (flag, path)) in outputs_named.iter().enumerate() {
        for (other, path2) in &outputs_named[i + 1..] {
            if let (Some(p), Some(q)) = (path, path2)
                && same_target(p, q)
            {
                bail!("{other} and {flag} name the same file, {}: give each its own", p.display());
            }
        }
    }
    // Before the work: a path that cannot be written fails now, not after the fit.
    for (flag, path) in outputs_named {
        if let Some(p) = path {
            check_target(p).with_context(|| format!("{flag} {}", p.display()))?;
        }
    }
    if let Some(p) = &a.curricula {
        if a.method != Method::Mlcur {
            bail!(
                "--curricula writes ML-Cur's curriculum weights; --method {} has none: drop it",
                a.method.name()
            );
        }
        if !matches!(p.extension().and_then(|e| e.to_str()), Some("npy" | "csv")) {
            bail!("{}: --curricula writes an N x K matrix: name an .npy or .csv file", p.display());
        }
    }
    if a.data.demos.is_some() {
        a.promp.check(a.scalar.into())?;
    }
    let loaded = a.data.load(&a.promp)?;
    if let Some(p) = &loaded.projection {
        p.settings.check(a.scalar.into())?;
    }
    if !matches!(a.method, Method::Mlcur | Method::Em) {
        return crate::networks::fit(a, &loaded, started);
    }
    let net = a.net.given();
    if !net.is_empty() {
        bail!(
            "{} {} options of the network learners (--method mdn, flow or eim): drop {} for \
             --method {}",
            net.join(", "),
            if net.len() == 1 { "is one of the" } else { "are" },
            if net.len() == 1 { "it" } else { "them" },
            a.method.name()
        );
    }
    let set = &loaded.set;
    let defaults = MlCurParams::new(a.k()).common;
    let init = match a.init {
        Some(InitArg::Kmeans) => Init::KMeansPlusPlus,
        Some(InitArg::KmeansBest) => Init::KMeansBest,
        Some(InitArg::Random) => Init::Random,
        Some(InitArg::Mixed) => Init::Mixed,
        Some(InitArg::Local) => Init::Local,
        Some(InitArg::KmeansSamples) => Init::KMeansSamples,
        Some(InitArg::KmeansResiduals) => Init::KMeansResiduals,
        None => defaults.init,
    };
    let n_init = a.n_init.unwrap_or(defaults.n_init);
    let bar =
        crate::progress::bar(a.quiet, a.max_iter().saturating_mul(n_init) as u64, "iterations");
    // Restarts run in parallel, so the bar counts iterations done over all of them.
    let observe = |restart: usize, it: &mlcur_train::Iteration| {
        bar.inc(1);
        bar.set_message(format!("restart {} objective {:.4}", restart + 1, it.objective));
    };
    let common = CommonParams {
        n_components: a.k(),
        max_iter: a.max_iter(),
        tol: a.tol,
        n_init,
        init,
        seed: a.seed,
        reg_covar: a.reg_covar,
        store_covariance: !a.no_covariance,
    };
    let (mut model, report, curricula) = match a.method {
        Method::Mlcur => {
            let defaults = MlCurParams::new(a.k());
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
            let params = MlCurParams { common, ..MlCurParams::new(a.k()) }
                .alpha(alpha)
                .overcommit(if a.adjust_n_eff { Overcommit::Adjust } else { Overcommit::Error })
                .ablation(ablation)
                .gating(match a.gating {
                    Some(GatingArg::Curricula) => GatingFit::Curricula,
                    Some(GatingArg::Responsibilities) => GatingFit::Responsibilities,
                    Some(GatingArg::Widened) => GatingFit::Widened,
                    None => mlcur_train::DEFAULT_GATING,
                })
                .check()?;
            let fit = mlcur::fit_observed(set, &params, &observe)?;
            (fit.model, fit.report, Some(fit.weights))
        }
        // The other methods returned above.
        Method::Em | Method::Eim | Method::Mdn | Method::Flow => {
            if !a.ablation.is_empty()
                || a.alpha.is_some()
                || a.n_eff.is_some()
                || a.adjust_n_eff
                || a.gating.is_some()
            {
                bail!(
                    "--ablation, --alpha, --n-eff, --adjust-n-eff and --gating are ML-Cur options; drop them for --method em"
                );
            }
            let params =
                EmParams { common, ..EmParams::new(a.k()) }.gating_l2(a.gating_l2).check()?;
            let fit = em::fit_observed(set, &params, &observe)?;
            (fit.model, fit.report, None)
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
    if let (Some(path), Some(weights)) = (&a.curricula, &curricula) {
        let rows = weights.rows();
        let n = rows.first().map_or(0, Vec::len);
        let nu = Mat::from_fn(n, rows.len(), |i, o| rows[o][i]);
        outputs.stage(path, &inputs::matrix_bytes(path, &nu)?)?;
    }
    outputs.commit()?;
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    let secs = started.elapsed().as_secs_f64();
    if a.json {
        let s = FitSummary {
            data: DataSummary {
                source: loaded.source.clone(),
                n: set.len(),
                context: set.context_dim(),
                output: set.sample_dim(),
                pairing: loaded.pairing.clone(),
            },
            promp: loaded.projection.as_ref().map(|p| ProMpSummary {
                joints: p.settings.joints,
                basis: p.settings.centres.len(),
                reconstruction_rmse: p.rmse_overall(),
                reconstruction_max_error: p.max_error,
                duration: p.settings.duration,
            }),
            method: a.method.name(),
            components: a.k(),
            report: &report,
            seconds: secs,
            out: a.out.display().to_string(),
            bytes: bytes.len(),
            scalar: ScalarType::from(a.scalar).to_string(),
        };
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(());
    }
    if a.quiet {
        return Ok(());
    }
    summary(a, &loaded, &report, secs)
}

/// `fit --json`'s output.
#[derive(Serialize)]
struct FitSummary<'a> {
    data: DataSummary,
    promp: Option<ProMpSummary>,
    method: &'static str,
    components: usize,
    report: &'a FitReport,
    seconds: f64,
    out: String,
    bytes: usize,
    scalar: String,
}

#[derive(Serialize)]
struct DataSummary {
    source: String,
    n: usize,
    context: usize,
    output: usize,
    pairing: Option<String>,
}

#[derive(Serialize)]
struct ProMpSummary {
    joints: usize,
    basis: usize,
    reconstruction_rmse: f64,
    reconstruction_max_error: f64,
    duration: Option<f64>,
}

fn summary(a: &FitArgs, loaded: &inputs::Loaded, r: &FitReport, secs: f64) -> Result<()> {
    let set = &loaded.set;
    println!("{}", loaded.data_line());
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
    let kinds: Vec<String> = Init::ALL
        .iter()
        .filter_map(|&i| {
            let count = r.init_kinds.iter().filter(|&&k| k == i).count();
            (count > 0).then(|| format!("{count} {}", i.label()))
        })
        .collect();
    let starts = match r.init_kinds.as_slice() {
        [one] => format!("one {} start", one.label()),
        _ => format!(
            "{} starts ({}), kept #{} ({} start)",
            r.init_objectives.len(),
            kinds.join(", "),
            r.best_init + 1,
            r.init_kinds.get(r.best_init).map_or("?", |i| i.label())
        ),
    };
    println!("method     {}, K = {}, seed {}, {starts}", a.method.name(), a.k(), r.seed);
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
    match r.gating {
        Some(GatingFit::Curricula) => {
            println!(
                "gating     context Gaussians fitted to the curricula (--gating curricula, the paper's)"
            )
        }
        Some(GatingFit::Responsibilities) => println!(
            "gating     context Gaussians refitted to the demonstrations each expert explains \
             (--gating responsibilities, not the paper's)"
        ),
        Some(GatingFit::Widened) => println!(
            "gating     context Gaussians refitted to the curricula with a share of {} of the \
             demonstrations each expert explains ({}, not the paper's: --gating curricula)",
            mlcur_train::WIDENING_SHARE,
            if a.gating.is_none() { "the default" } else { "--gating widened" }
        ),
        None => {}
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
    println!(
        "wrote      {} ({} bytes, {:?})",
        a.out.display(),
        std::fs::metadata(&a.out)?.len(),
        a.scalar
    );
    Ok(())
}

/// What `predict` writes.
pub struct PredictRequest<'a> {
    pub model: &'a Path,
    pub contexts: &'a Path,
    pub contexts_name: &'a str,
    pub choice: Choice,
    /// States and duration, for trajectories.
    pub trajectory: Option<(usize, Option<f64>)>,
    pub out: &'a Path,
}

fn predict(r: &PredictRequest<'_>) -> Result<()> {
    check_target(r.out).with_context(|| format!("--out {}", r.out.display()))?;
    let ext = r.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if r.trajectory.is_some() && ext != "npz" {
        bail!(
            "{}: --trajectory writes several arrays (positions, velocities, component, gating, \
             weights, times): name an .npz file",
            r.out.display()
        );
    }
    if !matches!(ext, "npy" | "csv" | "npz") {
        bail!("{}: write predictions as .npz, .npy or .csv", r.out.display());
    }
    if crate::networks::is_host_file(r.model)? {
        return crate::networks::predict(r);
    }
    let m = MixtureModel::load(r.model)?;
    // The library's messages name no flags; these name the CLI's.
    let peak = m.experts.iter().all(|e| e.half_log_det.is_some());
    if r.choice == Choice::Peak && !peak {
        bail!(
            "{}: --peak compares the experts' covariance log-determinants, and this model file \
             has neither covariances nor log-determinants (a version-1 file: fit it again, or run \
             `mlcur-train convert` on the model it came from without --no-log-det)",
            r.model.display()
        );
    }
    let sample = m.experts.iter().all(|e| e.covariance_cholesky.is_some());
    if matches!(r.choice, Choice::Sample { .. }) && !sample {
        bail!(
            "{}: --sample draws the weights from each expert's Gaussian, and this model file has \
             no expert covariances (written with --no-covariance): sample from the model it came \
             from, or predict the mode (no flag) or the highest peak (--peak)",
            r.model.display()
        );
    }
    let ctx = inputs::read_contexts(r.contexts, r.contexts_name)?;
    let label = match r.choice {
        Choice::Mode => "modes",
        Choice::Peak => "highest peaks",
        Choice::Sample { .. } => "samples",
    };
    let (n, k, w) = (ctx.nrows(), m.components(), m.output_dim);
    let bytes = match r.trajectory {
        Some((steps, duration)) => {
            let t = trajectories(&m, &ctx, steps, duration, r.choice)
                .with_context(|| format!("{} on {}", r.model.display(), r.contexts.display()))?;
            let d = t.joints;
            println!(
                "{n} trajectories of {steps} states x {d} joints over {:.4} s ({label})",
                t.duration
            );
            t.to_npz_bytes()
        }
        None => {
            let p = predict_all(&m, &ctx, r.choice)
                .with_context(|| format!("{} on {}", r.model.display(), r.contexts.display()))?;
            println!("{n} predictions of {w} values ({label}), K = {k}");
            if ext == "npz" { p.to_npz_bytes() } else { inputs::matrix_bytes(r.out, &p.weights)? }
        }
    };
    mlcur_train::write_atomically(r.out, &bytes)
        .with_context(|| format!("writing {}", r.out.display()))?;
    println!("wrote {}", r.out.display());
    Ok(())
}

/// What `eval` scores against.
enum Test {
    Samples(SampleSet),
    /// Demonstrations, and the model file whose basis they are projected onto.
    Demos(Vec<Demonstration>, std::path::PathBuf),
}

/// `eval`'s output.
#[derive(Serialize)]
struct EvalReport {
    model: String,
    #[serde(flatten)]
    weight_space: WeightScores,
    #[serde(skip_serializing_if = "Option::is_none")]
    joint_space: Option<JointScores>,
}

fn eval(
    model: Option<&Path>,
    knn: Option<usize>,
    train: Option<&Path>,
    test: Test,
    (contexts_name, samples_name): (&str, &str),
    json: bool,
) -> Result<()> {
    let mut joint_space = None;
    let test = match test {
        Test::Samples(set) => set,
        Test::Demos(demos, path) => {
            let m = AnyModel::load(&path)?;
            let Some(settings) = m.shape().2 else {
                bail!(
                    "{}: the model predicts plain vectors, not ProMP weights: score it on \
                     samples with --data",
                    path.display()
                );
            };
            let params = ProjectionParams::default();
            let projection =
                project_onto(&demos, settings.centres.clone(), settings.width, &params)?;
            joint_space = Some(
                joint_scores(&m, &demos, None).with_context(|| format!("{}", path.display()))?,
            );
            projection.samples
        }
    };
    let context =
        |i: usize| -> Vec<f64> { (0..test.context_dim()).map(|j| test.contexts[(i, j)]).collect() };
    let mut curriculum = false;
    let (label, predictions, log_lik) = match (model, knn, train) {
        (Some(path), _, _) if crate::networks::is_host_file(path)? => {
            let m = HostModel::load(path)?;
            let d = m.domain();
            if d.context_dim != test.context_dim() || d.output_dim != test.sample_dim() {
                bail!(
                    "the model maps {} -> {} dimensions, the test set has {} -> {}",
                    d.context_dim,
                    d.output_dim,
                    test.context_dim(),
                    test.sample_dim()
                );
            }
            let preds = m.predict_all(&test.contexts, Choice::Mode)?.weights;
            let ll = m.log_likelihoods(&test)?;
            (format!("{} ({})", path.display(), m.kind()), preds, Some(ll))
        }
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
            let preds = predict_all(&m, &test.contexts, Choice::Mode)?.weights;
            let ll = m.log_likelihood(&test.contexts, &test.samples);
            (path.display().to_string(), preds, ll)
        }
        (None, Some(k), Some(train_path)) => {
            let train = SampleSet::from_file(train_path, contexts_name, samples_name)?;
            let knn = Knn::fit(&train, k)?;
            let rows: Vec<Vec<f64>> = (0..test.len()).map(|i| knn.predict(&context(i))).collect();
            let preds = Mat::from_fn(rows.len(), test.sample_dim(), |i, j| rows[i][j]);
            (format!("{k}-NN on {}", train_path.display()), preds, None)
        }
        // clap requires a model, or --knn with its training set.
        _ => bail!("nothing to evaluate: no model file and no k-NN training set"),
    };
    let report = EvalReport {
        model: label,
        weight_space: weight_scores(&predictions, &test, log_lik),
        joint_space,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let w = &report.weight_space;
    println!("model                 {}", report.model);
    println!("test samples          {}", w.n);
    println!(
        "mode prediction error mean {:.6}, median {:.6} (Euclidean, sample units)",
        w.mean_error, w.median_error
    );
    match (w.mean_log_likelihood, w.median_log_likelihood) {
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
    if let Some(j) = &report.joint_space {
        let per_joint: Vec<String> = j.rmse_per_joint.iter().map(|v| format!("{v:.4}")).collect();
        println!(
            "joint-space RMSE      {:.6} over {} demonstrations; per joint [{}] (demonstration units)",
            j.rmse,
            j.n_demos,
            per_joint.join(", ")
        );
        println!(
            "final position error  mean {:.6}, median {:.6} (Euclidean over the joints)",
            j.final_position_error_mean, j.final_position_error_median
        );
    }
    Ok(())
}

/// What `inspect` shows.
#[derive(Serialize)]
struct InspectReport {
    file: String,
    bytes: usize,
    checksum: u32,
    version: u16,
    scalar: String,
    kind: String,
    gating: String,
    components: usize,
    context: usize,
    output: usize,
    covariance: usize,
    joints: usize,
    basis: usize,
    /// Where the highest-peak rule's log-determinants come from, if anywhere.
    peak_rule: &'static str,
    promp: Option<InspectProMp>,
    context_bounds: Vec<(f64, f64)>,
    component_list: Vec<InspectComponent>,
    values: usize,
    scalar_bytes: usize,
    expert_mean_bytes: usize,
    expert_covariance_bytes: usize,
}

#[derive(Serialize)]
struct InspectProMp {
    joints: usize,
    basis: usize,
    width: f64,
    centres: Vec<f64>,
    duration: Option<f64>,
}

#[derive(Serialize)]
struct InspectComponent {
    #[serde(skip_serializing_if = "Option::is_none")]
    prior: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    context_mean: Option<Vec<f64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    gating_weights: Option<Vec<f64>>,
}

fn inspect_report(path: &Path) -> Result<InspectReport> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let header = mlcur_core::read_header(&bytes).with_context(|| format!("{}", path.display()))?;
    let m = MixtureModel::from_bytes(&bytes).with_context(|| format!("{}", path.display()))?;
    let d = m.dims();
    let peak_rule = if d.covariance > 0 {
        "from the covariances"
    } else if d.expert_log_det {
        "stored log-determinants"
    } else {
        "unavailable (no covariances, no log-determinants)"
    };
    let component_list = (0..m.components())
        .map(|o| match &m.gating {
            GatingModel::Context { prior, means, .. } => InspectComponent {
                prior: Some(prior[o]),
                context_mean: Some(means[o].clone()),
                gating_weights: None,
            },
            GatingModel::Softmax { weights } => InspectComponent {
                prior: None,
                context_mean: None,
                gating_weights: Some((0..weights.ncols()).map(|j| weights[(o, j)]).collect()),
            },
        })
        .collect();
    let scalar = header.scalar.size();
    Ok(InspectReport {
        file: path.display().to_string(),
        bytes: bytes.len(),
        checksum: header.checksum,
        version: header.version,
        scalar: header.scalar.to_string(),
        kind: d.kind.to_string(),
        gating: d.gating.to_string(),
        components: d.components,
        context: d.context,
        output: d.output,
        covariance: d.covariance,
        joints: d.joints,
        basis: d.basis,
        peak_rule,
        promp: m.promp.as_ref().map(|p| InspectProMp {
            joints: p.joints,
            basis: p.centres.len(),
            width: p.width,
            centres: p.centres.clone(),
            duration: p.duration,
        }),
        context_bounds: m.context_bounds.clone(),
        component_list,
        values: d.scalar_count().unwrap_or(0),
        scalar_bytes: scalar,
        expert_mean_bytes: d.components * (d.context + 1) * d.output * scalar,
        expert_covariance_bytes: d.components * d.covariance * (d.covariance + 1) / 2 * scalar,
    })
}

fn inspect(path: &Path, json: bool) -> Result<()> {
    if crate::networks::is_host_file(path)? {
        return crate::networks::inspect(path, json);
    }
    let r = inspect_report(path)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("file        {} ({} bytes, CRC-32 {:#010x} ok)", r.file, r.bytes, r.checksum);
    println!(
        "format      version {}, {} values, {} model, {} gating",
        r.version, r.scalar, r.kind, r.gating
    );
    println!(
        "dimensions  K={} C={} W={} S={} D={} B={}",
        r.components, r.context, r.output, r.covariance, r.joints, r.basis
    );
    println!("peak rule   {}", r.peak_rule);
    if let Some(p) = &r.promp {
        println!(
            "promp       {} joints x {} basis functions, width {:.4e}, centres {:.3}..{:.3}, duration {}",
            p.joints,
            p.basis,
            p.width,
            p.centres.first().copied().unwrap_or(0.0),
            p.centres.last().copied().unwrap_or(0.0),
            p.duration.map(|d| format!("{d:.3} s")).unwrap_or_else(|| "unknown".into())
        );
    }
    let bounds: Vec<String> =
        r.context_bounds.iter().map(|(lo, hi)| format!("[{lo:.3}, {hi:.3}]")).collect();
    println!("contexts    training range {}", bounds.join(" "));
    let fmt = |v: &[f64]| v.iter().map(|x| format!("{x:.3}")).collect::<Vec<_>>().join(", ");
    for (o, c) in r.component_list.iter().enumerate() {
        match (&c.prior, &c.context_mean, &c.gating_weights) {
            (Some(p), Some(mean), _) => {
                println!("  component {o:>2}: p(o) = {p:.4}, context mean [{}]", fmt(mean))
            }
            (_, _, Some(g)) => println!("  component {o:>2}: gating weights [{}]", fmt(g)),
            _ => {}
        }
    }
    println!(
        "sizes       {} values ({} B as {}): expert means {} B, expert covariances {} B",
        r.values,
        r.values * r.scalar_bytes,
        r.scalar,
        r.expert_mean_bytes,
        r.expert_covariance_bytes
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
