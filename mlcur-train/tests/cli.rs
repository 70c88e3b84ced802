//! The `mlcur-train` binary end to end: fit, inspect, predict, eval, convert, and its errors.

use std::path::Path;

use faer::Mat;
use mlcur_train::SampleSet;
use mlcur_train::data::npy;

#[path = "common/cli.rs"]
mod cli;
use cli::{bin, fails, ok, run, tmp};

/// Two linear modes over a 1-D context, written as an .npz.
fn write_samples(path: &Path, n: usize, poison: Option<(usize, f64)>) {
    let c = Mat::from_fn(n, 1, |i, _| (i % 97) as f64 / 97.0);
    let w = Mat::from_fn(n, 2, |i, j| {
        let base = if i % 10 < 7 { 1.0 + c[(i, 0)] } else { -1.0 - c[(i, 0)] };
        let v = base * (j + 1) as f64 + 0.01 * ((i * 13 + j * 7) % 11) as f64;
        match poison {
            Some((row, value)) if row == i && j == 1 => value,
            _ => v,
        }
    });
    let set = SampleSet { contexts: c, samples: w };
    std::fs::write(path, set.to_npz_bytes()).unwrap();
}

#[test]
fn fit_inspect_predict_eval_convert() {
    let data = tmp("train.npz");
    write_samples(&data, 400, None);
    let model = tmp("model.mlcur");
    let m = model.to_str().unwrap();
    let trace = tmp("trace.csv");
    let out = ok(&[
        "fit",
        "--samples",
        data.to_str().unwrap(),
        "-k",
        "1",
        "--n-eff",
        "50%",
        "--seed",
        "3",
        "--out",
        m,
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(out.contains("converged") && out.contains("effective samples"), "{out}");
    let trace_text = std::fs::read_to_string(&trace).unwrap();
    assert!(trace_text.starts_with("iteration,objective,avg_log_likelihood,n_eff_0,alpha_0"));

    let info = ok(&["inspect", m]);
    assert!(info.contains("K=1 C=1 W=2 S=2") && info.contains("context-Gaussian gating"), "{info}");
    // --model names the file as predict, eval and convert take it; not both ways at once.
    assert_eq!(ok(&["inspect", "--model", m]), info);
    let err = fails(&["inspect", m, "--model", m]);
    assert!(err.contains("cannot be used with"), "{err}");
    assert!(fails(&["inspect"]).contains("required"));

    // Same inputs and seed: the same bytes.
    let again = tmp("again.mlcur");
    ok(&[
        "fit",
        "--samples",
        data.to_str().unwrap(),
        "-k",
        "1",
        "--n-eff",
        "50%",
        "--seed",
        "3",
        "--out",
        again.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(std::fs::read(&model).unwrap(), std::fs::read(&again).unwrap());

    let contexts = tmp("ctx.npy");
    std::fs::write(&contexts, npy::npy_bytes(3, 1, &[0.1, 0.5, 0.9])).unwrap();
    let pred = tmp("pred.npy");
    ok(&[
        "predict",
        "--model",
        m,
        "--contexts",
        contexts.to_str().unwrap(),
        "--out",
        pred.to_str().unwrap(),
    ]);
    let p = npy::read_npy_file(&pred).unwrap();
    assert_eq!(p.shape, vec![3, 2]);
    // n_eff = 50% is more than the minor mode (30%) holds: the one component takes the larger
    // mode, w = (1 + c) * (1, 2).
    for (i, c) in [0.1, 0.5, 0.9].iter().enumerate() {
        assert!((p.data[2 * i] - (1.0 + c)).abs() < 0.1, "{:?}", p.data);
        assert!((p.data[2 * i + 1] - 2.0 * (1.0 + c)).abs() < 0.15, "{:?}", p.data);
    }
    let csv = tmp("pred.csv");
    ok(&[
        "predict",
        "--model",
        m,
        "--contexts",
        contexts.to_str().unwrap(),
        "--sample",
        "--out",
        csv.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 3);
    // K = 1: the highest peak is the one component's mean, the mode.
    let peak = tmp("peak.npy");
    let args = ["predict", "--model", m, "--contexts", contexts.to_str().unwrap(), "--peak"];
    ok(&[&args[..], &["--out", peak.to_str().unwrap()]].concat());
    assert_eq!(npy::read_npy_file(&peak).unwrap().data, p.data);
    // Without covariances the file keeps their log-determinants and the rule still works...
    let slim = tmp("slim.mlcur");
    let slim_path = slim.to_str().unwrap();
    ok(&["convert", "--model", m, "--scalar", "f64", "--no-covariance", "--out", slim_path]);
    let ctx_path = contexts.to_str().unwrap();
    let slim_peak = tmp("slim-peak.npy");
    let args = ["predict", "--model", slim_path, "--contexts", ctx_path, "--peak", "--out"];
    ok(&[&args[..], &[slim_peak.to_str().unwrap()]].concat());
    assert_eq!(npy::read_npy_file(&slim_peak).unwrap().data, p.data);
    assert!(ok(&["inspect", slim_path]).contains("version 2"));
    // ...unless they are dropped too (a version-1 file).
    let bare = tmp("bare.mlcur");
    let bare_path = bare.to_str().unwrap();
    let args = ["convert", "--model", m, "--scalar", "f64", "--no-covariance", "--no-log-det"];
    ok(&[&args[..], &["--out", bare_path]].concat());
    let info = ok(&["inspect", bare_path]);
    assert!(info.contains("version 1") && info.contains("peak rule   unavailable"), "{info}");
    let err = fails(&[
        "predict",
        "--model",
        bare_path,
        "--contexts",
        ctx_path,
        "--peak",
        "--out",
        peak.to_str().unwrap(),
    ]);
    assert!(err.contains("has neither covariances nor log-determinants"), "{err}");

    let report = ok(&["eval", "--model", m, "--data", data.to_str().unwrap(), "--json"]);
    assert!(
        report.contains("\"mean_error\"") && report.contains("\"mean_log_likelihood\": "),
        "{report}"
    );
    let knn = ok(&[
        "eval",
        "--knn",
        "1",
        "--train",
        data.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ]);
    assert!(knn.contains("1-NN"), "{knn}");

    let small = tmp("small.mlcur");
    ok(&[
        "convert",
        "--model",
        m,
        "--out",
        small.to_str().unwrap(),
        "--scalar",
        "f32",
        "--no-covariance",
    ]);
    let info = ok(&["inspect", small.to_str().unwrap()]);
    assert!(info.contains("f32 values") && info.contains("S=0"), "{info}");

    let em = tmp("em.mlcur");
    ok(&[
        "fit",
        "--samples",
        data.to_str().unwrap(),
        "-k",
        "2",
        "--method",
        "em",
        "--out",
        em.to_str().unwrap(),
        "-q",
    ]);
    assert!(ok(&["inspect", em.to_str().unwrap()]).contains("softmax gating"));
}

#[test]
fn bad_input_names_the_problem_and_writes_no_model() {
    let data = tmp("nan.npz");
    write_samples(&data, 100, Some((42, f64::NAN)));
    let model = tmp("never.mlcur");
    let err = fails(&[
        "fit",
        "--samples",
        data.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "-q",
    ]);
    assert!(err.contains("samples: row 42, column 1 is NaN"), "{err}");
    assert!(!model.exists());

    let good = tmp("good.npz");
    write_samples(&good, 100, None);
    let err = fails(&[
        "fit",
        "--samples",
        good.to_str().unwrap(),
        "--samples-name",
        "weights",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(err.contains("no array 'weights' (the archive has: contexts, samples)"), "{err}");

    let err = fails(&[
        "fit",
        "--samples",
        good.to_str().unwrap(),
        "-k",
        "8",
        "--n-eff",
        "20",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(err.contains("exceeds N = 100") && err.contains("--adjust-n-eff"), "{err}");
    assert!(!model.exists());

    let text = tmp("text.npz");
    std::fs::write(&text, "contexts,samples\n1,2\n").unwrap();
    let err =
        fails(&["fit", "--samples", text.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    assert!(err.contains("not an .npz archive"), "{err}");

    let corrupt = tmp("corrupt.mlcur");
    std::fs::write(&corrupt, b"\x89MLCUR\r\n\x01\x00").unwrap();
    let err = fails(&["inspect", corrupt.to_str().unwrap()]);
    assert!(err.contains("truncated"), "{err}");

    let err = fails(&[
        "fit",
        "--samples",
        good.to_str().unwrap(),
        "--n-eff",
        "lots",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(err.contains("--n-eff 'lots'"), "{err}");
    assert!(!model.exists());
}

#[test]
fn demonstrations_become_a_promp_model() {
    // 30 demonstrations of 2 joints with different lengths: q_j(t) = context * sin(pi z) + j z.
    let mut traj = Vec::new();
    let mut lengths = Vec::new();
    let mut contexts = Vec::new();
    for i in 0..30 {
        let t = 40 + (i * 7) % 25;
        let c = i as f64 / 30.0;
        for k in 0..t {
            let z = k as f64 / (t - 1) as f64;
            traj.push(c * (std::f64::consts::PI * z).sin());
            traj.push(z);
        }
        lengths.push(t as f64);
        contexts.push(c);
    }
    let rows = traj.len() / 2;
    let path = tmp("demos.npz");
    std::fs::write(
        &path,
        npy::npz_bytes(&[
            ("trajectories", rows, 2, &traj),
            ("lengths", 30, 1, &lengths),
            ("contexts", 30, 1, &contexts),
        ]),
    )
    .unwrap();
    let model = tmp("promp.mlcur");
    let out = ok(&[
        "fit",
        "--demos",
        path.to_str().unwrap(),
        "-k",
        "1",
        "--n-eff",
        "0.9",
        "--basis",
        "10",
        "--sample-period",
        "0.01",
        "--scalar",
        "f32",
        "--no-covariance",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(out.contains("promp      2 joints x 10 basis functions"), "{out}");
    let info = ok(&["inspect", model.to_str().unwrap()]);
    assert!(info.contains("ProMP model") && info.contains("K=1 C=1 W=20 S=0 D=2 B=10"), "{info}");

    // The firmware's code path plays the model back close to the demonstrations.
    let bytes = std::fs::read(&model).unwrap();
    let mut m = Box::new(mlcur_core::ProMpModel::<f32, 1, 1, 2, 2, 10, 20, 0>::zeroed());
    m.decode_into(&bytes).unwrap();
    let (mut q, mut qd) = (vec![[0.0f32; 2]; 11], vec![[0.0f32; 2]; 11]);
    m.trajectory(&[0.5], None, &mut q, &mut qd).unwrap();
    for (k, p) in q.iter().enumerate() {
        let z = k as f64 / 10.0;
        assert!((p[0] as f64 - 0.5 * (std::f64::consts::PI * z).sin()).abs() < 0.03, "{k}: {p:?}");
        assert!((p[1] as f64 - z).abs() < 0.03, "{k}: {p:?}");
    }
}

/// `fit --samples` on contexts (N x C) and samples (N x W): stdout or stderr, whether a model was
/// written, and its bytes' finiteness checked through `inspect`.
fn fit_table_row(name: &str, c: Mat<f64>, w: Mat<f64>, extra: &[&str]) -> (bool, String) {
    let data = tmp(&format!("{name}.npz"));
    let cc: Vec<f64> = (0..c.nrows())
        .flat_map(|i| (0..c.ncols()).map(move |j| (i, j)))
        .map(|(i, j)| c[(i, j)])
        .collect();
    let ww: Vec<f64> = (0..w.nrows())
        .flat_map(|i| (0..w.ncols()).map(move |j| (i, j)))
        .map(|(i, j)| w[(i, j)])
        .collect();
    let bytes = npy::npz_bytes(&[
        ("contexts", c.nrows(), c.ncols(), &cc),
        ("samples", w.nrows(), w.ncols(), &ww),
    ]);
    std::fs::write(&data, bytes).unwrap();
    let model = tmp(&format!("{name}.mlcur"));
    let _ = std::fs::remove_file(&model);
    let mut args =
        vec!["fit", "--samples", data.to_str().unwrap(), "--out", model.to_str().unwrap(), "-q"];
    args.extend_from_slice(extra);
    let out = run(&args);
    let text =
        String::from_utf8_lossy(if out.status.success() { &out.stdout } else { &out.stderr })
            .into_owned();
    if out.status.success() {
        // Written, complete, and every value finite (the core's decoder checks that).
        let shown = ok(&["inspect", model.to_str().unwrap()]);
        assert!(shown.contains("dimensions") && shown.contains("ok"), "{shown}");
    } else {
        assert!(!model.exists(), "{name}: a failed fit left a model file");
    }
    (out.status.success(), text)
}

fn two_modes(n: usize, c: usize) -> (Mat<f64>, Mat<f64>) {
    let ctx = Mat::from_fn(n, c, |i, j| ((i * (j + 3)) % 29) as f64 / 29.0);
    let w = Mat::from_fn(n, 2, |i, j| {
        let s = if i % 10 < 7 { 1.0 } else { -1.0 };
        s * (1.0 + (0..c).map(|k| ctx[(i, k)]).sum::<f64>()) * (j + 1) as f64
            + 0.01 * ((i * 7 + j) % 5) as f64
    });
    (ctx, w)
}

#[test]
fn training_inputs_table() {
    // Each row of docs/bad-inputs.md: an error that names the problem, or a finite, usable model.
    let (c, mut w) = two_modes(100, 1);
    w[(10, 0)] = f64::INFINITY;
    let (okay, msg) = fit_table_row("inf", c, w, &[]);
    assert!(!okay && msg.contains("samples: row 10, column 0 is inf"), "{msg}");

    let (c, w) = two_modes(100, 1);
    let short = Mat::from_fn(90, 2, |i, j| w[(i, j)]);
    let (okay, msg) = fit_table_row("mismatched", c, short, &[]);
    assert!(!okay && msg.contains("100") && msg.contains("90"), "{msg}");

    let (c, w) = two_modes(3, 1);
    let (okay, msg) = fit_table_row("few", c, w, &["-k", "5"]);
    assert!(!okay && msg.contains("3 samples") && msg.contains("5 components"), "{msg}");

    let c = Mat::from_fn(100, 1, |_, _| 0.5);
    let w = Mat::from_fn(100, 2, |_, j| j as f64);
    let (okay, msg) = fit_table_row("duplicated", c, w, &["-k", "2"]);
    assert!(okay, "duplicated samples: {msg}");

    let (c1, w) = two_modes(100, 1);
    let c = Mat::from_fn(100, 2, |i, j| if j == 0 { c1[(i, 0)] } else { 3.0 });
    let (okay, msg) = fit_table_row("constant-context", c, w, &["-k", "2"]);
    assert!(okay, "constant context dimension: {msg}");

    let (_, w) = two_modes(100, 1);
    let (okay, msg) = fit_table_row("no-context", Mat::zeros(100, 0), w, &["-k", "2"]);
    assert!(okay, "zero-dimensional context: {msg}");

    let (c, w) = two_modes(100, 1);
    let huge = Mat::from_fn(100, 2, |i, j| 1e8 * w[(i, j)]);
    let (okay, msg) =
        fit_table_row("huge", Mat::from_fn(100, 1, |i, _| 1e8 * c[(i, 0)]), huge, &["-k", "2"]);
    assert!(okay, "magnitudes of 1e8: {msg}");

    let (c, w) = two_modes(100, 1);
    let (okay, msg) = fit_table_row("n-eff", c, w, &["-k", "1", "--n-eff", "500"]);
    assert!(!okay && msg.contains("exceeds N = 100"), "{msg}");

    let empty = tmp("empty.npz");
    std::fs::write(&empty, b"").unwrap();
    let model = tmp("empty.mlcur");
    let msg =
        fails(&["fit", "--samples", empty.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    assert!(msg.contains("empty.npz") && msg.contains("not an .npz archive"), "{msg}");
    assert!(!model.exists());

    // A demonstration of one time step.
    let demos = tmp("one-step.npz");
    let mut list: Vec<mlcur_train::Demonstration> = (0..20)
        .map(|i| mlcur_train::Demonstration {
            trajectory: Mat::from_fn(10, 2, |t, j| (t * (j + 1)) as f64 * 0.1 + i as f64 * 0.01),
            timestamps: None,
            context: vec![i as f64 / 20.0],
        })
        .collect();
    list[5].trajectory = Mat::from_fn(1, 2, |_, j| j as f64);
    std::fs::write(&demos, mlcur_train::data::demos_to_npz_bytes(&list)).unwrap();
    let out = run(&[
        "fit",
        "--demos",
        demos.to_str().unwrap(),
        "-k",
        "2",
        "--basis",
        "4",
        "--out",
        model.to_str().unwrap(),
        "-q",
    ]);
    let msg = String::from_utf8_lossy(if out.status.success() { &out.stdout } else { &out.stderr })
        .into_owned();
    assert!(out.status.success(), "a one-step demonstration: {msg}");
    if !out.status.success() {
        assert!(msg.contains("demonstration 5") || msg.contains("row 5"), "{msg}");
        assert!(!model.exists());
    }
}

#[test]
fn output_into_a_closed_pipe_ends_quietly() {
    // `mlcur-train demo | head -1`: far more output than a pipe buffers, and the reader gone.
    let model = tmp("pipe.mlcur");
    let mut child = bin()
        .args(["demo", "--out", model.to_str().unwrap(), "--steps", "100000"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "status {:?}: {stderr}", out.status);
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn the_summary_says_what_the_gating_was_fitted_to_and_em_refuses_the_option() {
    let data = tmp("gating.npz");
    write_samples(&data, 400, None);
    let d = data.to_str().unwrap();
    let (paper, refit) = (tmp("gating-paper.mlcur"), tmp("gating-refit.mlcur"));
    let fit = |out: &Path, extra: &[&str]| {
        let mut args = vec!["fit", "--samples", d, "-k", "2", "--out", out.to_str().unwrap()];
        args.extend_from_slice(extra);
        ok(&args)
    };
    let summary = fit(&paper, &["--gating", "curricula"]);
    assert!(summary.contains("gating     context Gaussians fitted to the curricula"), "{summary}");
    let summary = fit(&refit, &["--gating", "responsibilities"]);
    assert!(summary.contains("refitted to the demonstrations each expert explains"), "{summary}");
    assert_ne!(std::fs::read(&paper).unwrap(), std::fs::read(&refit).unwrap());
    let json = fit(&refit, &["--gating", "responsibilities", "--json"]);
    assert!(json.contains("\"gating\": \"responsibilities\""), "{json}");
    // Widened: a third model, neither the paper's nor the refit's.
    let widened = tmp("gating-widened.mlcur");
    let summary = fit(&widened, &["--gating", "widened"]);
    assert!(summary.contains("curricula with a share of 0.1 of the demonstrations"), "{summary}");
    let bytes = std::fs::read(&widened).unwrap();
    assert!(bytes != std::fs::read(&paper).unwrap() && bytes != std::fs::read(&refit).unwrap());
    // Widened is the default: the same model, and the summary says it is the default.
    let default = tmp("gating-default.mlcur");
    let summary = fit(&default, &[]);
    assert!(summary.contains("(the default, not the paper's: --gating curricula)"), "{summary}");
    assert_eq!(std::fs::read(&default).unwrap(), bytes);
    let em = tmp("gating-em.mlcur");
    let err = fails(&[
        "fit",
        "--samples",
        d,
        "--method",
        "em",
        "--gating",
        "responsibilities",
        "--out",
        em.to_str().unwrap(),
    ]);
    assert!(err.contains("--gating are ML-Cur options"), "{err}");
    assert!(!em.exists());
}
