//! The Franka Panda obstacle scene in MuJoCo: the Menagerie Panda (collision geometry, an
//! end-effector site `ee` on the hand, installed by tests/scripts/setup.sh), three vertical
//! cylinders and a goal marker on mocap bodies placed from the 4-D context.
//!
//! Context c = (y_1, y_2, y_3, y_goal) in metres; everything else is fixed:
//! obstacles at x = [`OBSTACLE_X`], radius [`OBSTACLE_RADIUS`], from the floor (z = 0) to
//! [`OBSTACLE_TOP`]; the goal at x = [`GOAL_X`], z = [`HEIGHT`]; the end effector starts at
//! [`START`] pointing down.

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::*;

pub use mlcur_core::panda::{
    GOAL_X, GOAL_Y, HEIGHT, JOINTS, OBSTACLE_RADIUS, OBSTACLE_TOP, OBSTACLE_X, OBSTACLE_Y,
    VELOCITY_LIMIT,
};

/// Start of the end effector (m).
pub const START: [f64; 3] = [0.30, 0.0, HEIGHT];
/// The home keyframe of the arm (Menagerie's).
#[allow(clippy::approx_constant)] // the Menagerie keyframe, verbatim (not exactly pi / 2)
pub const HOME: [f64; JOINTS] = [0.0, 0.0, 0.0, -1.57079, 0.0, 1.57079, -0.7853];
/// Finger opening kept during every motion (m, each finger).
pub const FINGERS: f64 = 0.04;

/// Why the scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The Panda model is not installed.
    #[error(
        "the Franka Panda model is missing at {0} (run `bash tests/scripts/setup.sh`, which installs MuJoCo 3.17.0 and the model)"
    )]
    Missing(PathBuf),
    /// MuJoCo rejected the scene.
    #[error("MuJoCo could not load the scene {path}: {message}")]
    Load {
        /// The scene file.
        path: PathBuf,
        /// MuJoCo's message.
        message: String,
    },
    /// An element the code relies on is not in the model.
    #[error("the scene has no {0}")]
    Element(&'static str),
}

/// Where setup.sh installs the Panda (override with `MLCUR_PANDA_DIR`).
pub fn panda_dir() -> PathBuf {
    std::env::var_os("MLCUR_PANDA_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../.mlcur/panda"))
}

fn scene_xml() -> String {
    let mut bodies = String::new();
    let half = 0.5 * OBSTACLE_TOP;
    for (k, x) in OBSTACLE_X.iter().enumerate() {
        bodies.push_str(&format!(
            r#"    <body name="obstacle{k}" mocap="true" pos="{x} 0 {half}">
      <geom name="obstacle{k}" type="cylinder" size="{OBSTACLE_RADIUS} {half}" rgba="0.85 0.25 0.2 1"/>
    </body>
"#
        ));
    }
    format!(
        r#"<mujoco model="mlcur panda obstacles">
  <include file="panda.xml"/>
  <!-- The Franka controller compensates gravity itself; tracking here does the same. -->
  <option gravity="0 0 0"/>
  <worldbody>
{bodies}    <body name="goal" mocap="true" pos="{GOAL_X} 0 {HEIGHT}">
      <site name="goal" size="0.015" rgba="0.2 0.8 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
"#
    )
}

/// The compiled scene and the indices the task needs.
#[derive(Debug)]
pub struct Scene {
    /// The MuJoCo model.
    pub model: MjModel,
    /// Site index of the end effector.
    pub ee: usize,
    /// Geom indices of the obstacles.
    pub obstacles: [usize; 3],
    /// qpos addresses of the arm joints and of the two fingers.
    pub qpos: [usize; JOINTS + 2],
    /// Joint ranges of the arm.
    pub range: [[f64; 2]; JOINTS],
}

/// The robot's state at one configuration, as MuJoCo computes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Check {
    /// End-effector position.
    pub ee: [f64; 3],
    /// Any contact between the robot and an obstacle.
    pub obstacle_contact: bool,
    /// Any arm joint outside its range.
    pub out_of_range: bool,
}

