//! Damped least squares, the inverse-kinematics step both tasks' demonstrators use.

use faer::{Mat, Par, Side};

/// The joint step dq = J^T (J J^T + damping I)^-1 e for the task-space error `e` (J is m x n):
/// the minimum-norm step, damped near singularities. `None` if the system cannot be solved.
pub fn dls_step(jac: &Mat<f64>, e: &[f64], damping: f64) -> Option<Vec<f64>> {
    let (m, n) = jac.shape();
    let mut jjt = Mat::from_fn(m, m, |a, b| (0..n).map(|l| jac[(a, l)] * jac[(b, l)]).sum::<f64>());
    for a in 0..m {
        jjt[(a, a)] += damping;
    }
    let llt = jjt.llt(Side::Lower).ok()?;
    let l = llt.L();
    let mut y = Mat::from_fn(m, 1, |r, _| e[r]);
    faer::linalg::triangular_solve::solve_lower_triangular_in_place(l, y.as_mut(), Par::Seq);
    faer::linalg::triangular_solve::solve_upper_triangular_in_place(
        l.transpose(),
        y.as_mut(),
        Par::Seq,
    );
    let dq: Vec<f64> = (0..n).map(|c| (0..m).map(|r| jac[(r, c)] * y[(r, 0)]).sum()).collect();
    dq.iter().all(|v| v.is_finite()).then_some(dq)
}
