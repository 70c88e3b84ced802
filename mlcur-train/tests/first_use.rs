//! What a new user meets first, from the README and `--help` alone: how a folder of CSV
//! demonstrations pairs with its contexts, hints that name real flags, refusals that say why,
//! the summary's account of what the fit did, `-q`, and `demo` anywhere.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use faer::Mat;
use mlcur_train::SampleSet;
use mlcur_train::data::{self, Pairing};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mlcur-train"))
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mlcur-first-use-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn text(out: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr))
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    assert!(out.status.success(), "{args:?}: {}", text(&out));
    String::from_utf8(out.stdout).unwrap()
}

/// A run that succeeds, with stdout and stderr (warnings go to stderr).
fn ok_all(args: &[&str]) -> String {
    let out = run(args);
    assert!(out.status.success(), "{args:?}: {}", text(&out));
    text(&out)
}

fn fails(args: &[&str]) -> String {
    let out = run(args);
    assert!(!out.status.success(), "{args:?} should fail: {}", text(&out));
    text(&out)
}

/// A folder of demonstrations `names[i]`, each a constant trajectory of value `values[i]` (2
/// joints, 30 steps), with `contexts.csv` holding `context_rows` (a header first).
fn demo_folder(dir: &str, names: &[&str], values: &[f64], contexts: &str) -> PathBuf {
    let dir = tmp(dir);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for (name, v) in names.iter().zip(values) {
        let rows: String = (0..30).map(|t| format!("{},{}\n", v + 0.001 * t as f64, -v)).collect();
        std::fs::write(dir.join(name), format!("q0,q1\n{rows}")).unwrap();
    }
    std::fs::write(dir.join("contexts.csv"), contexts).unwrap();
    dir
}

