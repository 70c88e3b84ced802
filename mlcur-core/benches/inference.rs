//! Host timings of the calls the firmware makes, on the Panda-sized model (K=12, C=4, D=7, B=20):
//! decode in place, a new context (gating + expert mean), one control step, a whole trajectory.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};

type Panda = mlcur_core::panda::Model<f32, { mlcur_core::panda::COMPONENTS }>;

fn model_bytes() -> Vec<u8> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/panda-synthetic-f32.mlcur");
    std::fs::read(path).expect("models/panda-synthetic-f32.mlcur (run `mlcur-train demo`)")
}

fn benches(c: &mut Criterion) {
    let bytes = model_bytes();
    let mut m = Box::new(Panda::zeroed());
    m.decode_into(&bytes).unwrap();
    let ctx = [0.3f32, 0.6, 0.5, 0.4];
    let mut w = [0.0f32; 140];
    m.weights(&ctx, &mut w).unwrap();

    c.bench_function("panda_f32/decode_in_place", |b| {
        b.iter(|| m.decode_into(black_box(&bytes)).unwrap())
    });
    c.bench_function("panda_f32/new_context (gating + expert mean)", |b| {
        b.iter(|| m.mixture().predict(black_box(&ctx), &mut w).unwrap())
    });
    c.bench_function("panda_f32/control_step (7 positions + velocities)", |b| {
        let mut z = 0.0f32;
        b.iter(|| {
            z = if z >= 1.0 { 0.0 } else { z + 0.001 };
            m.promp().state(black_box(z), &w, None).unwrap()
        })
    });
    c.bench_function("panda_f32/trajectory_500_steps", |b| {
        let (mut q, mut qd) = (vec![[0.0f32; 7]; 500], vec![[0.0f32; 7]; 500]);
        b.iter(|| m.trajectory(black_box(&ctx), None, &mut q, &mut qd).unwrap())
    });
}

criterion_group!(inference, benches);
criterion_main!(inference);
