//! `mlcur-sim` as a user runs it: `--json` results, `--model` with a file of their own, the
//! refusal of a model made for another task, a rerun that reuses the kept baselines, and the
//! start study's n_eff rows.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_mlcur-sim"))
        .args(args)
        // The binary finds MuJoCo and the scenes under the repository's .mlcur/.
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .expect("mlcur-sim runs")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mlcur-sim-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON document")
}

fn row<'a>(results: &'a serde_json::Value, method: &str) -> &'a serde_json::Value {
    results["rows"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["method"] == method)
        .unwrap_or_else(|| panic!("no row {method} in {results}"))
}

#[test]
fn planar_json_and_a_users_model_file_give_the_same_scores() {
    let dir = tmp("planar");
    let d = dir.to_str().unwrap();
    let fitted = json(&sim(&["planar", "--train", "300", "--test", "60", "--out", d, "--json"]));
    // The JSON on stdout is the results.json written beside the data.
    let written: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("results.json")).unwrap()).unwrap();
    assert_eq!(fitted, written);
    for picture in ["arms.png", "contexts.png", "ablations.png"] {
        assert!(dir.join(picture).metadata().unwrap().len() > 10_000, "{picture}");
    }

    // The run's own ML-Cur file, evaluated as a user's model on the same seed's test targets,
    // scores as the run scored it.
    let model = dir.join("ml-cur-k2.mlcur");
    let other = tmp("planar-model");
    let o = other.to_str().unwrap();
    let args = ["planar", "--train", "300", "--test", "60", "--out", o, "--json", "--model"];
    let users = json(&sim(&[&args[..], &[model.to_str().unwrap()]].concat()));
    let name = format!("{} (K=2)", model.display());
    for metric in ["collision_rate", "mean_distance"] {
        let (a, b) =
            (&row(&fitted, "ML-Cur K=2")["mode"][metric], &row(&users, &name)["mode"][metric]);
        let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
        assert!((a - b).abs() < 1e-9, "{metric}: run {a}, --model {b}");
    }
    assert_eq!(row(&fitted, "1-NN"), row(&users, "1-NN"));
}

#[test]
fn a_model_for_another_task_is_refused_by_name() {
    let dir = tmp("refused");
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/panda-obstacles.mlcur");
    let out =
        sim(&["planar", "--out", dir.to_str().unwrap(), "--model", shipped.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("the planar reacher needs a model from 2 context values")
            && err.contains("this one maps 4 values to 140 ProMP weights"),
        "{err}"
    );
    assert!(!dir.join("results.json").exists(), "nothing is written for a refused model");
}

#[test]
fn panda_evaluates_a_users_model_file_in_mujoco() {
    let dir = tmp("panda");
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/panda-obstacles.mlcur");
    let args = ["panda", "--test", "8", "--out", dir.to_str().unwrap(), "--json", "--model"];
    let results = json(&sim(&[&args[..], &[shipped.to_str().unwrap()]].concat()));
    let name = format!("{} (K=12)", shipped.display());
    let demos = row(&results, "demonstrations");
    assert_eq!(demos["mode"]["collision_rate"], 0.0);
    for method in [name.clone(), format!("{name} peak")] {
        let r = row(&results, &method);
        let collisions = r["mode"]["collision_rate"].as_f64().unwrap();
        let distance = r["mode"]["mean_distance"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&collisions), "{method}: {collisions}");
        // The shipped model reaches the goal: within a few centimetres on average.
        assert!(distance < 0.05, "{method}: mean distance {distance} m");
    }
    assert_eq!(results["config"]["model"], shipped.display().to_string());
}

#[test]
fn panda_starts_both_mixtures_as_init_says_and_records_it() {
    let dir = tmp("panda-init");
    let d = dir.to_str().unwrap();
    let args = ["panda", "--train", "60", "--test", "4", "--out", d, "--json", "-q", "--init"];
    let start = |extra: &[&str]| {
        let results = json(&sim(&[&args[..], extra].concat()));
        (results["config"]["start"].clone(), results["config"]["gating"].clone())
    };
    let one = |init: &str| serde_json::json!({"init": init, "n_init": 1});
    // As shipped unless told: one start and the paper's gating.
    assert_eq!(start(&["kmeans-residuals"]), (one("kmeans-residuals"), "curricula".into()));
    // --default-start takes the learner's gating too; --gating overrides either.
    assert_eq!(start(&["random", "--default-start"]), (one("random"), "widened".into()));
    let given = start(&["random", "--default-start", "--gating", "responsibilities"]);
    assert_eq!(given, (one("random"), "responsibilities".into()));
    let out = sim(&[&args[..], &["bogus"]].concat());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && stderr.contains("kmeans-residuals"), "{stderr}");
}

