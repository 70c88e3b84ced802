//! The Panda as firmware sees it: a [`Chain`] (`mlcur-core`'s forward kinematics and collision
//! enclosures) built from the MuJoCo model; the obstacles of a context are
//! [`mlcur_core::panda::obstacles`]. With these the controller checks a trajectory against the obstacles itself, in f32, before it moves;
//! MuJoCo only verifies the result.
//!
//! Each collision geom of the arm, the hand and the fingers becomes one [`Solid`]: the vertices of
//! MuJoCo's convex hull of it (MuJoCo collides meshes by these hulls; a box by its corners), with
//! [`Solid::around`]'s box along the geom's own axes (MuJoCo aligns a mesh geom with its principal
//! axes) and capsule as the quick test in front, padded by [`PAD`]. The hand and fingers move
//! with link 7: the fingers stay open at [`super::scene::FINGERS`], as in every movement.

use mlcur_core::{Chain, JointLimits, LimitsError, Pose, Real, Solid};
use mujoco_rs::prelude::*;

use super::scene::{JOINTS, Scene};

/// Collision geoms of the Menagerie Panda: 10 on the links, 1 on the hand, 6 on each finger.
pub const SOLIDS: usize = 23;

/// The Panda's chain as firmware holds it, borrowing the hull vertices.
pub type PandaChain<'v> = Chain<'v, f32, JOINTS, SOLIDS>;

/// Everything the Panda's [`PandaChain`] is made of, owned: in f32 as firmware holds it, or
/// widened to f64 ([`PandaGeometry::widened`]) for the host's comparison.
#[derive(Debug, Clone, PartialEq)]
pub struct PandaGeometry<T = f32> {
    /// Pose of link 0 in the world.
    pub base: Pose<T>,
    /// Fixed pose of each joint's frame in the frame before it.
    pub joints: [Pose<T>; JOINTS],
    /// One solid per collision geom.
    pub solids: [Solid<T>; SOLIDS],
    /// The hull vertices of every solid, in the frames they move with.
    pub vertices: Vec<[T; 3]>,
    /// The `ee` site in link 7's frame.
    pub tool: [T; 3],
    /// The joint limits firmware checks ([`mlcur_core::panda::limits`]).
    pub limits: JointLimits<T, JOINTS>,
}

impl<T: Real> PandaGeometry<T> {
    /// The chain over these parts; the core checks them again.
    pub fn chain(&self) -> Result<Chain<'_, T, JOINTS, SOLIDS>, mlcur_core::GeometryError> {
        Chain::new(self.base, self.joints, self.solids, &self.vertices, JOINTS, self.tool)
    }
}

/// Padding of every enclosure (m): covers the f32 rounding of the forward kinematics (about a
/// micrometre) with a wide margin.
pub const PAD: f64 = 5e-4;

/// Why the chain could not be built from the model.
#[derive(Debug, thiserror::Error)]
pub enum GeometryError {
    /// An element the chain needs is not in the model.
    #[error("the Panda model has no {0}")]
    Missing(String),
    /// The model's structure is not the one the chain describes.
    #[error("the Panda model does not fit the chain: {0}")]
    Shape(String),
    /// The core rejected the description.
    #[error("the core rejected the Panda chain: {0}")]
    Core(#[from] mlcur_core::GeometryError),
    /// The core rejected the joint limits.
    #[error("the core rejected the Panda joint limits: {0}")]
    Limits(#[from] LimitsError),
}

type Frame = ([[f64; 3]; 3], [f64; 3]);

fn frame(pos: &[f64; 3], mat: &[f64; 9]) -> Frame {
    ([[mat[0], mat[1], mat[2]], [mat[3], mat[4], mat[5]], [mat[6], mat[7], mat[8]]], *pos)
}

/// `p` (world) in the frame `f`.
fn into_frame(f: &Frame, p: &[f64; 3]) -> [f64; 3] {
    let d = [p[0] - f.1[0], p[1] - f.1[1], p[2] - f.1[2]];
    std::array::from_fn(|c| (0..3).map(|r| f.0[r][c] * d[r]).sum())
}

/// Direction `v` (world) in the frame `f`.
fn vector_into_frame(f: &Frame, v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|c| (0..3).map(|r| f.0[r][c] * v[r]).sum())
}

/// `child` (world) relative to `parent` (world), as a core pose.
fn relative(parent: &Frame, child: &Frame) -> Pose<f32> {
    let columns: [[f64; 3]; 3] = std::array::from_fn(|c| {
        vector_into_frame(parent, &[child.0[0][c], child.0[1][c], child.0[2][c]])
    });
    Pose {
        rotation: std::array::from_fn(|r| std::array::from_fn(|c| columns[c][r] as f32)),
        translation: into_frame(parent, &child.1).map(|v| v as f32),
    }
}

impl PandaGeometry<f32> {
    /// The same parts in f64 (every value widened exactly).
    pub fn widened(&self) -> Result<PandaGeometry<f64>, LimitsError> {
        let v3 = |v: [f32; 3]| v.map(f64::from);
        let pose =
            |p: Pose<f32>| Pose { rotation: p.rotation.map(v3), translation: v3(p.translation) };
        let solid = |s: Solid<f32>| Solid {
            frame: s.frame,
            centre: v3(s.centre),
            half_edges: s.half_edges.map(v3),
            ends: s.ends.map(v3),
            radius: f64::from(s.radius),
            hull: s.hull,
        };
        let l = &self.limits;
        Ok(PandaGeometry {
            base: pose(self.base),
            joints: self.joints.map(pose),
            solids: self.solids.map(solid),
            vertices: self.vertices.iter().map(|v| v3(*v)).collect(),
            tool: v3(self.tool),
            limits: JointLimits::new(
                l.lower().map(f64::from),
                l.upper().map(f64::from),
                l.speed().map(f64::from),
            )?,
        })
    }

