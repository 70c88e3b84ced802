//! What the MuJoCo tasks share about the physics itself.

use mujoco_rs::mujoco_c::mjtWarning::{self, *};
use mujoco_rs::prelude::*;

/// The warnings after which MuJoCo did not run the motion asked for: a non-finite control
/// (zeroed), or a non-finite or huge position, velocity or acceleration (the whole state reset
/// to the model's initial one).
const FAILURES: [mjtWarning; 4] = [mjWARN_BADCTRL, mjWARN_BADQPOS, mjWARN_BADQVEL, mjWARN_BADQACC];

/// Whether the physics refused a control or went unstable since `data` was made: whatever
/// follows is not the motion that was commanded.
pub fn failed(data: &MjData<&MjModel>) -> bool {
    let warnings = data.warning();
    FAILURES.iter().any(|&w| warnings[w as usize].number > 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PENDULUM: &str = r#"<mujoco><worldbody><body><joint name="j" type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.05"/></body></worldbody>
        <actuator><motor joint="j"/></actuator></mujoco>"#;

    #[test]
    fn a_non_finite_control_or_state_is_a_failure_and_a_swing_is_not() {
        let model = MjModel::from_xml_string(PENDULUM).unwrap();
        let mut data = model.make_data();
        data.qvel_mut()[0] = 3.0;
        for _ in 0..100 {
            data.step();
        }
        assert!(!failed(&data));
        data.ctrl_mut()[0] = f64::NAN;
        data.step();
        assert!(failed(&data), "a NaN control");
        let mut data = model.make_data();
        data.qvel_mut()[0] = f64::INFINITY;
        data.step();
        assert!(failed(&data), "an infinite velocity");
        assert_eq!(data.qvel()[0], 0.0, "MuJoCo reset the state");
    }
}
