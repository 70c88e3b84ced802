//! `fit --method eim|mdn|flow`: EIM writes a model file like EM's; the MDN and the flow write
//! host models (safetensors with an mlcur header).

use std::io::Read;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use mlcur_core::ScalarType;
use mlcur_train::nn::{
    EimParams, FlowParams, HostModel, MdnParams, NetParams, Progress, TrainingReport, eim, flow,
    mdn,
};
use mlcur_train::output::Outputs;
use serde::Serialize;

use crate::commands::PredictRequest;
use crate::{FitArgs, Method, Scalar, inputs};

/// The other learners' options given with a network method.
fn foreign_options(a: &FitArgs) -> Vec<&'static str> {
    let mut v = Vec::new();
    let flags = [
        ("--ablation", !a.ablation.is_empty()),
        ("--alpha", a.alpha.is_some()),
        ("--n-eff", a.n_eff.is_some()),
        ("--adjust-n-eff", a.adjust_n_eff),
        ("--gating", a.gating.is_some()),
        ("--curricula", a.curricula.is_some()),
        ("--init", a.init.is_some()),
        ("--n-init", a.n_init.is_some()),
        ("-k", a.method == Method::Flow && a.components.is_some()),
        ("--max-iter", a.method.host() && a.max_iter.is_some()),
        ("--no-covariance", a.method.host() && a.no_covariance),
        ("--scalar f32", a.method.host() && matches!(a.scalar, Scalar::F32)),
        ("--couplings", a.method != Method::Flow && a.net.couplings.is_some()),
        ("--epochs", a.method == Method::Eim && a.net.epochs.is_some()),
        ("--validation", a.method == Method::Eim && a.net.validation.is_some()),
        ("--patience", a.method == Method::Eim && a.net.patience.is_some()),
    ];
    for (flag, on) in flags {
        if on {
            v.push(flag);
        }
    }
    v
}

/// The network settings: the defaults with the flags given on top.
fn net_params(a: &FitArgs, defaults: NetParams) -> NetParams {
    let n = &a.net;
    NetParams {
        hidden: n.hidden.clone().unwrap_or(defaults.hidden),
        learning_rate: n.learning_rate.unwrap_or(defaults.learning_rate),
        epochs: n.epochs.unwrap_or(defaults.epochs),
        batch_size: n.batch_size.unwrap_or(defaults.batch_size),
        validation: n.validation.unwrap_or(defaults.validation),
        patience: n.patience.unwrap_or(defaults.patience),
        seed: a.seed,
        weight_decay: defaults.weight_decay,
    }
}

/// What was trained, for the summary and the trace.
enum Trained {
    Host(HostModel, TrainingReport),
    Eim(eim::EimFit),
}

/// `fit --json`'s output for these methods.
#[derive(Serialize)]
struct Summary<'a> {
    source: &'a str,
    n: usize,
    context: usize,
    output: usize,
    method: &'static str,
    components: Option<usize>,
    hidden: &'a [usize],
    seed: u64,
    #[serde(skip_serializing_if = "Option::is_none")]
    training: Option<&'a TrainingReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    eim_trace: Option<&'a [eim::EimIteration]>,
    train_mean_log_likelihood: Option<f64>,
    seconds: f64,
    out: String,
    bytes: usize,
    file: &'static str,
}

