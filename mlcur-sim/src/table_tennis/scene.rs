//! The table tennis scene in MuJoCo: `fancy-gym` 0.3.0's `table_tennis_env.xml` (a Barrett WAM
//! with seven torque motors hanging over the robot's end of the table, the table with its net,
//! a ball on three slide joints), installed into `.mlcur/table_tennis` by tests/scripts/setup.sh.

use std::path::{Path, PathBuf};

use mlcur_core::table_tennis::{CONTEXT, JOINTS, START, launch};
use mujoco_rs::prelude::*;

/// Why the scene could not be built.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The scene is not installed.
    #[error(
        "the table tennis scene is missing at {0} (run `bash tests/scripts/setup.sh`, which installs MuJoCo 3.17.0 and the scene)"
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
    #[error("the table tennis scene has no {0}")]
    Element(String),
}

/// Where setup.sh installs the scene (override with `MLCUR_TABLE_TENNIS_DIR`).
pub fn scene_dir() -> PathBuf {
    std::env::var_os("MLCUR_TABLE_TENNIS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../.mlcur/table_tennis"))
}

/// The arm's joints, in the order of the motors.
const ARM_JOINTS: [&str; JOINTS] = [
    "wam/base_yaw_joint_right",
    "wam/shoulder_pitch_joint_right",
    "wam/shoulder_yaw_joint_right",
    "wam/elbow_pitch_joint_right",
    "wam/wrist_yaw_joint_right",
    "wam/wrist_pitch_joint_right",
    "wam/palm_yaw_joint_right",
];

/// The compiled scene and the indices the task reads.
#[derive(Debug)]
pub struct Scene {
    /// The MuJoCo model.
    pub model: MjModel,
    /// qpos and qvel addresses of the arm's joints.
    pub arm: [(usize, usize); JOINTS],
    /// qpos and qvel addresses of the ball's slide joints x, y, z.
    pub ball: [(usize, usize); 3],
    /// Geoms: the ball, the racket's two faces, the table top, the floor.
    pub ball_geom: usize,
    /// The racket's front face.
    pub bat: usize,
    /// The racket's back face.
    pub bat_back: usize,
    /// The table top.
    pub table: usize,
    /// The floor.
    pub floor: usize,
    /// The racket's centre.
    pub paddle_site: usize,
    /// The ball's body.
    pub ball_body: usize,
}

impl Scene {
    /// Compiles the installed scene.
    pub fn load() -> Result<Scene, SceneError> {
        let path = scene_dir().join("xml/table_tennis_env.xml");
        if !path.is_file() {
            return Err(SceneError::Missing(scene_dir()));
        }
        let model = MjModel::from_xml(&path)
            .map_err(|e| SceneError::Load { path: path.clone(), message: e.to_string() })?;
        let id = |kind: MjtObjBase, name: &str| {
            model.name_to_id(kind, name).ok_or_else(|| SceneError::Element(name.to_string()))
        };
        let joint = |name: &str| -> Result<(usize, usize), SceneError> {
            let j = id(MjtObjBase::mjOBJ_JOINT, name)?;
            Ok((model.jnt_qposadr()[j] as usize, model.jnt_dofadr()[j] as usize))
        };
        let mut arm = [(0, 0); JOINTS];
        for (a, name) in arm.iter_mut().zip(ARM_JOINTS) {
            *a = joint(name)?;
        }
        let ball = [joint("tar_x")?, joint("tar_y")?, joint("tar_z")?];
        let geom = |name: &str| id(MjtObjBase::mjOBJ_GEOM, name);
        Ok(Scene {
            ball_geom: geom("target_ball_contact")?,
            bat: geom("bat")?,
            bat_back: geom("bat_back")?,
            table: geom("table_tennis_table")?,
            floor: geom("floor")?,
            paddle_site: id(MjtObjBase::mjOBJ_SITE, "wam/paddle_center")?,
            ball_body: id(MjtObjBase::mjOBJ_BODY, "target_ball")?,
            arm,
            ball,
            model,
        })
    }

    /// A fresh MuJoCo state of this scene.
    pub fn data(&self) -> MjData<&MjModel> {
        self.model.make_data()
    }

    /// The environment's reset for `context`: the arm at rest at [`START`], the ball launched
    /// from the context's (x, y) at the launch height with the launch velocity.
    pub fn reset(&self, data: &mut MjData<&MjModel>, context: &[f64; CONTEXT]) {
        data.reset();
        let (position, velocity) = launch(context);
        {
            let qpos = data.qpos_mut();
            for (&(q, _), &v) in self.arm.iter().zip(&START) {
                qpos[q] = v;
            }
            for (&(q, _), &v) in self.ball.iter().zip(&position) {
                qpos[q] = v;
            }
        }
        {
            let qvel = data.qvel_mut();
            for &(_, d) in &self.arm {
                qvel[d] = 0.0;
            }
            for (&(_, d), &v) in self.ball.iter().zip(&velocity) {
                qvel[d] = v;
            }
        }
        data.forward();
    }

    /// The arm's joint positions and velocities.
    pub fn arm_state(&self, data: &MjData<&MjModel>) -> ([f64; JOINTS], [f64; JOINTS]) {
        let (qpos, qvel) = (data.qpos(), data.qvel());
        (self.arm.map(|(q, _)| qpos[q]), self.arm.map(|(_, d)| qvel[d]))
    }

    /// The ball's centre (m).
    pub fn ball_position(&self, data: &MjData<&MjModel>) -> [f64; 3] {
        data.xpos()[self.ball_body]
    }

    /// Whether geoms `a` and `b` touch in the current state.
    pub fn touching(&self, data: &MjData<&MjModel>, a: usize, b: usize) -> bool {
        data.contact().iter().any(|c| {
            let (g1, g2) = (c.geom1 as usize, c.geom2 as usize);
            (g1 == a && g2 == b) || (g1 == b && g2 == a)
        })
    }
}