#[test]
fn csv_demonstrations_pair_with_contexts_in_natural_order_or_by_a_file_column() {
    // d1 .. d12: lexicographic order would put d10, d11, d12 before d2.
    let names: Vec<String> = (1..=12).map(|i| format!("d{i}.csv")).collect();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    let values: Vec<f64> = (1..=12).map(f64::from).collect();
    let contexts: String =
        std::iter::once("c\n".to_string()).chain((1..=12).map(|i| format!("{i}\n"))).collect();
    let dir = demo_folder("natural", &names, &values, &contexts);
    let read = data::read_csv_demos(&dir).unwrap();
    assert_eq!(read.pairing, Pairing::NaturalOrder);
    for (i, d) in read.demos.iter().enumerate() {
        assert_eq!(d.context, vec![(i + 1) as f64], "row {}", i + 1);
        assert_eq!(d.trajectory[(0, 0)], d.context[0], "row {} got another file", i + 1);
    }
    // The summary says how the files were paired.
    let model = tmp("natural.mlcur");
    let out = ok(&[
        "fit",
        "--demos",
        dir.to_str().unwrap(),
        "-k",
        "1",
        "--basis",
        "4",
        "--out",
        model.to_str().unwrap(),
    ]);
    assert!(
        out.contains("12 files paired with the rows of contexts.csv in natural order")
            && out.contains("row 1 d1.csv, row 12 d12.csv"),
        "{out}"
    );

    // Names natural order cannot tell apart are refused.
    let dir = demo_folder("ambiguous", &["d5.csv", "d05.csv"], &[1.0, 2.0], "c\n1\n2\n");
    let err = fails(&["fit", "--demos", dir.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    assert!(err.contains("d05.csv and d5.csv have the same place in natural order"), "{err}");
    assert!(err.contains("'file' column"), "{err}");

    // A 'file' column pairs explicitly, in any order of rows.
    let dir = demo_folder(
        "column",
        &["left.csv", "right.csv", "up.csv"],
        &[1.0, 2.0, 3.0],
        "c,file\n3,up.csv\n1,left.csv\n2,right.csv\n",
    );
    let read = data::read_csv_demos(&dir).unwrap();
    assert_eq!(read.pairing, Pairing::FileColumn);
    for d in &read.demos {
        assert_eq!(d.trajectory[(0, 0)], d.context[0]);
        assert_eq!(d.trajectory.ncols(), 2);
    }
    assert_eq!(read.demos[0].context.len(), 1, "the file column is not a context");
    // ... and names every mistake in it.
    for (contexts, want) in [
        ("c,file\n1,left.csv\n2,right.csv\n3,down.csv\n", "row 3 names the file 'down.csv'"),
        ("c,file\n1,left.csv\n2,left.csv\n3,up.csv\n", "row 2 names 'left.csv' a second time"),
        ("c,file\n1,left.csv\n2,right.csv\n", "no row names up.csv"),
    ] {
        std::fs::write(dir.join("contexts.csv"), contexts).unwrap();
        let err = data::read_csv_demos(&dir).unwrap_err().to_string();
        assert!(err.contains(want), "{contexts:?}: {err}");
    }
}

/// The long flags `mlcur-train SUB --help` lists.
fn flags_of(sub: &str) -> BTreeSet<String> {
    flags_in(&ok(&[sub, "--help"]))
}

fn flags_in(s: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let b = s.as_bytes();
    let mut i = 0;
    while let Some(at) = s[i..].find("--") {
        let start = i + at + 2;
        let len = b[start..]
            .iter()
            .take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || **c == b'-')
            .count();
        // A flag starts with a letter ("--" alone or "---" is not one).
        if len > 0 && b[start].is_ascii_lowercase() && (i + at == 0 || b[i + at - 1] != b'-') {
            out.insert(format!("--{}", s[start..start + len].trim_end_matches('-')));
        }
        i = start + len.max(1);
        if i >= s.len() {
            break;
        }
    }
    out
}

fn write_set(path: &Path, n: usize) {
    write_scaled_set(path, n, 1.0)
}

/// [`write_set`] with the samples times `scale`.
fn write_scaled_set(path: &Path, n: usize, scale: f64) {
    let c = Mat::from_fn(n, 1, |i, _| (i % 17) as f64 / 17.0);
    let w = Mat::from_fn(n, 2, |i, j| {
        scale
            * ((if i % 3 == 0 { 1.0 } else { -1.0 }) * (1.0 + c[(i, 0)]) * (j + 1) as f64
                + 0.01 * ((i * 7 + j) % 5) as f64)
    });
    std::fs::write(path, SampleSet { contexts: c, samples: w }.to_npz_bytes()).unwrap();
}

#[test]
fn every_hint_names_flags_of_the_command_that_printed_it() {
    let set = tmp("hints.npz");
    write_set(&set, 60);
    let s = set.to_str().unwrap();
    let model = tmp("hints.mlcur");
    let m = model.to_str().unwrap();
    let fw = tmp("hints-fw.mlcur");
    let f = fw.to_str().unwrap();
    ok(&["fit", "--samples", s, "-k", "2", "--out", m]);
    ok(&[
        "convert",
        "--model",
        m,
        "--scalar",
        "f32",
        "--no-covariance",
        "--no-log-det",
        "--out",
        f,
    ]);
    let csv = tmp("hints.csv");
    std::fs::write(&csv, "1,2\n").unwrap();
    let c = csv.to_str().unwrap();
    // Magnitudes whose squares overflow: the objective cannot stay finite.
    let huge = tmp("huge.npz");
    write_scaled_set(&huge, 60, 1e200);
    let h = huge.to_str().unwrap();
    let demos = tmp("hints-demos.npz");
    let demo = |v: f64| mlcur_train::Demonstration {
        trajectory: Mat::from_fn(20, 1, |t, _| v + 0.01 * t as f64),
        timestamps: None,
        context: vec![v],
    };
    std::fs::write(&demos, data::demos_to_npz_bytes(&[demo(0.0), demo(1.0), demo(2.0)])).unwrap();
    let d = demos.to_str().unwrap();
    let network = tmp("hints.safetensors");
    let n = network.to_str().unwrap();
    // Every failure or warning that names a flag, with its subcommand.
    let cases: Vec<(&str, Vec<&str>)> = vec![
        ("fit", vec!["fit", "--samples", s, "--max-memory", "1K", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--out", m, "--trace", "/nonexistent/t.csv"]),
        (
            "fit",
            vec![
                "fit",
                "--demos",
                d,
                "-k",
                "1",
                "--scalar",
                "f32",
                "--bandwidth-factor",
                "1e39",
                "--out",
                m,
            ],
        ),
        ("demo", vec!["demo", "--steps", "1000000"]),
        ("fit", vec!["fit", "--samples", c, "--out", m]),
        ("fit", vec!["fit", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "-k", "8", "--n-eff", "20", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--n-eff", "lots", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--n-eff", "2.5", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--method", "em", "--alpha", "1", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--alpha", "1", "--n-eff", "5", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "-k", "2", "--n-eff", "50%", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--max-iter", "1", "--out", m]),
        ("fit", vec!["fit", "--samples", h, "--out", m]),
        ("fit", vec!["fit", "--samples", h, "--method", "em", "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--out", m, "--trace", m]),
        ("predict", vec!["predict", "--model", f, "--contexts", c, "--peak", "--out", c]),
        ("predict", vec!["predict", "--model", f, "--contexts", c, "--sample", "--out", c]),
        ("eval", vec!["eval", "--data", s]),
        ("eval", vec!["eval", "--model", m, "--data", c]),
        ("eval", vec!["eval", "--knn", "1", "--train", c, "--data", s]),
        ("fit", vec!["fit", "--samples", s, "--method", "em", "--curricula", c, "--out", m]),
        ("fit", vec!["fit", "--samples", s, "--curricula", m, "--out", c]),
        ("predict", vec!["predict", "--model", f, "--contexts", c, "--trajectory", "--out", c]),
        ("eval", vec!["eval", "--demos", s]),
        // The network learners' options with a mixture learner, and the mixtures' options
        // with a network learner.
        (
            "fit",
            vec![
                "fit",
                "--samples",
                s,
                "--method",
                "em",
                "--hidden",
                "8",
                "--learning-rate",
                "0.1",
                "--epochs",
                "3",
                "--batch-size",
                "4",
                "--validation",
                "0.1",
                "--patience",
                "3",
                "--couplings",
                "2",
                "--out",
                m,
            ],
        ),
        (
            "fit",
            vec![
                "fit",
                "--samples",
                s,
                "--method",
                "mdn",
                "--ablation",
                "no-data-weights",
                "--alpha",
                "1",
                "--adjust-n-eff",
                "--init",
                "random",
                "--n-init",
                "2",
                "--no-covariance",
                "--scalar",
                "f32",
                "--max-iter",
                "3",
                "--couplings",
                "2",
                "--out",
                n,
            ],
        ),
        ("fit", vec!["fit", "--samples", s, "--method", "eim", "--n-eff", "10%", "--out", m]),
    ];
    let subs = ["fit", "predict", "eval", "inspect", "convert", "synth", "demo"];
    let mut named = BTreeSet::new();
    for (sub, args) in &cases {
        let out = text(&run(args));
        // The printing subcommand's flags, and those of any subcommand the message names.
        let mut known = flags_of(sub);
        for other in subs.iter().filter(|s| out.contains(&format!("mlcur-train {s}"))) {
            known.extend(flags_of(other));
        }
        let used = flags_in(&out);
        assert!(!used.is_empty(), "{args:?} names no flag: {out}");
        for flag in &used {
            assert!(
                known.contains(flag),
                "{args:?} names {flag}, which `{sub}` (and no subcommand it names) lacks: {out}"
            );
        }
        named.extend(used);
    }
    // Every flag a message in the sources names is one some subcommand has, and one of the
    // cases above prints it.
    let all: BTreeSet<String> = subs.iter().flat_map(|s| flags_of(s)).collect();
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut stack = vec![src];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            let code = std::fs::read_to_string(&p).unwrap();
            for (line, l) in code.lines().enumerate() {
                let l = l.trim_start();
                if l.starts_with("//") || l.starts_with("#[") || !l.contains('"') {
                    continue;
                }
                for flag in flags_in(l) {
                    assert!(all.contains(&flag), "{}:{}: no flag {flag}", p.display(), line + 1);
                    if flag != "--help" {
                        assert!(
                            named.contains(&flag),
                            "{}:{}: no test case prints the message naming {flag}",
                            p.display(),
                            line + 1
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn sampling_a_model_without_covariances_is_refused() {
    let set = tmp("sample.npz");
    write_set(&set, 60);
    let (model, fw) = (tmp("sample.mlcur"), tmp("sample-fw.mlcur"));
    ok(&["fit", "--samples", set.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    ok(&[
        "convert",
        "--model",
        model.to_str().unwrap(),
        "--scalar",
        "f64",
        "--no-covariance",
        "--out",
        fw.to_str().unwrap(),
    ]);
    let ctx = tmp("sample-contexts.csv");
    std::fs::write(&ctx, "0.5\n0.25\n").unwrap();
    let out = tmp("samples.csv");
    let _ = std::fs::remove_file(&out);
    let err = fails(&[
        "predict",
        "--model",
        fw.to_str().unwrap(),
        "--contexts",
        ctx.to_str().unwrap(),
        "--sample",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(err.contains("no expert covariances") && err.contains("--no-covariance"), "{err}");
    assert!(!out.exists(), "a refused prediction wrote {}", out.display());
    // With covariances the draws differ from the means.
    let (means, draws) = (tmp("means.csv"), tmp("draws.csv"));
    let m = model.to_str().unwrap();
    let c = ctx.to_str().unwrap();
    ok(&["predict", "--model", m, "--contexts", c, "--out", means.to_str().unwrap()]);
    ok(&["predict", "--model", m, "--contexts", c, "--sample", "--out", draws.to_str().unwrap()]);
    assert_ne!(std::fs::read(&means).unwrap(), std::fs::read(&draws).unwrap());
}

#[test]
fn one_component_is_one_fit_over_all_the_data_unless_told_otherwise() {
    let set = tmp("k1.npz");
    write_set(&set, 7);
    let model = tmp("k1.mlcur");
    let (s, m) = (set.to_str().unwrap(), model.to_str().unwrap());
    let out = ok(&["fit", "--samples", s, "-k", "1", "--out", m]);
    assert!(out.contains("every sample weighted equally") && out.contains("default for K = 1"));
    assert!(out.contains("effective samples      7.0 of 7"), "{out}");
    // Its mean is the plain least-squares fit of w on [c, 1].
    let data = SampleSet::from_file(&set, "contexts", "samples").unwrap();
    let fitted = mlcur_train::MixtureModel::load(&model).unwrap();
    // Least squares on one context: slope = cov(c, w) / var(c), through the means.
    let n = data.len() as f64;
    let c: Vec<f64> = (0..data.len()).map(|i| data.contexts[(i, 0)]).collect();
    let c_mean = c.iter().sum::<f64>() / n;
    let (_, w) = fitted.predict(&[0.3]);
    for j in 0..2 {
        let y: Vec<f64> = (0..data.len()).map(|i| data.samples[(i, j)]).collect();
        let y_mean = y.iter().sum::<f64>() / n;
        let cov: f64 = c.iter().zip(&y).map(|(a, b)| (a - c_mean) * (b - y_mean)).sum();
        let var: f64 = c.iter().map(|a| (a - c_mean).powi(2)).sum();
        let want = y_mean + cov / var * (0.3 - c_mean);
        assert!((w[j] - want).abs() < 1e-6, "output {j}: {} against {want}", w[j]);
    }
    // An explicit n_eff still lets the single component ignore data.
    let out = ok(&["fit", "--samples", s, "-k", "1", "--n-eff", "3", "--out", m]);
    assert!(out.contains("n_eff      3.0 per component (of N = 7)"), "{out}");
}

#[test]
fn an_alpha_at_its_bound_is_reported_in_the_summary_and_the_trace() {
    let set = tmp("bound.npz");
    write_set(&set, 60);
    let (model, trace) = (tmp("bound.mlcur"), tmp("bound.csv"));
    let out = ok_all(&[
        "fit",
        "--samples",
        set.to_str().unwrap(),
        "-k",
        "2",
        "--n-eff",
        "50%",
        "--out",
        model.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(out.contains("(upper bound)") && out.contains("alpha at its upper bound"), "{out}");
    let csv = std::fs::read_to_string(&trace).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let last: Vec<&str> = csv.lines().last().unwrap().split(',').collect();
    let at = header.iter().position(|h| *h == "alpha_at_bound_0").expect("a bound column");
    assert!(last[at..at + 2].contains(&"1"), "{csv}");
    // Without a bound the columns read 0.
    let out = ok(&[
        "fit",
        "--samples",
        set.to_str().unwrap(),
        "-k",
        "2",
        "--n-eff",
        "5",
        "--out",
        model.to_str().unwrap(),
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(!out.contains("upper bound"), "{out}");
    let csv = std::fs::read_to_string(&trace).unwrap();
    assert!(csv.lines().last().unwrap().ends_with(",0,0"), "{csv}");
}

#[test]
fn the_summary_explains_ml_curs_log_likelihood() {
    let set = tmp("ll.npz");
    write_set(&set, 60);
    let model = tmp("ll.mlcur");
    let out = ok(&["fit", "--samples", set.to_str().unwrap(), "--out", model.to_str().unwrap()]);
    assert!(out.contains("ignores the rest on purpose") && out.contains("not this number"));
    // The method as --method names it, and the default start, as the summary reports it.
    assert!(out.contains("method     mlcur, K = 2, seed 0,"), "{out}");
    let init = mlcur_train::DEFAULT_INIT.label();
    assert!(out.contains(&format!("seed 0, one {init} start\n")), "{out}");
    // The default gating is not the paper's, and the summary says how to get the paper's.
    assert!(out.contains("(the default, not the paper's: --gating curricula)"), "{out}");
    // Another start kind, named as --help names it.
    let (s, m) = (set.to_str().unwrap(), model.to_str().unwrap());
    let out =
        ok(&["fit", "--samples", s, "--out", m, "--init", "kmeans-residuals", "--n-init", "2"]);
    assert!(out.contains("2 starts (2 k-means++ on residuals), kept #"), "{out}");
    let out = ok(&["fit", "--samples", s, "--out", m, "--init", "kmeans", "--n-init", "3"]);
    assert!(out.contains("3 starts (3 k-means++), kept #"), "{out}");
    let out = ok(&["eval", "--model", model.to_str().unwrap(), "--data", set.to_str().unwrap()]);
    assert!(out.contains("ignores the rest on purpose") && out.contains("median"), "{out}");
}

#[test]
fn quiet_prints_nothing_but_warnings() {
    let set = tmp("quiet.npz");
    write_set(&set, 60);
    let model = tmp("quiet.mlcur");
    let (s, m) = (set.to_str().unwrap(), model.to_str().unwrap());
    let out = run(&["fit", "--samples", s, "--out", m, "-q"]);
    assert!(
        out.status.success() && out.stdout.is_empty() && out.stderr.is_empty(),
        "{}",
        text(&out)
    );
    let out = run(&["fit", "--samples", s, "-k", "2", "--n-eff", "50%", "--out", m, "-q"]);
    assert!(out.status.success() && out.stdout.is_empty(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("warning: alpha at its upper bound"));
}

#[test]
fn demo_runs_in_any_folder_and_writes_only_when_asked() {
    let dir = tmp("elsewhere");
    std::fs::create_dir_all(&dir).unwrap();
    let out = bin().arg("demo").current_dir(&dir).output().unwrap();
    assert!(out.status.success(), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("joint positions [rad]"));
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "demo wrote into the folder");
    let file = dir.join("demo.mlcur");
    let out = bin().args(["demo", "--out", "demo.mlcur"]).current_dir(&dir).output().unwrap();
    assert!(out.status.success() && file.exists(), "{}", text(&out));
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/panda-synthetic-f32.mlcur");
    assert_eq!(std::fs::read(file).unwrap(), std::fs::read(shipped).unwrap());
}

#[test]
fn outputs_are_written_whole_or_not_at_all() {
    let set = tmp("outputs.npz");
    write_set(&set, 60);
    let s = set.to_str().unwrap();
    let model = tmp("outputs.mlcur");
    let _ = std::fs::remove_file(&model);
    // A trace that cannot be written: no model either.
    let err = fails(&[
        "fit",
        "--samples",
        s,
        "--out",
        model.to_str().unwrap(),
        "--trace",
        "/nonexistent-folder/t.csv",
    ]);
    assert!(err.contains("--trace /nonexistent-folder/t.csv"), "{err}");
    assert!(err.contains("its folder does not exist"), "{err}");
    assert!(!model.exists(), "the model was written though the trace failed");
    // The trace on the model's path, spelled two ways: refused before fitting.
    let dir = model.parent().unwrap();
    let spelled = dir.join(".").join("outputs.mlcur");
    for trace in [model.clone(), spelled] {
        let err = fails(&[
            "fit",
            "--samples",
            s,
            "--out",
            model.to_str().unwrap(),
            "--trace",
            trace.to_str().unwrap(),
        ]);
        assert!(err.contains("--trace and --out name the same file"), "{err}");
        assert!(!model.exists());
    }
    // A model that cannot be written leaves no trace behind.
    let trace = tmp("outputs-trace.csv");
    let _ = std::fs::remove_file(&trace);
    fails(&[
        "fit",
        "--samples",
        s,
        "--out",
        "/nonexistent-folder/m.mlcur",
        "--trace",
        trace.to_str().unwrap(),
    ]);
    assert!(!trace.exists(), "a trace was left for a model that was not written");
    // Absurd restart counts are refused, not allocated.
    let err = fails(&["fit", "--samples", s, "--n-init", "18446744073709551615", "--out", "x"]);
    assert!(err.contains("n-init") && err.contains("at most 10000"), "{err}");
}