pub fn fit(a: &FitArgs, loaded: &inputs::Loaded, started: Instant) -> Result<()> {
    let foreign = foreign_options(a);
    if !foreign.is_empty() {
        bail!(
            "{} {} not used by --method {}: drop {}",
            foreign.join(", "),
            if foreign.len() == 1 { "is" } else { "are" },
            a.method.name(),
            if foreign.len() == 1 { "it" } else { "them" }
        );
    }
    let ext = a.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if a.method.host() && ext == "mlcur" {
        bail!(
            "{}: --method {} writes a host model (a safetensors file, not the firmware's model \
             file): name it .safetensors",
            a.out.display(),
            a.method.name()
        );
    }
    let set = &loaded.set;
    let settings = loaded.projection.as_ref().map(|p| p.settings.clone());
    // Networks count epochs (they may stop early), EIM its iterations.
    let (len, unit) = match a.method {
        Method::Mdn | Method::Flow => {
            (a.net.epochs.unwrap_or(NetParams::default().epochs), "epochs")
        }
        _ => (a.max_iter.unwrap_or(EimParams::new(a.k()).iterations), "iterations"),
    };
    let bar = crate::progress::bar(a.quiet, len as u64, unit);
    let observe = |p: Progress| match p {
        Progress::Epoch { epoch, train_loss, validation_loss, .. } => {
            bar.set_position(epoch as u64);
            bar.set_message(match validation_loss {
                Some(v) => format!("loss {train_loss:.4}, held out {v:.4}"),
                None => format!("loss {train_loss:.4}"),
            });
        }
        Progress::Iteration { iteration, model_phi, .. } => {
            bar.set_position(iteration as u64);
            bar.set_message(format!("E_q[phi] {model_phi:.4}"));
        }
    };
    let mut trained = match a.method {
        Method::Mdn => {
            let params =
                MdnParams { n_components: a.k(), net: net_params(a, NetParams::default()) }
                    .check()?;
            let f = mdn::fit_observed(set, &params, &observe)?;
            Trained::Host(HostModel::Mdn(f.model), f.report)
        }
        Method::Flow => {
            let defaults = FlowParams::default();
            let params = FlowParams {
                couplings: a.net.couplings.unwrap_or(defaults.couplings),
                net: net_params(a, defaults.net),
            }
            .check()?;
            let f = flow::fit_observed(set, &params, &observe)?;
            Trained::Host(HostModel::Flow(f.model), f.report)
        }
        _ => {
            let defaults = EimParams::new(a.k());
            let params = EimParams {
                iterations: a.max_iter.unwrap_or(defaults.iterations),
                net: net_params(a, defaults.net.clone()),
                gating_l2: a.gating_l2,
                reg_covar: a.reg_covar,
                ..defaults
            }
            .check()?;
            Trained::Eim(eim::fit_observed(set, &params, &observe)?)
        }
    };
    bar.finish_and_clear();
    let (bytes, trace, ll, file) = match &mut trained {
        Trained::Host(model, report) => {
            model.domain_mut().promp = settings;
            let ll = model
                .log_likelihoods(set)
                .ok()
                .map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64);
            let mut csv = String::from("epoch,train_loss,validation_loss\n");
            for (e, t) in report.train_loss.iter().enumerate() {
                let v = report.validation_loss.get(e).map(|v| v.to_string()).unwrap_or_default();
                csv.push_str(&format!("{},{t},{v}\n", e + 1));
            }
            (model.to_bytes()?, csv, ll, "safetensors host model")
        }
        Trained::Eim(f) => {
            let mut model = f.model.clone();
            model.promp = settings;
            if a.no_covariance {
                model = model.without_covariance();
            }
            let ll = model
                .log_likelihood(&set.contexts, &set.samples)
                .map(|v| v.iter().sum::<f64>() / v.len().max(1) as f64);
            let mut csv = String::from("iteration,discriminator_loss,model_phi,data_phi\n");
            for (i, t) in f.trace.iter().enumerate() {
                csv.push_str(&format!(
                    "{},{},{},{}\n",
                    i + 1,
                    t.discriminator_loss,
                    t.model_phi,
                    t.data_phi
                ));
            }
            (model.to_bytes(a.scalar.into())?, csv, ll, "model file")
        }
    };
    let mut outputs = Outputs::new();
    outputs.stage(&a.out, &bytes)?;
    if let Some(path) = &a.trace {
        outputs.stage(path, trace.as_bytes())?;
    }
    outputs.commit()?;
    let secs = started.elapsed().as_secs_f64();
    let hidden = net_params(a, NetParams::default()).hidden;
    let (report, eim_trace) = match &trained {
        Trained::Host(_, r) => (Some(r), None),
        Trained::Eim(f) => (None, Some(f.trace.as_slice())),
    };
    if a.json {
        let s = Summary {
            source: &loaded.source,
            n: set.len(),
            context: set.context_dim(),
            output: set.sample_dim(),
            method: a.method.name(),
            components: (a.method != Method::Flow).then(|| a.k()),
            hidden: &hidden,
            seed: a.seed,
            training: report,
            eim_trace,
            train_mean_log_likelihood: ll,
            seconds: secs,
            out: a.out.display().to_string(),
            bytes: bytes.len(),
            file,
        };
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(());
    }
    if a.quiet {
        return Ok(());
    }
    println!("{}", loaded.data_line());
    let shape = match a.method {
        Method::Flow => format!(
            "{} couplings, conditioners {:?}",
            a.net.couplings.unwrap_or(FlowParams::default().couplings),
            hidden
        ),
        Method::Mdn => format!("K = {}, network {hidden:?}", a.k()),
        _ => format!("K = {}, discriminator {hidden:?}", a.k()),
    };
    println!("method     {}, {shape}, seed {}", a.method.name(), a.seed);
    match (report, eim_trace) {
        (Some(r), _) => println!(
            "training   {} epochs ({}), best epoch {}, train loss {:.4}, validation loss {}, \
             {} trained / {} held out",
            r.epochs,
            if r.stopped_early { "stopped early" } else { "epoch limit" },
            r.best_epoch,
            r.train_loss.last().copied().unwrap_or(f64::NAN),
            r.validation_loss
                .get(r.best_epoch.saturating_sub(1))
                .map_or_else(|| "n/a (no split)".into(), |v| format!("{v:.4}")),
            r.n_train,
            r.n_validation
        ),
        (_, Some(t)) => {
            let last = t.last();
            println!(
                "training   {} iterations from {} EM iterations, discriminator loss {:.4}, \
                 E_q[phi] {:.4} (about -KL(q||p); 0 is a perfect I-projection)",
                t.len(),
                eim::START_ITERATIONS,
                last.map_or(f64::NAN, |l| l.discriminator_loss),
                last.map_or(f64::NAN, |l| l.model_phi)
            );
        }
        _ => {}
    }
    if let Some(ll) = ll {
        println!("fit        train mean log-likelihood {ll:.4}, {secs:.2} s");
    }
    println!(
        "wrote      {} ({} bytes, {file}{})",
        a.out.display(),
        bytes.len(),
        if a.method.host() {
            "; predict with mlcur-train predict, not for firmware".to_string()
        } else {
            format!(", {}", ScalarType::from(a.scalar))
        }
    );
    Ok(())
}