    /// The parts as a Rust module for firmware, data only: constants for the poses and the
    /// solids, the vertices as a static (kept in flash). Every f32 is written so that it reads
    /// back to the same bits.
    pub fn firmware_source(&self) -> String {
        let v3 = |v: &[f32; 3]| format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2]);
        let pose = |p: &Pose<f32>| {
            format!(
                "Pose {{ rotation: [{}, {}, {}], translation: {} }}",
                v3(&p.rotation[0]),
                v3(&p.rotation[1]),
                v3(&p.rotation[2]),
                v3(&p.translation)
            )
        };
        let mut out = String::from(
            "//! The Franka Panda (MuJoCo Menagerie model) as `mlcur_core::Chain` parts, for firmware:\n\
             //! data only (the task's constants and functions are `mlcur_core::panda`).\n\
             //! Generated by `cargo run -p mlcur-sim -- panda-firmware --rust <this file>`; do not\n\
             //! edit.\n\n\
             use mlcur_core::panda::JOINTS;\n\
             use mlcur_core::{Pose, Solid};\n\n",
        );
        out.push_str(&format!("/// Solids.\npub const SOLIDS: usize = {SOLIDS};\n"));
        out.push_str(&format!(
            "/// Pose of link 0 in the world.\npub const BASE: Pose<f32> = {};\n",
            pose(&self.base)
        ));
        out.push_str("/// Fixed pose of each joint's frame in the frame before it.\npub const JOINT_POSES: [Pose<f32>; JOINTS] = [\n");
        for j in &self.joints {
            out.push_str(&format!("    {},\n", pose(j)));
        }
        out.push_str("];\n/// One solid per collision geom.\npub const SOLID_PARTS: [Solid<f32>; SOLIDS] = [\n");
        for s in &self.solids {
            out.push_str(&format!(
                "    Solid {{ frame: {}, centre: {}, half_edges: [{}, {}, {}], ends: [{}, {}], radius: {:?}, hull: [{}, {}] }},\n",
                s.frame,
                v3(&s.centre),
                v3(&s.half_edges[0]),
                v3(&s.half_edges[1]),
                v3(&s.half_edges[2]),
                v3(&s.ends[0]),
                v3(&s.ends[1]),
                s.radius,
                s.hull[0],
                s.hull[1]
            ));
        }
        out.push_str(&format!(
            "];\n/// The `ee` site in link 7's frame.\npub const TOOL: [f32; 3] = {};\n",
            v3(&self.tool)
        ));
        out.push_str(&format!(
            "/// Hull vertices of the solids, in the frames they move with.\n\
             pub static VERTICES: [[f32; 3]; {}] = [\n",
            self.vertices.len()
        ));
        for v in &self.vertices {
            out.push_str(&format!("    {},\n", v3(v)));
        }
        out.push_str("];\n");
        out
    }

    /// The parts from the scene's model: link0 as the base, joints 1 to 7 about their bodies' z
    /// axes, one solid per collision geom, the tool at the `ee` site.
    pub fn from_scene(scene: &Scene) -> Result<PandaGeometry, GeometryError> {
        let model = &scene.model;
        let body = |name: &str| {
            model
                .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                .ok_or_else(|| GeometryError::Missing(format!("body {name}")))
        };
        let links: Vec<usize> =
            (0..=JOINTS).map(|k| body(&format!("link{k}"))).collect::<Result<_, _>>()?;
        // The reference configuration: every joint at 0, so a link's pose relative to the one before
        // is the fixed part of its joint.
        let mut data = scene.data();
        scene.check(&mut data, &[0.0; JOINTS]);
        for j in 1..=JOINTS {
            let joint = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("joint{j}"))
                .ok_or_else(|| GeometryError::Missing(format!("joint{j}")))?;
            let (axis, pos) = (model.jnt_axis()[joint], model.jnt_pos()[joint]);
            if axis != [0.0, 0.0, 1.0]
                || pos != [0.0; 3]
                || model.jnt_bodyid()[joint] as usize != links[j]
            {
                return Err(GeometryError::Shape(format!(
                    "joint{j} does not turn about link{j}'s z axis"
                )));
            }
        }
        let world: Vec<Frame> =
            links.iter().map(|&b| frame(&data.xpos()[b], &data.xmat()[b])).collect();
        let identity = ([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], [0.0; 3]);
        let base = relative(&identity, &world[0]);
        let joints: [Pose<f32>; JOINTS] =
            std::array::from_fn(|j| relative(&world[j], &world[j + 1]));
        // The frame a body moves with: its nearest ancestor among the links (the hand and the fingers
        // move with link 7).
        let frame_of = |mut b: usize| loop {
            if let Some(k) = links.iter().position(|&l| l == b) {
                return Some(k);
            }
            if b == 0 {
                return None;
            }
            b = model.body_parentid()[b] as usize;
        };
        let mut solids = Vec::new();
        let mut vertices: Vec<[f32; 3]> = Vec::new();
        for g in 0..model.ffi().ngeom as usize {
            let collides = model.geom_contype()[g] != 0 || model.geom_conaffinity()[g] != 0;
            let Some(k) = frame_of(model.geom_bodyid()[g] as usize) else { continue };
            if !collides || scene.obstacles.contains(&g) {
                continue;
            }
            let gf = frame(&data.geom_xpos()[g], &data.geom_xmat()[g]);
            let local: Vec<[f64; 3]> = match MjtGeom::from(model.geom_type()[g]) {
                MjtGeom::mjGEOM_MESH => {
                    let mesh = model.geom_dataid()[g] as usize;
                    let start = model.mesh_vertadr()[mesh] as usize;
                    let count = model.mesh_vertnum()[mesh] as usize;
                    let all = &model.mesh_vert()[start..start + count];
                    // MuJoCo's convex hull of the mesh (qhull's, the one it collides with): numvert,
                    // numface, then vert_edgeadr[numvert], then vert_globalid[numvert].
                    match usize::try_from(model.mesh_graphadr()[mesh]) {
                        Ok(at) => {
                            let graph = &model.mesh_graph()[at..];
                            let n = graph[0] as usize;
                            graph[2 + n..2 + 2 * n]
                                .iter()
                                .map(|&i| all[i as usize].map(f64::from))
                                .collect()
                        }
                        Err(_) => all.iter().map(|v| v.map(f64::from)).collect(),
                    }
                }
                MjtGeom::mjGEOM_BOX => {
                    let s = model.geom_size()[g];
                    (0..8)
                        .map(|i| {
                            std::array::from_fn(|a| if i >> a & 1 == 1 { s[a] } else { -s[a] })
                        })
                        .collect()
                }
                other => {
                    return Err(GeometryError::Shape(format!("collision geom {g} is a {other:?}")));
                }
            };
            // Into the link frame: vertices through the world, axes as the geom's.
            let to_world = |p: &[f64; 3]| -> [f64; 3] {
                std::array::from_fn(|r| gf.1[r] + (0..3).map(|c| gf.0[r][c] * p[c]).sum::<f64>())
            };
            let points: Vec<[f64; 3]> =
                local.iter().map(|p| into_frame(&world[k], &to_world(p))).collect();
            let axes: [[f64; 3]; 3] = std::array::from_fn(|c| {
                vector_into_frame(&world[k], &[gf.0[0][c], gf.0[1][c], gf.0[2][c]])
            });
            let hull = [vertices.len(), vertices.len() + points.len()];
            let points: Vec<[f32; 3]> = points.iter().map(|p| p.map(|v| v as f32)).collect();
            let axes = axes.map(|a| a.map(|v| v as f32));
            solids.push(Solid::around(k, &points, &axes, hull, PAD as f32));
            vertices.extend(points);
        }
        let solids: [Solid<f32>; SOLIDS] = solids.try_into().map_err(|s: Vec<_>| {
            GeometryError::Shape(format!(
                "{} collision geoms on the robot, the chain has {SOLIDS}",
                s.len()
            ))
        })?;
        let ee = into_frame(&world[JOINTS], &data.site_xpos()[scene.ee]).map(|v| v as f32);
        let limits = mlcur_core::panda::limits()?;
        let geometry = PandaGeometry { base, joints, solids, vertices, tool: ee, limits };
        geometry.chain()?;
        Ok(geometry)
    }
}