#[test]
fn table_tennis_keeps_the_baselines_rows_and_a_rerun_reuses_them() {
    let dir = tmp("table-tennis");
    let d = dir.to_str().unwrap();
    let args = ["table-tennis", "--train", "12", "--test", "4", "-k", "1", "--baselines"];
    let run = || sim(&[&args[..], &["--out", d, "--json"]].concat());
    let first = run();
    let again = run();
    assert!(!String::from_utf8_lossy(&first.stderr).contains("kept in"));
    let said = String::from_utf8_lossy(&again.stderr);
    assert!(said.contains("3 baseline rows kept in"), "{said}");
    let (fresh, reused) = (json(&first), json(&again));
    for method in ["EIM K=1", "MDN K=1", "NFlow"] {
        let find = |results: &serde_json::Value| {
            results["rows"][0].as_array().unwrap().iter().find(|r| r["method"] == method).cloned()
        };
        assert!(find(&fresh).is_some(), "no row {method}");
        assert_eq!(find(&fresh), find(&reused), "{method}");
        let name = format!("seed-0-{}.json", mlcur_sim::kept::file_name(method));
        assert!(dir.join("seeds").join(&name).exists(), "{name} is not kept");
    }
}

#[test]
fn planar_starts_runs_ml_cur_at_each_n_eff_and_em_once() {
    let rows = |dir: &Path| -> Vec<serde_json::Value> {
        let text = std::fs::read(dir.join("starts.json")).expect("starts.json written");
        serde_json::from_slice::<serde_json::Value>(&text).unwrap().as_array().unwrap().clone()
    };
    let run = |name: &str, extra: &[&str]| {
        let dir = tmp(name);
        let d = dir.to_str().unwrap();
        let args = ["planar-starts", "--seeds", "1", "--sizes", "300", "--only", "default"];
        let out = sim(&[&args[..], &["--out", d], extra].concat());
        assert!(out.status.success(), "stderr: {}", String::from_utf8_lossy(&out.stderr));
        rows(&dir)
    };
    let default = run("starts-default", &[]);
    let swept = run("starts-n-eff", &["--n-eff", "10%,30"]);
    let pick = |rows: &[serde_json::Value], method: &str, n_eff: &str| -> Vec<serde_json::Value> {
        rows.iter().filter(|r| r["method"] == method && r["n_eff"] == n_eff).cloned().collect()
    };
    // Four shares of the ways, one size: EM once per cell, ML-Cur once per n_eff.
    assert_eq!(swept.len(), 4 * 3, "{swept:?}");
    assert_eq!(pick(&swept, "EM", "default").len(), 4);
    let (ten, thirty) = (pick(&swept, "ML-Cur", "10%"), pick(&swept, "ML-Cur", "30"));
    assert_eq!((ten.len(), thirty.len()), (4, 4));
    // 10 % is the default n_eff, so it fits what a run without --n-eff fits; 30 samples
    // (10 % of 300 is 30, so the same n_eff written as a count) fits it too.
    for (given, reference) in
        ten.iter().chain(&thirty).zip(pick(&default, "ML-Cur", "default").iter().cycle())
    {
        assert_eq!(given["objective"], reference["objective"], "{given} {reference}");
        assert_eq!(given["collision_rate"], reference["collision_rate"]);
    }
    let other = run("starts-n-eff-other", &["--n-eff", "25%"]);
    let changed = pick(&other, "ML-Cur", "25%");
    assert!(
        changed.iter().zip(&ten).any(|(a, b)| a["objective"] != b["objective"]),
        "another n_eff fits another model: {changed:?}"
    );

    // A value the learner refuses is refused before any fit, naming the flag; nothing written.
    let dir = tmp("starts-bad-n-eff").join("out");
    let d = dir.to_str().unwrap();
    let out = sim(&["planar-starts", "--seeds", "1", "--n-eff", "150%", "--out", d]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("--n-eff '150%'") && stderr.contains("(0, 1]"), "{stderr}");
    assert!(!dir.exists(), "a refused run made its folder");
    let out = sim(&["planar-starts", "--seeds", "1", "--gating", "curricula,bogus", "--out", d]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        stderr.contains("--gating 'bogus'")
            && stderr.contains("give curricula, responsibilities or widened"),
        "{stderr}"
    );
    assert!(!dir.exists(), "a refused run made its folder");

    // Each gating fit is a row of its own; EM has none.
    let all = run("starts-gating", &["--gating", "curricula,responsibilities,widened"]);
    let gating = |g: &str| all.iter().filter(|r| r["gating"] == g).count();
    assert_eq!(
        (gating("curricula"), gating("responsibilities"), gating("widened"), gating("-")),
        (4, 4, 4, 4)
    );
}
