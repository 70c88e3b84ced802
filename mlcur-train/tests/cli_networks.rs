//! `mlcur-train` with the network learners and EIM: fit, predict, eval, inspect, their files
//! byte for byte under any thread count (the default one included), and the options each
//! refuses.

use std::path::Path;

use faer::Mat;
use mlcur_train::SampleSet;

#[path = "common/cli.rs"]
mod cli;
use cli::{bin, fails, ok, tmp};

/// Two linear modes over a 1-D context, as an .npz.
fn write_samples(path: &Path, n: usize) {
    let c = Mat::from_fn(n, 1, |i, _| (i % 97) as f64 / 97.0);
    let w = Mat::from_fn(n, 2, |i, j| {
        let base = if i % 10 < 7 { 1.0 + c[(i, 0)] } else { -1.0 - c[(i, 0)] };
        base * (j + 1) as f64 + 0.01 * ((i * 13 + j * 7) % 11) as f64
    });
    std::fs::write(path, SampleSet { contexts: c, samples: w }.to_npz_bytes()).unwrap();
}

fn fit_with_threads(threads: &str, args: &[&str]) -> Vec<u8> {
    let out = bin().env("RAYON_NUM_THREADS", threads).args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    let at = args.iter().position(|a| *a == "--out").unwrap() + 1;
    std::fs::read(args[at]).unwrap()
}

#[test]
fn each_method_fits_predicts_evaluates_and_inspects() {
    let data = tmp("train.npz");
    write_samples(&data, 300);
    let d = data.to_str().unwrap();
    let contexts = tmp("contexts.npy");
    let ctx: Vec<f64> = (0..5).map(|i| i as f64 / 5.0).collect();
    std::fs::write(&contexts, mlcur_train::data::npy::npy_bytes(5, 1, &ctx)).unwrap();
    let c = contexts.to_str().unwrap();
    for (method, file, extra) in [
        ("mdn", "m.safetensors", &["-k", "2", "--epochs", "40"][..]),
        ("flow", "f.safetensors", &["--epochs", "40", "--couplings", "2"][..]),
        ("eim", "e.mlcur", &["-k", "2", "--max-iter", "3"][..]),
    ] {
        let model = tmp(file);
        let m = model.to_str().unwrap();
        let mut args = vec!["fit", "--samples", d, "--method", method, "--out", m];
        args.extend_from_slice(extra);
        let one = fit_with_threads("1", &args);
        let two = fit_with_threads("2", &args);
        assert!(one == two, "{method}: the file depends on the thread count");
        let out = bin().env_remove("RAYON_NUM_THREADS").args(&args).output().unwrap();
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(std::fs::read(m).unwrap() == one, "{method}: the default thread count differs");
        let summary = String::from_utf8(out.stdout).unwrap();
        assert!(summary.contains(&format!("method     {method}")), "{summary}");
        let out = tmp(&format!("{method}-pred.npz"));
        ok(&["predict", "--model", m, "--contexts", c, "--out", out.to_str().unwrap()]);
        ok(&[
            "predict",
            "--model",
            m,
            "--contexts",
            c,
            "--sample",
            "--seed",
            "3",
            "--out",
            out.to_str().unwrap(),
        ]);
        let eval = ok(&["eval", "--model", m, "--data", d, "--json"]);
        let v: serde_json::Value = serde_json::from_str(&eval).unwrap();
        assert!(v["mean_error"].as_f64().unwrap().is_finite(), "{eval}");
        let inspect = ok(&["inspect", m]);
        assert!(inspect.contains("W=2"), "{inspect}");
    }
    // A flow has no components to pick a peak from; the message names the flag.
    let err = fails(&[
        "predict",
        "--model",
        tmp("f.safetensors").to_str().unwrap(),
        "--contexts",
        c,
        "--peak",
        "--out",
        tmp("x.npy").to_str().unwrap(),
    ]);
    assert!(err.contains("--peak") && err.contains("flow"), "{err}");
}

#[test]
fn options_of_other_learners_are_refused_by_name() {
    let data = tmp("opts.npz");
    write_samples(&data, 100);
    let d = data.to_str().unwrap();
    let out = tmp("opts.safetensors");
    let o = out.to_str().unwrap();
    let cases: [(&[&str], &[&str]); 6] = [
        (&["--method", "mdn", "--n-eff", "10%"], &["--n-eff", "--method mdn"]),
        (&["--method", "flow", "-k", "3"], &["-k"]),
        (&["--method", "mdn", "--couplings", "3"], &["--couplings"]),
        (&["--method", "em", "--hidden", "8"], &["--hidden", "--method em"]),
        (&["--method", "eim", "--epochs", "8"], &["--epochs"]),
        (&["--method", "mdn", "--hidden", "0"], &["hidden", "width 0"]),
    ];
    for (extra, names) in cases {
        let mut args = vec!["fit", "--samples", d, "--out", o];
        args.extend_from_slice(extra);
        let err = fails(&args);
        for n in names {
            assert!(err.contains(n), "{extra:?}: {err}");
        }
        assert!(!out.exists(), "{extra:?} wrote a model");
    }
    // A host model is not the firmware's file: an .mlcur name is refused.
    let err = fails(&[
        "fit",
        "--samples",
        d,
        "--method",
        "mdn",
        "--out",
        tmp("m.mlcur").to_str().unwrap(),
    ]);
    assert!(err.contains(".safetensors"), "{err}");
}