impl Scene {
    /// Writes the scene file beside the Panda model and compiles it.
    pub fn load() -> Result<Scene, SceneError> {
        let dir = panda_dir();
        if !dir.join("panda.xml").is_file() {
            return Err(SceneError::Missing(dir));
        }
        let path = dir.join("mlcur-obstacles.xml");
        let xml = scene_xml();
        if std::fs::read_to_string(&path).ok().as_deref() != Some(xml.as_str()) {
            // Atomically: tests in parallel may load the scene at the same time.
            mlcur_train::write_atomically(&path, xml.as_bytes())
                .map_err(|e| SceneError::Load { path: path.clone(), message: e.to_string() })?;
        }
        let model = MjModel::from_xml(&path)
            .map_err(|e| SceneError::Load { path: path.clone(), message: e.to_string() })?;
        let ee =
            model.name_to_id(MjtObjBase::mjOBJ_SITE, "ee").ok_or(SceneError::Element("site ee"))?;
        let mut obstacles = [0; 3];
        for (k, o) in obstacles.iter_mut().enumerate() {
            *o = model
                .name_to_id(MjtObjBase::mjOBJ_GEOM, &format!("obstacle{k}"))
                .ok_or(SceneError::Element("obstacle geom"))?;
        }
        let mut qpos = [0; JOINTS + 2];
        let mut range = [[0.0; 2]; JOINTS];
        let names = [
            "joint1",
            "joint2",
            "joint3",
            "joint4",
            "joint5",
            "joint6",
            "joint7",
            "finger_joint1",
            "finger_joint2",
        ];
        for (i, name) in names.iter().enumerate() {
            let j = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
                .ok_or(SceneError::Element("Panda joint"))?;
            qpos[i] = model.jnt_qposadr()[j] as usize;
            if i < JOINTS {
                range[i] = model.jnt_range()[j];
                // The task's limits are defined once, in the core; the model must agree.
                if range[i] != mlcur_core::panda::JOINT_RANGE[i] {
                    return Err(SceneError::Element(
                        "Panda joint range (differs from mlcur_core::panda::JOINT_RANGE)",
                    ));
                }
            }
        }
        Ok(Scene { model, ee, obstacles, qpos, range })
    }

    /// A fresh MuJoCo state of this scene.
    pub fn data(&self) -> MjData<&MjModel> {
        self.model.make_data()
    }

    /// Moves the obstacles and the goal to `context` = (y_1, y_2, y_3, y_goal).
    pub fn place(&self, data: &mut MjData<&MjModel>, context: &[f64; 4]) {
        let pos = data.mocap_pos_mut();
        for k in 0..3 {
            pos[k] = [OBSTACLE_X[k], context[k], 0.5 * OBSTACLE_TOP];
        }
        pos[3] = [GOAL_X, context[3], HEIGHT];
    }

    /// Whether the current state has a contact between the robot and an obstacle.
    pub fn obstacle_contact(&self, data: &MjData<&MjModel>) -> bool {
        data.contact().iter().any(|c| {
            let (a, b) = (c.geom1 as usize, c.geom2 as usize);
            self.obstacles.contains(&a) != self.obstacles.contains(&b)
        })
    }

    /// The smallest distance (m) between the robot's collision geoms and the obstacles in the
    /// current state, by MuJoCo's own distance query; `limit` where everything is farther.
    pub fn obstacle_distance(&self, data: &mut MjData<&MjModel>, limit: f64) -> f64 {
        let model = &self.model;
        let mut nearest = limit;
        for g in 0..model.ffi().ngeom as usize {
            let collides = model.geom_contype()[g] != 0 || model.geom_conaffinity()[g] != 0;
            // The robot's geoms: colliding ones on a body other than the world.
            if !collides || self.obstacles.contains(&g) || model.geom_bodyid()[g] == 0 {
                continue;
            }
            for &o in &self.obstacles {
                nearest = nearest.min(data.geom_distance(g, o, limit, None));
            }
        }
        nearest
    }

    /// Whether an arm joint of `q` is outside its range (or not finite).
    pub fn out_of_range(&self, q: &[f64; JOINTS]) -> bool {
        q.iter().zip(&self.range).any(|(v, r)| !(v.is_finite() && *v >= r[0] && *v <= r[1]))
    }

    /// Sets the arm to `q` (fingers open) and runs MuJoCo's kinematics and collision detection.
    pub fn check(&self, data: &mut MjData<&MjModel>, q: &[f64; JOINTS]) -> Check {
        {
            let qpos = data.qpos_mut();
            for (i, v) in q.iter().enumerate() {
                qpos[self.qpos[i]] = *v;
            }
            qpos[self.qpos[JOINTS]] = FINGERS;
            qpos[self.qpos[JOINTS + 1]] = FINGERS;
        }
        data.forward();
        Check {
            ee: data.site_xpos()[self.ee],
            obstacle_contact: self.obstacle_contact(data),
            out_of_range: self.out_of_range(q),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn home_pose_is_free_and_an_obstacle_through_the_hand_is_a_contact() {
        let scene = Scene::load().unwrap();
        let mut d = scene.data();
        scene.place(&mut d, &[0.1, -0.1, 0.1, 0.0]);
        let free = scene.check(&mut d, &HOME);
        assert!(!free.obstacle_contact && !free.out_of_range, "{free:?}");
        // Put the first obstacle through the end effector.
        let ee = free.ee;
        d.mocap_pos_mut()[0] = ee;
        assert!(scene.check(&mut d, &HOME).obstacle_contact);
        let mut bad = HOME;
        bad[3] = 0.0; // joint4 must stay below -0.0698
        assert!(scene.check(&mut d, &bad).out_of_range);
    }
}
