//! The network learners (MDN, conditional flow) and EIM on data with known answers, their host
//! model file, and the inputs they refuse.

#[path = "common/data.rs"]
mod data;
use data::{linear_data, major_mode, minor_offset, two_mode_data};
use faer::Mat;
use mlcur_train::nn::{
    EimParams, FlowParams, HostFileError, HostModel, MdnParams, Progress, eim, flow, mdn,
};
use mlcur_train::predict::{Choice, Predictions};
use mlcur_train::{Fit, SampleSet, TrainError};

/// Test contexts on a grid inside the training range of [`linear_data`].
fn grid() -> Mat<f64> {
    Mat::from_fn(49, 2, |i, j| -0.9 + 0.3 * if j == 0 { (i % 7) as f64 } else { (i / 7) as f64 })
}

/// The largest error of predicted means against the linear map of [`linear_data`].
fn linear_error(p: &Predictions, a: &[[f64; 3]; 3]) -> f64 {
    let c = grid();
    let mut worst = 0.0f64;
    for i in 0..c.nrows() {
        for j in 0..3 {
            let want = a[0][j] * c[(i, 0)] + a[1][j] * c[(i, 1)] + a[2][j];
            worst = worst.max((p.weights[(i, j)] - want).abs());
        }
    }
    worst
}

fn mdn_fit(data: &SampleSet, k: usize, seed: u64) -> mdn::MdnFit {
    // Through the trainer's `Fit` trait, as every learner.
    MdnParams::new(k).seed(seed).check().unwrap().fit(data).unwrap()
}

fn flow_fit(data: &SampleSet, seed: u64) -> flow::FlowFit {
    flow::fit(data, &FlowParams::new().seed(seed).check().unwrap()).unwrap()
}

#[test]
fn each_learner_recovers_a_linear_gaussian_map() {
    let (data, a) = linear_data(1000, 0.1, 1);
    let m = mdn_fit(&data, 1, 0).model;
    let f = flow_fit(&data, 0).model;
    let e = eim::fit(&data, &EimParams::new(1).iterations(20).check().unwrap()).unwrap().model;
    let err_m = linear_error(&m.predict_all(&grid(), Choice::Mode).unwrap(), &a);
    let err_f = linear_error(&f.predict_all(&grid(), Choice::Mode).unwrap(), &a);
    let pe = mlcur_train::predict::predict_all(&e, &grid(), Choice::Mode).unwrap();
    let err_e = linear_error(&pe, &a);
    eprintln!("linear map: MDN {err_m:.4}, flow {err_f:.4}, EIM {err_e:.4}");
    assert!(err_m < 0.1, "MDN {err_m}");
    assert!(err_f < 0.1, "flow {err_f}");
    assert!(err_e < 0.1, "EIM {err_e}");
}

/// Shares of `draws` within 0.5 of the major and the minor mode at context `c`.
fn shares(draws: &[f64], c: f64, region: usize) -> (f64, f64) {
    let (major, minor) = (major_mode(c, region), major_mode(c, region) + minor_offset(region));
    let n = draws.len() as f64;
    let near = |m: f64| draws.iter().filter(|w| (*w - m).abs() < 0.5).count() as f64 / n;
    (near(major), near(minor))
}

