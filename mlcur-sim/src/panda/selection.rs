//! The rules by which a controller chooses the trajectory it runs at a context: the model's
//! preferred component unchecked, or the first component in the rule's order that passes a check
//! before the robot moves.

use mlcur_core::panda::WEIGHTS;
use mlcur_core::{Clearance, JointLimits, Rule};

use super::geometry::PandaChain;
use super::playback::{core_trajectory, goal_distance, steps_at};
use super::scene::{JOINTS, Scene};
use mlcur_core::panda::Model as PandaModel;

/// How the controller chooses the trajectory it runs. All of it is the core's f32 code, as on
/// the controller, except the scene that stands in for a check in [`Selection::SceneCheck`].
#[derive(Debug, Clone, Copy)]
pub enum Selection<'a> {
    /// The component the rule prefers, unchecked.
    Rule(Rule),
    /// The first component in the rule's order whose trajectory stays within the limits
    /// ([`mlcur_core::ProMpModel::weights_within_limits`]).
    LimitsGuard {
        /// The order of the components.
        rule: Rule,
        /// Position ranges and speed bounds.
        limits: &'a JointLimits<f32, JOINTS>,
    },
    /// The first component whose every state passes with MuJoCo standing in for the robot's own
    /// check ([`mlcur_core::ProMpModel::weights_passing`]): within the limits, free of the
    /// obstacles, the last state within [`mlcur_core::panda::GOAL_TOLERANCE`] of the goal.
    SceneCheck {
        /// The order of the components.
        rule: Rule,
        /// Position ranges and speed bounds.
        limits: &'a JointLimits<f32, JOINTS>,
        /// The scene that checks each state.
        scene: &'a Scene,
    },
    /// The first component that passes the firmware's own check
    /// ([`mlcur_core::ProMpModel::weights_clear`]): within the limits, the Panda's chain clear
    /// of the context's obstacles grown by `safety` (m) at and between the states, the tool at
    /// the goal at the end.
    FirmwareCheck {
        /// The order of the components.
        rule: Rule,
        /// Position ranges and speed bounds.
        limits: &'a JointLimits<f32, JOINTS>,
        /// The robot's collision geometry.
        chain: &'a PandaChain<'a>,
        /// Distance kept from the obstacles (m).
        safety: f64,
    },
}

impl Selection<'_> {
    /// The chosen component for `context` and the core's trajectory of it over the model's
    /// duration at `rate` Hz; `None` where the controller does not move (no component passes,
    /// or the core refuses the input).
    pub fn trajectory<const K: usize>(
        &self,
        model: &PandaModel<f32, K>,
        context: &[f64; 4],
        rate: f64,
    ) -> Option<(usize, Vec<[f64; JOINTS]>)> {
        let c = context.map(|v| v as f32);
        let steps = steps_at(model, rate);
        let mut w = [0.0f32; WEIGHTS];
        let picked = match *self {
            Selection::Rule(rule) => model.mixture().predict_by(&c, rule, &mut w),
            Selection::LimitsGuard { rule, limits } => {
                model.weights_within_limits(&c, rule, None, steps, limits, &mut w)
            }
            Selection::SceneCheck { rule, limits, scene } => {
                let mut data = scene.data();
                scene.place(&mut data, context);
                model.weights_passing(&c, rule, None, steps, &mut w, |step, state| {
                    let check = scene.check(&mut data, &state.position.map(f64::from));
                    let on_goal = step + 1 < steps
                        || goal_distance(&check.ee, context) < mlcur_core::panda::GOAL_TOLERANCE;
                    limits.first_broken(state).is_none() && !check.obstacle_contact && on_goal
                })
            }
            Selection::FirmwareCheck { rule, limits, chain, safety } => {
                let obstacles = mlcur_core::panda::obstacles(&c, safety).ok()?;
                let goal = Some(mlcur_core::panda::goal(&c));
                let clearance = Clearance { limits, chain, obstacles: &obstacles, goal };
                model.weights_clear(&c, rule, None, steps, &clearance, &mut w)
            }
        };
        let component = picked.ok()?;
        Some((component, core_trajectory(model, &w, rate)))
    }
}
