//! Shipped model files are reproducible byte for byte from their definition.

use mlcur_core::ScalarType;
use mlcur_train::synthetic::{Shape, random_model};

#[test]
fn synthetic_panda_model_is_reproducible() {
    let path = mlcur_tests::qemu::model_file();
    let shipped = std::fs::read(&path).unwrap();
    let rebuilt = random_model(Shape::PANDA, 0).to_bytes(ScalarType::F32).unwrap();
    assert!(shipped == rebuilt, "{} differs from `mlcur-train demo`'s output", path.display());
}

#[test]
fn panda_obstacle_model_is_reproducible() {
    // The main command's model: generated demonstrations in MuJoCo, ProMPs, ML-Cur, f32.
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/panda-obstacles.mlcur");
    let scene = mlcur_sim::panda::scene::Scene::load().expect("run bash tests/scripts/setup.sh");
    let run = mlcur_sim::panda::run::run(&scene, &Default::default()).unwrap();
    // And the model behind the firmware's collision check.
    let checked = path.with_file_name("panda-obstacles-k24.mlcur");
    for (path, bytes) in [(&path, &run.ml_cur), (&checked, &run.ml_cur_checked)] {
        let shipped = std::fs::read(path).unwrap();
        assert!(
            &shipped == bytes,
            "{} differs from what `bash tests/scripts/main.sh` writes now: run it and commit the file",
            path.display()
        );
    }
}

#[test]
fn table_tennis_models_are_reproducible() {
    // The default run's demonstrations in MuJoCo, ProMPs, ML-Cur with 20 and 60 components, f32.
    let scene =
        mlcur_sim::table_tennis::scene::Scene::load().expect("run bash tests/scripts/setup.sh");
    for (k, bytes) in mlcur_sim::table_tennis::run::shipped_models(&scene).unwrap() {
        let path = mlcur_tests::root().join(format!("models/table-tennis-k{k}.mlcur"));
        let shipped = std::fs::read(&path).unwrap();
        assert!(
            shipped == bytes,
            "{} differs from what `cargo run --release -p mlcur-sim -- table-tennis-models` writes now: run it and commit the files",
            path.display()
        );
    }
}