#[cfg(test)]
mod tests {
    use rand::rngs::ChaCha8Rng;
    use rand::{RngExt, SeedableRng};

    use super::*;
    use crate::panda::demonstrator::PandaDemonstrator;

    fn random_q(scene: &Scene, rng: &mut ChaCha8Rng) -> [f64; JOINTS] {
        std::array::from_fn(|j| rng.random_range(scene.range[j][0]..scene.range[j][1]))
    }

    #[test]
    fn forward_kinematics_match_mujoco() {
        let scene = Scene::load().unwrap();
        let geometry = PandaGeometry::from_scene(&scene).unwrap();
        let chain = geometry.chain().unwrap();
        let mut data = scene.data();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut worst = 0.0f64;
        for _ in 0..200 {
            let q = random_q(&scene, &mut rng);
            let ee = scene.check(&mut data, &q).ee;
            let tool = chain.tool(&q.map(|v| v as f32));
            for a in 0..3 {
                worst = worst.max((f64::from(tool[a]) - ee[a]).abs());
            }
        }
        assert!(worst < 1e-5, "the chain's tool is {worst} m from MuJoCo's site");
    }

    #[test]
    fn the_chain_finds_every_contact_mujoco_finds_and_passes_the_demonstrations() {
        let scene = Scene::load().unwrap();
        let geometry = PandaGeometry::from_scene(&scene).unwrap();
        let chain = geometry.chain().unwrap();
        let demos = PandaDemonstrator::default().generate(&scene, 40, 11);
        let mut data = scene.data();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (mut contacts, mut found, mut clear, mut false_alarms) = (0, 0, 0, 0);
        let (mut states, mut flagged) = (0, 0);
        for d in &demos {
            let own = mlcur_core::panda::obstacles(&d.context.map(|v| v as f32), 0.0).unwrap();
            for (i, q) in d.trajectory.iter().enumerate() {
                let q32 = q.map(|v| v as f32);
                // The demonstration's own scene, where MuJoCo found no contact (the demonstrator
                // keeps only those), though it passes some obstacles within a millimetre.
                states += 1;
                flagged += usize::from(chain.first_contact(&q32, &own).unwrap().is_some());
                if i % 3 != 0 {
                    continue;
                }
                // Obstacles moved by up to 6 cm: many contacts and many near misses.
                let mut c = d.context;
                for v in c.iter_mut().take(3) {
                    *v += rng.random_range(-0.06..0.06);
                }
                scene.place(&mut data, &c);
                let mujoco = scene.check(&mut data, q).obstacle_contact;
                let ours = chain
                    .first_contact(
                        &q32,
                        &mlcur_core::panda::obstacles(&c.map(|v| v as f32), 0.0).unwrap(),
                    )
                    .unwrap()
                    .is_some();
                if mujoco {
                    contacts += 1;
                    found += usize::from(ours);
                } else {
                    clear += 1;
                    false_alarms += usize::from(ours);
                }
            }
        }
        eprintln!(
            "MuJoCo contacts {contacts}, the chain finds {found}; MuJoCo clear {clear}, the chain \
             reports {false_alarms}; demonstration states reported {flagged} of {states}"
        );
        assert!(contacts >= 50, "too few contacts to test: {contacts}");
        assert_eq!(found, contacts, "the chain missed a contact");
        // The hull test is exact up to rounding, so false alarms stay rare.
        assert!(false_alarms * 100 <= clear, "{false_alarms} false alarms of {clear}");
        assert!(flagged * 1000 <= states, "{flagged} of {states} demonstration states reported");
    }
}