#[test]
fn mdn_and_flow_put_mass_on_both_modes() {
    let data = two_mode_data(300, 2);
    let models =
        [HostModel::Mdn(mdn_fit(&data, 2, 0).model), HostModel::Flow(flow_fit(&data, 0).model)];
    let mut seen = Vec::new();
    for model in &models {
        for (region, c) in [(0, 0.5), (1, 4.5)] {
            let contexts = Mat::from_fn(400, 1, |_, _| c);
            let s = model.predict_all(&contexts, Choice::Sample { seed: 1 }).unwrap();
            let draws: Vec<f64> = (0..400).map(|i| s.weights[(i, 0)]).collect();
            let (major, minor) = shares(&draws, c, region);
            let mode = model.predict_all(&Mat::from_fn(1, 1, |_, _| c), Choice::Mode).unwrap();
            let m = mode.weights[(0, 0)];
            let (hi, lo) = {
                let (a, b) = (major_mode(c, region), major_mode(c, region) + minor_offset(region));
                (a.max(b), a.min(b))
            };
            eprintln!(
                "{} region {region}: major {major:.3}, minor {minor:.3}, mode {m:.3} (modes {lo}, {hi})",
                model.kind()
            );
            seen.push((model.kind(), major, minor, m, lo, hi));
        }
    }
    for (kind, major, minor, m, lo, hi) in seen {
        assert!(major > 0.5 && minor > 0.05, "{kind}: shares {major}, {minor}");
        assert!(m > lo - 0.5 && m < hi + 0.5, "{kind}: mode {m} outside [{lo}, {hi}]");
    }
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    // The second fit of each pair is observed: telling the progress changes nothing.
    let seen = std::cell::RefCell::new(Vec::new());
    let observe = |p: Progress| seen.borrow_mut().push(p);
    let (data, _) = linear_data(300, 0.1, 3);
    let p = || MdnParams::new(2).epochs(50).seed(7).check().unwrap();
    let a = HostModel::Mdn(mdn::fit(&data, &p()).unwrap().model).to_bytes().unwrap();
    let observed = mdn::fit_observed(&data, &p(), &observe).unwrap();
    let epochs: Vec<usize> = seen
        .take()
        .iter()
        .map(|p| match p {
            Progress::Epoch { epoch, epochs: 50, validation_loss: Some(_), .. } => *epoch,
            other => panic!("an MDN told {other:?}"),
        })
        .collect();
    assert_eq!(epochs, (1..=observed.report.epochs).collect::<Vec<_>>());
    let b = HostModel::Mdn(observed.model).to_bytes().unwrap();
    assert!(a == b, "MDN: same seed, different bytes");
    let other = MdnParams::new(2).epochs(50).seed(8).check().unwrap();
    let c = HostModel::Mdn(mdn::fit(&data, &other).unwrap().model).to_bytes().unwrap();
    assert!(a != c, "MDN: another seed, the same bytes");
    let f = || FlowParams::new().epochs(50).seed(7).check().unwrap();
    let fa = HostModel::Flow(flow::fit(&data, &f()).unwrap().model).to_bytes().unwrap();
    let observed = flow::fit_observed(&data, &f(), &observe).unwrap();
    assert_eq!(seen.take().len(), observed.report.epochs);
    let fb = HostModel::Flow(observed.model).to_bytes().unwrap();
    assert!(fa == fb, "flow: same seed, different bytes");
    let e = || EimParams::new(2).iterations(3).seed(7).check().unwrap();
    let ea = eim::fit(&data, &e()).unwrap().model.to_bytes(mlcur_core::ScalarType::F64).unwrap();
    let observed = eim::fit_observed(&data, &e(), &observe).unwrap();
    let iterations: Vec<usize> = seen
        .take()
        .iter()
        .map(|p| match p {
            Progress::Iteration { iteration, iterations: 3, .. } => *iteration,
            other => panic!("EIM told {other:?}"),
        })
        .collect();
    assert_eq!(iterations, [1, 2, 3]);
    let eb = observed.model.to_bytes(mlcur_core::ScalarType::F64).unwrap();
    assert!(ea == eb, "EIM: same seed, different bytes");
}

