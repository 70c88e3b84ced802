//! Models trained by mlcur-train, written to model files, read by mlcur-core: the firmware's
//! fixed-size code predicts what the trainer predicts.

use faer::Mat;
use mlcur_core::{ProMpModel, ScalarType};
use mlcur_train::promp_fit::{BasisSpec, ProjectionParams, project};
use mlcur_train::{Demonstration, EmParams, MixtureModel, MlCurParams, em, mlcur};

type Host = ProMpModel<f64, 3, 2, 3, 2, 5, 10, 10>;
type Firmware = ProMpModel<f32, 3, 2, 3, 2, 5, 10, 0>;

/// 90 demonstrations of 2 joints over a 2-D context, three ways of moving, lengths 30..59.
fn demos() -> Vec<Demonstration> {
    (0..90)
        .map(|i| {
            let c = [(i % 9) as f64 / 9.0, (i / 9) as f64 / 10.0];
            let way = [0, 0, 1, 0, 2, 1, 0, 0, 1, 0][i % 10] as f64;
            let t = 30 + (i * 13) % 30;
            let traj = Mat::from_fn(t, 2, |k, j| {
                let z = mlcur_core::promp::phase_of_step::<f64>(k, t);
                let bump = (std::f64::consts::PI * z).sin() * (way - 1.0);
                if j == 0 { c[0] * z + bump } else { c[1] + 0.5 * z * z - bump }
            });
            Demonstration { trajectory: traj, timestamps: None, context: c.to_vec() }
        })
        .collect()
}

fn compare(model: &MixtureModel) {
    let bytes = model.to_bytes(ScalarType::F64).unwrap();
    let mut host = Box::new(Host::zeroed());
    host.decode_into(&bytes).unwrap();
    let mut fw = Box::new(Firmware::zeroed());
    fw.decode_into(&model.clone().without_covariance().to_bytes(ScalarType::F32).unwrap()).unwrap();
    for ctx in [[0.1, 0.2], [0.5, 0.5], [0.9, 0.05], [2.0, -1.0]] {
        let expected: Vec<f64> = model.log_gating(&ctx).iter().map(|l| l.exp()).collect();
        let mut g = [0.0; 3];
        host.mixture().gating(&ctx, &mut g).unwrap();
        for o in 0..3 {
            assert!((g[o] - expected[o]).abs() < 1e-9, "{ctx:?}: {g:?} vs {expected:?}");
        }
        let (o, w) = model.predict(&ctx);
        let mut hw = [0.0; 10];
        assert_eq!(host.weights(&ctx, &mut hw).unwrap(), o);
        for j in 0..10 {
            assert!((hw[j] - w[j]).abs() < 1e-9 * (1.0 + w[j].abs()));
        }
        // The f32 firmware model plays back the same trajectory to f32 precision.
        let mut fw_w = [0.0f32; 10];
        let c32 = [ctx[0] as f32, ctx[1] as f32];
        if fw.weights(&c32, &mut fw_w).unwrap() != o {
            continue; // a near tie of the gating may flip in f32; the weights then differ
        }
        for (step, (h, f)) in host
            .promp()
            .steps(&hw, Some(2.0), 20)
            .unwrap()
            .zip(fw.promp().steps(&fw_w, Some(2.0), 20).unwrap())
            .enumerate()
        {
            for j in 0..2 {
                assert!((h.position[j] - f.position[j] as f64).abs() < 1e-4, "step {step}");
                assert!((h.velocity[j] - f.velocity[j] as f64).abs() < 1e-3, "step {step}");
            }
        }
    }
}

#[test]
fn ml_cur_and_em_models_predict_the_same_in_the_core() {
    let params = ProjectionParams {
        basis: BasisSpec { count: 5, ..BasisSpec::default() },
        ..Default::default()
    };
    let projection = project(&demos(), &params).unwrap();
    assert!(projection.rmse_overall() < 0.02, "{}", projection.rmse_overall());
    let data = &projection.samples;

    let mut cur = mlcur::fit(data, &MlCurParams::new(3).seed(1).check().unwrap()).unwrap().model;
    cur.promp = Some(projection.settings.clone());
    compare(&cur);

    let mut baseline = em::fit(data, &EmParams::new(3).seed(1).check().unwrap()).unwrap().model;
    baseline.promp = Some(projection.settings.clone());
    compare(&baseline);
}