/// Whether `path` holds a host model (its first bytes are a safetensors header).
pub fn is_host_file(path: &Path) -> Result<bool> {
    let mut head = [0u8; 9];
    let mut file =
        std::fs::File::open(path).with_context(|| format!("reading {}", path.display()))?;
    let n = file.read(&mut head).with_context(|| format!("reading {}", path.display()))?;
    Ok(mlcur_train::nn::is_host_model(&head[..n]))
}

/// `predict` with a host model.
pub fn predict(r: &PredictRequest<'_>) -> Result<()> {
    let m = HostModel::load(r.model)?;
    if r.choice == mlcur_train::predict::Choice::Peak && matches!(m, HostModel::Flow(_)) {
        bail!(
            "{}: --peak picks the component with the highest peak, and a flow has no components: \
             predict its mode (no flag) or sample it (--sample)",
            r.model.display()
        );
    }
    let ctx = inputs::read_contexts(r.contexts, r.contexts_name)?;
    let on = || format!("{} on {}", r.model.display(), r.contexts.display());
    let p = m.predict_all(&ctx, r.choice).with_context(on)?;
    let (n, w) = (ctx.nrows(), m.domain().output_dim);
    let label = match r.choice {
        mlcur_train::predict::Choice::Mode => "modes",
        mlcur_train::predict::Choice::Peak => "highest peaks",
        mlcur_train::predict::Choice::Sample { .. } => "samples",
    };
    let ext = r.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    let bytes = match r.trajectory {
        Some((steps, duration)) => {
            let t = mlcur_train::predict::play_predictions(
                m.domain().promp.as_ref(),
                p,
                steps,
                duration,
            )
            .with_context(on)?;
            println!(
                "{n} trajectories of {steps} states x {} joints over {:.4} s ({label}, {})",
                t.joints,
                t.duration,
                m.kind()
            );
            t.to_npz_bytes()
        }
        None => {
            println!("{n} predictions of {w} values ({label}, {})", m.kind());
            if ext == "npz" { p.to_npz_bytes() } else { inputs::matrix_bytes(r.out, &p.weights)? }
        }
    };
    mlcur_train::write_atomically(r.out, &bytes)
        .with_context(|| format!("writing {}", r.out.display()))?;
    println!("wrote {}", r.out.display());
    Ok(())
}

