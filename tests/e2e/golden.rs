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
