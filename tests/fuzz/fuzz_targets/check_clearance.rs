//! A chain, its solids and obstacles made of arbitrary numbers: building them either fails with
//! an error or gives a chain whose checks (per state, swept, and over a movement) never panic
//! and never hang, whatever the joints say.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mlcur_core::{Chain, Clearance, Cylinder, Goal, JointLimits, Pose, Solid, State};

/// The input as f32s, 4 bytes each, cycled (and 0 when empty).
struct Floats<'a> {
    data: &'a [u8],
    at: usize,
}

impl Floats<'_> {
    fn next(&mut self) -> f32 {
        if self.data.len() < 4 {
            return 0.0;
        }
        let i = self.at % (self.data.len() / 4);
        self.at += 1;
        f32::from_le_bytes(self.data[4 * i..4 * i + 4].try_into().unwrap())
    }
    fn three(&mut self) -> [f32; 3] {
        [self.next(), self.next(), self.next()]
    }
    /// A proper rotation from a quaternion of the input (identity when it is degenerate), so
    /// chains get past validation and the checks run.
    fn rotation(&mut self) -> [[f32; 3]; 3] {
        let q = [self.next(), self.next(), self.next(), self.next()];
        let n = q.iter().map(|v| v * v).sum::<f32>().sqrt();
        if !(n.is_finite() && n > 1e-3) {
            return [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        }
        let [w, x, y, z] = q.map(|v| v / n);
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    }
}

fuzz_target!(|data: &[u8]| {
    let mut f = Floats { data, at: 0 };
    let vertices: [[f32; 3]; 12] = core::array::from_fn(|_| f.three());
    let pose = |f: &mut Floats, raw: bool| Pose {
        rotation: if raw { [f.three(), f.three(), f.three()] } else { f.rotation() },
        translation: f.three(),
    };
    let raw = data.first().is_some_and(|b| b & 1 == 1);
    let base = pose(&mut f, raw);
    let joints = [pose(&mut f, false), pose(&mut f, false)];
    let axes = f.rotation();
    let solids = [
        Solid::around(1, &vertices[..5], &axes, [0, 5], f.next()),
        Solid::around(2, &vertices[5..], &axes, [5, 12], 1e-3),
        Solid { frame: (f.next().abs() as usize) % 4, ..Solid::around(0, &[], &axes, [0, 0], 0.0) },
    ];
    let Ok(chain) = Chain::new(base, joints, solids, &vertices, 2, f.three()) else { return };
    let obstacles: Vec<Cylinder<f32>> = (0..3)
        .filter_map(|_| Cylinder::new(f.next(), f.next(), f.next(), f.next(), f.next()).ok())
        .collect();
    let limits = JointLimits::new([-1e3; 2], [1e3; 2], [1e3; 2]).unwrap();
    let goal = Some(Goal { point: f.three(), tolerance: f.next() });
    let clearance = Clearance { limits: &limits, chain: &chain, obstacles: &obstacles, goal };
    for _ in 0..4 {
        let q = [f.next(), f.next()];
        let _ = chain.first_contact(&q, &obstacles);
        let _ = chain.tool(&q);
        let _ = chain.frame(&q, 2);
        let state = State { position: q, velocity: [f.next(), f.next()] };
        let _ = clearance.admits(0, 2, &state);
        let _ = clearance.admits(1, 2, &state);
        let half = [f.next(), f.next()];
        let mut margins = [0.0f32; 3];
        chain.sweep_margins(&q, &half, &mut margins);
        let _ = chain.first_contact_swept(&q, &obstacles, &half);
    }
    // A movement of arbitrary states, steps split by the sweep.
    let states: Vec<State<f32, 2>> =
        (0..4).map(|_| State { position: [f.next(), f.next()], velocity: [0.0; 2] }).collect();
    let _ = clearance.admits_movement(states.iter().copied(), states.len());
});
