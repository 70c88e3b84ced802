//! The CLI's workstation outputs: demonstrations as a 3-D array, trajectories and labels out of
//! `predict`, joint-space scores out of `eval`, curriculum weights and JSON summaries out of
//! `fit`, `eval` and `inspect`.

use std::path::Path;

use mlcur_core::ProMp;
use mlcur_core::basis::Basis;
use mlcur_train::data::npy::{self, Named, Values};
use mlcur_train::{MixtureModel, predict};

#[path = "common/cli.rs"]
mod cli;
use cli::{fails, ok, tmp};

const N: usize = 40;
const T: usize = 30;
const D: usize = 2;

/// Demonstration i: joint 0 rises by its context over the movement, joint 1 falls; for the
/// upper half of the contexts the other way round (two modes, apart in context).
fn demo_value(i: usize, t: usize, j: usize) -> f64 {
    let c = (i % 20) as f64 / 20.0;
    let z = t as f64 / (T - 1) as f64;
    let sign = if i % 20 < 10 { 1.0 } else { -1.0 };
    let v = sign * (0.5 + c) * (std::f64::consts::PI * z).sin();
    if j == 0 { v } else { -0.5 * v + 0.1 * c }
}

fn contexts() -> Vec<f64> {
    (0..N).map(|i| (i % 20) as f64 / 20.0).collect()
}

/// The demonstrations as numpy's usual (n, T, D) array, and stacked with lengths.
fn write_demos(three_d: &Path, stacked: &Path) -> Vec<f64> {
    let traj: Vec<f64> = (0..N)
        .flat_map(|i| (0..T).flat_map(move |t| (0..D).map(move |j| demo_value(i, t, j))))
        .collect();
    let c = contexts();
    std::fs::write(
        three_d,
        npy::npz_arrays_bytes(&[
            Named { name: "trajectories", shape: &[N, T, D], values: Values::F64(&traj) },
            Named { name: "contexts", shape: &[N, 1], values: Values::F64(&c) },
        ]),
    )
    .unwrap();
    let lengths = vec![T as f64; N];
    std::fs::write(
        stacked,
        npy::npz_bytes(&[
            ("trajectories", N * T, D, &traj),
            ("lengths", N, 1, &lengths),
            ("contexts", N, 1, &c),
        ]),
    )
    .unwrap();
    traj
}