#[test]
fn a_host_model_file_round_trips() {
    let (data, _) = linear_data(300, 0.1, 4);
    let mdn = HostModel::Mdn(
        mdn::fit(&data, &MdnParams::new(3).epochs(30).check().unwrap()).unwrap().model,
    );
    let flow = HostModel::Flow(
        flow::fit(&data, &FlowParams::new().epochs(30).check().unwrap()).unwrap().model,
    );
    for model in [mdn, flow] {
        let bytes = model.to_bytes().unwrap();
        let back = HostModel::from_bytes(&bytes).unwrap();
        assert!(back.to_bytes().unwrap() == bytes, "the decoded model encodes differently");
        for choice in [Choice::Mode, Choice::Sample { seed: 3 }] {
            assert_eq!(
                model.predict_all(&grid(), choice).unwrap(),
                back.predict_all(&grid(), choice).unwrap()
            );
        }
        // Any single flipped byte is refused (the header's JSON or the tensors' checksum),
        // never accepted silently.
        for at in (0..bytes.len()).step_by(97) {
            let mut bad = bytes.clone();
            bad[at] ^= 0x20;
            if let Ok(m) = HostModel::from_bytes(&bad) {
                // A flip inside the JSON that still parses to the same values (a letter's
                // case in a key is not: deny_unknown_fields) cannot change the model.
                assert!(m.to_bytes().unwrap() == bytes, "byte {at} changed the model unnoticed");
            }
        }
        assert!(matches!(
            HostModel::from_bytes(&bytes[..bytes.len() - 1]),
            Err(HostFileError::Container(_))
        ));
    }
}

#[test]
fn bad_inputs_are_refused_by_name() {
    let bad = [
        MdnParams::new(0).check().err(),
        MdnParams::new(2).hidden(vec![]).check().err(),
        MdnParams::new(2).hidden(vec![0]).check().err(),
        MdnParams::new(2).learning_rate(0.0).check().err(),
        MdnParams::new(2).epochs(0).check().err(),
        MdnParams::new(2).batch_size(0).check().err(),
        MdnParams::new(2).validation(0.9).check().err(),
        MdnParams::new(2).patience(0).check().err(),
    ];
    let names = [
        "components",
        "hidden",
        "hidden",
        "learning-rate",
        "epochs",
        "batch-size",
        "validation",
        "patience",
    ];
    for (e, name) in bad.into_iter().zip(names) {
        match e {
            Some(TrainError::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
            other => panic!("{name}: {other:?}"),
        }
    }
    assert!(matches!(
        FlowParams::new().couplings(1).check(),
        Err(TrainError::InvalidParameter { name: "couplings", .. })
    ));
    // No context columns, and too few samples.
    let no_context = SampleSet::new(Mat::zeros(10, 0), Mat::zeros(10, 2), "t".as_ref()).unwrap();
    let p = MdnParams::new(1).check().unwrap();
    assert!(matches!(mdn::fit(&no_context, &p), Err(TrainError::Infeasible(_))));
    let tiny = SampleSet::new(Mat::zeros(3, 1), Mat::zeros(3, 1), "t".as_ref()).unwrap();
    assert!(matches!(mdn::fit(&tiny, &p), Err(TrainError::Infeasible(_))));
    // Contexts of the wrong width or not finite.
    let (data, _) = linear_data(100, 0.1, 5);
    let m = mdn::fit(&data, &MdnParams::new(1).epochs(5).check().unwrap()).unwrap().model;
    assert!(matches!(m.predict_all(&Mat::zeros(2, 3), Choice::Mode), Err(TrainError::Shape(_))));
    let nan = Mat::from_fn(2, 2, |i, _| if i == 1 { f64::NAN } else { 0.0 });
    assert!(matches!(m.predict_all(&nan, Choice::Mode), Err(TrainError::Shape(_))));
    // A flow has no components to pick the highest peak from.
    let f = flow::fit(&data, &FlowParams::new().epochs(5).check().unwrap()).unwrap().model;
    assert!(matches!(f.predict_all(&grid(), Choice::Peak), Err(TrainError::Infeasible(_))));
    // Not a safetensors file, a safetensors file without the header.
    assert!(matches!(HostModel::from_bytes(b"hello"), Err(HostFileError::Container(_))));
    let plain = safetensors::serialize(
        [(
            "x",
            safetensors::tensor::TensorView::new(safetensors::Dtype::F64, vec![1], &[0; 8])
                .unwrap(),
        )],
        None,
    )
    .unwrap();
    assert!(matches!(HostModel::from_bytes(&plain), Err(HostFileError::Header(_))));
}