/// What `inspect` shows of a host model.
#[derive(Serialize)]
struct HostInspect {
    file: String,
    bytes: usize,
    format: &'static str,
    version: u32,
    kind: &'static str,
    context: usize,
    output: usize,
    hidden: Vec<usize>,
    components: Option<usize>,
    couplings: Option<usize>,
    parameters: usize,
    promp: Option<(usize, usize)>,
    duration: Option<f64>,
    context_bounds: Vec<(f64, f64)>,
}

/// `inspect` of a host model.
pub fn inspect(path: &Path, json: bool) -> Result<()> {
    let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
    let m = HostModel::from_bytes(&bytes).with_context(|| format!("{}", path.display()))?;
    let d = m.domain();
    let (components, couplings) = match &m {
        HostModel::Mdn(x) => (Some(x.n_components), None),
        HostModel::Flow(f) => (None, Some(f.couplings())),
    };
    let r = HostInspect {
        file: path.display().to_string(),
        bytes: bytes.len(),
        format: mlcur_train::nn::host_file::FORMAT,
        version: mlcur_train::nn::host_file::VERSION,
        kind: m.kind(),
        context: d.context_dim,
        output: d.output_dim,
        hidden: match &m {
            HostModel::Mdn(x) => x.hidden.clone(),
            HostModel::Flow(f) => f.hidden.clone(),
        },
        components,
        couplings,
        parameters: m.parameters(),
        promp: d.promp.as_ref().map(|p| (p.joints, p.centres.len())),
        duration: d.promp.as_ref().and_then(|p| p.duration),
        context_bounds: d.context_bounds.clone(),
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(());
    }
    println!("file        {} ({} bytes, safetensors, checksum ok)", r.file, r.bytes);
    println!(
        "format      {} version {}, {} (host only: not for firmware)",
        r.format, r.version, r.kind
    );
    println!(
        "dimensions  C={} W={}, hidden {:?}, {}, {} parameters",
        r.context,
        r.output,
        r.hidden,
        match (r.components, r.couplings) {
            (Some(k), _) => format!("K={k}"),
            (_, Some(l)) => format!("{l} couplings"),
            _ => String::new(),
        },
        r.parameters
    );
    if let Some((joints, basis)) = r.promp {
        println!(
            "promp       {joints} joints x {basis} basis functions, duration {}",
            r.duration.map_or_else(|| "unknown".into(), |d| format!("{d:.3} s"))
        );
    }
    let bounds: Vec<String> =
        r.context_bounds.iter().map(|(lo, hi)| format!("[{lo:.3}, {hi:.3}]")).collect();
    println!("contexts    training range {}", bounds.join(" "));
    Ok(())
}