fn fit(demos: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "fit",
        "--demos",
        demos.to_str().unwrap(),
        "-k",
        "2",
        "--n-eff",
        "15",
        "--basis",
        "8",
        "--sample-period",
        "0.01",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

#[test]
fn a_3d_demonstration_array_fits_the_same_model_as_the_stacked_one() {
    let (a, b) = (tmp("demos-3d.npz"), tmp("demos-stacked.npz"));
    write_demos(&a, &b);
    let (ma, mb) = (tmp("3d.mlcur"), tmp("stacked.mlcur"));
    fit(&a, &ma, &[]);
    fit(&b, &mb, &[]);
    assert_eq!(std::fs::read(&ma).unwrap(), std::fs::read(&mb).unwrap());
    // Lengths that contradict the 3-D shape are refused, naming both.
    let bad = tmp("demos-contradict.npz");
    let traj = vec![0.0; N * T * D];
    let (c, lengths) = (contexts(), vec![(T - 1) as f64; N]);
    std::fs::write(
        &bad,
        npy::npz_arrays_bytes(&[
            Named { name: "trajectories", shape: &[N, T, D], values: Values::F64(&traj) },
            Named { name: "lengths", shape: &[N], values: Values::F64(&lengths) },
            Named { name: "contexts", shape: &[N, 1], values: Values::F64(&c) },
        ]),
    )
    .unwrap();
    let m = tmp("contradict.mlcur");
    let err = fails(&["fit", "--demos", bad.to_str().unwrap(), "--out", m.to_str().unwrap()]);
    assert!(err.contains("'lengths' says otherwise"), "{err}");
    assert!(!m.exists());
}

#[test]
fn predict_writes_trajectories_the_core_plays_and_labels() {
    let (a, b) = (tmp("p-3d.npz"), tmp("p-stacked.npz"));
    write_demos(&a, &b);
    let model = tmp("p.mlcur");
    fit(&a, &model, &[]);
    let out = tmp("traj.npz");
    let says = ok(&[
        "predict",
        "--model",
        model.to_str().unwrap(),
        "--contexts",
        a.to_str().unwrap(),
        "--trajectory",
        "--steps",
        "25",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(says.contains("40 trajectories of 25 states x 2 joints over 0.2900 s"), "{says}");
    let mut z = npy::Npz::open(&out).unwrap();
    let positions = z.array("positions").unwrap();
    let velocities = z.array("velocities").unwrap();
    let weights = z.array("weights").unwrap();
    let component = z.array("component").unwrap();
    let gating = z.array("gating").unwrap();
    let times = z.array("times").unwrap();
    assert_eq!(positions.shape, [N, 25, D]);
    assert_eq!(velocities.shape, [N, 25, D]);
    assert_eq!(weights.shape, [N, D * 8]);
    assert_eq!(component.shape, [N]);
    assert_eq!(gating.shape, [N, 2]);
    assert_eq!(times.shape, [25]);
    assert_eq!(times.data[0], 0.0);
    assert!((times.data[24] - 0.29).abs() < 1e-12, "{:?}", times.data);
    // Every row: the gating sums to 1, the component is its most likely one (the mode), and
    // the trajectory is what the core's const-generic ProMP plays from the weights, bit for bit.
    let m = MixtureModel::load(&model).unwrap();
    let p = m.promp.as_ref().unwrap();
    let basis = Basis::<f64, 8>::new(p.centres.clone().try_into().unwrap(), p.width).unwrap();
    let fixed = ProMp::<f64, D, 8, 16>::new(basis, p.duration).unwrap();
    let mut modes = [0usize; 2];
    for i in 0..N {
        let g = &gating.data[i * 2..i * 2 + 2];
        assert!((g[0] + g[1] - 1.0).abs() < 1e-12);
        let o = component.data[i] as usize;
        assert!(g[o] >= g[1 - o]);
        modes[o] += 1;
        let w: [f64; 16] = weights.data[i * 16..(i + 1) * 16].try_into().unwrap();
        let (mut q, mut qd) = ([[0.0; D]; 25], [[0.0; D]; 25]);
        fixed.trajectory(&w, None, &mut q, &mut qd).unwrap();
        assert_eq!(q.as_flattened(), &positions.data[i * 50..(i + 1) * 50]);
        assert_eq!(qd.as_flattened(), &velocities.data[i * 50..(i + 1) * 50]);
    }
    // Both modes of the data are predicted somewhere.
    assert!(modes[0] > 0 && modes[1] > 0, "{modes:?}");
    // --duration rescales the velocities only.
    let slow = tmp("traj-slow.npz");
    ok(&[
        "predict",
        "--model",
        model.to_str().unwrap(),
        "--contexts",
        a.to_str().unwrap(),
        "--trajectory",
        "--steps",
        "25",
        "--duration",
        "0.58",
        "--out",
        slow.to_str().unwrap(),
    ]);
    let mut s = npy::Npz::open(&slow).unwrap();
    assert_eq!(s.array("positions").unwrap().data, positions.data);
    let v2 = s.array("velocities").unwrap().data;
    for (fast, slow) in velocities.data.iter().zip(&v2) {
        assert!((fast - 2.0 * slow).abs() <= 1e-9 * (1.0 + fast.abs()), "{fast} {slow}");
    }
    // The library's one call gives the same rows.
    let t = m.predict_trajectory(&[contexts()[3]], 25, None, predict::Rule::Mode).unwrap();
    assert_eq!(t.positions, positions.data[3 * 50..4 * 50]);
    // Without --trajectory an .npz holds the weights and labels; .npy stays the weights.
    let labels = tmp("labels.npz");
    let (model_s, a_s) = (model.to_str().unwrap(), a.to_str().unwrap());
    ok(&["predict", "--model", model_s, "--contexts", a_s, "--out", labels.to_str().unwrap()]);
    let mut l = npy::Npz::open(&labels).unwrap();
    assert_eq!(l.array("weights").unwrap().data, weights.data);
    assert_eq!(l.array("component").unwrap().data, component.data);
    assert!(!l.contains("positions"));
    let flat = tmp("weights.npy");
    ok(&["predict", "--model", model_s, "--contexts", a_s, "--out", flat.to_str().unwrap()]);
    assert_eq!(npy::read_npy_file(&flat).unwrap().data, weights.data);
    // Bad requests name the problem and write nothing.
    let none = tmp("never.npz");
    let _ = std::fs::remove_file(&none);
    let n = none.to_str().unwrap();
    for (args, says) in [
        (vec!["--trajectory", "--steps", "0"], "1 to"),
        (vec!["--trajectory", "--duration=-1"], "duration"),
        (vec!["--trajectory", "--duration", "nan"], "duration"),
    ] {
        let mut all = vec!["predict", "--model", model_s, "--contexts", a_s, "--out", n];
        all.extend_from_slice(&args);
        let err = fails(&all);
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!none.exists());
    }
}

#[test]
fn eval_scores_test_demonstrations_in_joint_space() {
    let (a, b) = (tmp("e-3d.npz"), tmp("e-stacked.npz"));
    let traj = write_demos(&a, &b);
    let model = tmp("e.mlcur");
    fit(&a, &model, &[]);
    let out =
        ok(&["eval", "--model", model.to_str().unwrap(), "--demos", a.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let j = &v["joint_space"];
    assert_eq!(j["n_demos"], 40);
    let per_joint: Vec<f64> =
        j["rmse_per_joint"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(per_joint.len(), D);
    // Recompute the RMSE of joint 0 from the predicted trajectories at the demos' phases.
    let pred = tmp("e-traj.npz");
    let m = model.to_str().unwrap();
    let steps = T.to_string();
    let (a_s, p_s) = (a.to_str().unwrap(), pred.to_str().unwrap());
    ok(&[
        "predict",
        "--model",
        m,
        "--contexts",
        a_s,
        "--trajectory",
        "--steps",
        &steps,
        "--out",
        p_s,
    ]);
    let q = npy::Npz::open(&pred).unwrap().array("positions").unwrap().data;
    let sq: f64 = (0..N * T).map(|r| (q[r * D] - traj[r * D]).powi(2)).sum();
    let rmse0 = (sq / (N * T) as f64).sqrt();
    assert!((per_joint[0] - rmse0).abs() < 1e-12, "{per_joint:?} {rmse0}");
    // Each mode's expert fits its own half of the data closely; one expert for both halves
    // would miss by about the amplitude.
    assert!(j["rmse"].as_f64().unwrap() < 0.1, "{j}");
    assert!(j["final_position_error_mean"].as_f64().unwrap() < 0.1, "{j}");
    // The weight-space scores sit beside them.
    assert!(v["mean_error"].as_f64().unwrap().is_finite());
    // A vector model has no trajectory to score.
    let err = fails(&["eval", "--knn", "1", "--demos", a_s]);
    assert!(err.contains("--demos") || err.contains("cannot be used"), "{err}");
}

#[test]
fn fit_writes_curricula_and_json_and_inspect_json() {
    let (a, b) = (tmp("c-3d.npz"), tmp("c-stacked.npz"));
    write_demos(&a, &b);
    let (model, curricula) = (tmp("c.mlcur"), tmp("curricula.npy"));
    let out = fit(&a, &model, &["--curricula", curricula.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["data"]["n"], 40);
    assert_eq!(v["promp"]["basis"], 8);
    assert_eq!(v["components"], 2);
    assert_eq!(v["report"]["init_kinds"][0], "kmeans-best");
    assert_eq!(v["report"]["gating"], "widened");
    assert_eq!(v["report"]["n_eff"], 15.0);
    let n_iter = v["report"]["n_iter"].as_u64().unwrap() as usize;
    assert_eq!(v["report"]["trace"].as_array().unwrap().len(), n_iter);
    let nu = npy::read_npy_file(&curricula).unwrap();
    assert_eq!(nu.shape, [N, 2]);
    // Each component's weights over the samples sum to 1 and keep about n_eff of them:
    // exp(entropy) of a column is its effective number of samples.
    for o in 0..2 {
        let col: Vec<f64> = (0..N).map(|i| nu.data[i * 2 + o]).collect();
        assert!((col.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        let h: f64 = col.iter().filter(|&&p| p > 0.0).map(|&p| -p * p.ln()).sum();
        assert!((h.exp() - 15.0).abs() < 0.5, "component {o}: {} effective samples", h.exp());
    }
    let out = ok(&["inspect", model.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        (v["components"].as_u64(), v["joints"].as_u64(), v["basis"].as_u64()),
        (Some(2), Some(2), Some(8))
    );
    assert!((v["promp"]["duration"].as_f64().unwrap() - 0.29).abs() < 1e-12, "{v}");
    assert_eq!(v["component_list"].as_array().unwrap().len(), 2);
}
