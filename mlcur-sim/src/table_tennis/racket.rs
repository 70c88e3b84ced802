//! The racket as the arm holds it: its centre and face normal at a joint configuration, their
//! Jacobian, and the inverse kinematics that puts the face where a strike needs it.

use faer::Mat;
use mlcur_core::table_tennis::{JOINT_HIGH, JOINT_LOW, JOINTS};
use mujoco_rs::prelude::*;

use super::scene::Scene;
use crate::ik::dls_step;

/// The racket's centre and normal (its x axis) at `q`, and the 6 x 7 Jacobian of the centre's
/// velocity and the racket's angular velocity.
pub(crate) fn racket(
    scene: &Scene,
    data: &mut MjData<&MjModel>,
    q: &[f64; JOINTS],
) -> ([f64; 3], [f64; 3], Mat<f64>) {
    {
        let qpos = data.qpos_mut();
        for (&(a, _), &v) in scene.arm.iter().zip(q) {
            qpos[a] = v;
        }
    }
    data.forward();
    let p = data.site_xpos()[scene.paddle_site];
    let m = data.site_xmat()[scene.paddle_site];
    let axis = [m[0], m[3], m[6]];
    let nv = scene.model.ffi().nv as usize;
    let (jp, jr) = data.jac_site(true, true, scene.paddle_site);
    let jac = Mat::from_fn(6, JOINTS, |r, c| {
        let dof = scene.arm[c].1;
        if r < 3 { jp[r * nv + dof] } else { jr[(r - 3) * nv + dof] }
    });
    (p, axis, jac)
}

pub(crate) fn cross(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub(crate) fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Joints that put the racket's centre at `target` with its x axis along `axis`, from `guess`,
/// within the joint bounds; `None` if it does not get there.
pub(crate) fn solve_pose(
    scene: &Scene,
    data: &mut MjData<&MjModel>,
    target: &[f64; 3],
    axis: &[f64; 3],
    guess: [f64; JOINTS],
) -> Option<[f64; JOINTS]> {
    let mut q = guess;
    for _ in 0..200 {
        let (p, a, jac) = racket(scene, data, &q);
        let ep = [target[0] - p[0], target[1] - p[1], target[2] - p[2]];
        let er = cross(&a, axis);
        let position_error = dot(&ep, &ep).sqrt();
        if position_error < 1e-4 && dot(&a, axis) > 1.0 - 1e-6 {
            return Some(q);
        }
        let e = [ep[0], ep[1], ep[2], er[0], er[1], er[2]];
        let dq = dls_step(&jac, &e, 1e-3)?;
        for j in 0..JOINTS {
            q[j] = (q[j] + dq[j].clamp(-0.2, 0.2)).clamp(JOINT_LOW[j] + 0.05, JOINT_HIGH[j] - 0.05);
        }
    }
    None
}
