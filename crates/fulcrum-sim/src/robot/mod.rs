//! The robot as the controller and the sensors know it: the kinematic chain from the URDF's root
//! to the instrument link, with forward kinematics, the wrist Jacobian of the actuated joints and
//! gravity compensation. Nothing here is hard coded for one arm: the scene names the joints.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
pub use rapier3d_urdf::urdf_rs;
use std::path::{Path, PathBuf};

mod urdf_checks;
use urdf_checks::{check_urdf, xml_depth};

/// What can be wrong with a URDF or the roles a scene gives its joints; every variant names the
/// file and the element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum RobotError {
    /// The file could not be read.
    #[error("{path}: cannot read the URDF: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        message: String,
    },
    /// The XML is not a valid URDF.
    #[error("{path}: not a valid URDF: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A link or joint the scene names is not in the URDF.
    #[error("{path}: no {kind} named `{name}` (the URDF has: {available})")]
    Missing {
        /// The file.
        path: PathBuf,
        /// `link` or `joint`.
        kind: &'static str,
        /// The name asked for.
        name: String,
        /// The names present.
        available: String,
    },
    /// A value in the URDF is out of range.
    #[error("{path}: {element} `{name}`: {field} = {value} is invalid: it must be {requirement}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// `link` or `joint`.
        element: &'static str,
        /// Its name.
        name: String,
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
        /// What it must be.
        requirement: &'static str,
    },
    /// The joints do not form what the scene says (not on the chain, wrong type, wrist axes not
    /// meeting).
    #[error("{path}: {message}")]
    Structure {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A joint of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainJoint {
    /// Name in the URDF.
    pub name: String,
    /// `true` for revolute and continuous joints, `false` for fixed ones.
    pub movable: bool,
    /// The joint's origin: pose of the joint frame in the parent link frame.
    pub parent_from_joint: Isometry3<f64>,
    /// Rotation axis in the joint frame (unit).
    pub axis: Unit<Vector3<f64>>,
    /// Lower and upper position limits, rad (±∞ for continuous joints).
    pub limits: (f64, f64),
    /// Effort limit, N·m (0: passive or unlimited in the URDF).
    pub effort: f64,
    /// Viscous damping from `<dynamics>`, N·m·s/rad.
    pub damping: f64,
    /// Coulomb friction from `<dynamics>`, N·m.
    pub friction: f64,
}

/// A link of the chain.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainLink {
    /// Name in the URDF.
    pub name: String,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass in the link frame, m.
    pub com_link: Point3<f64>,
    /// Inertia about the centre of mass, in the link frame's axes, kg·m².
    pub inertia_link: Matrix3<f64>,
}

/// The chain from the URDF root to one link: `links[0]` is the root, `links[k + 1]` the child of
/// `joints[k]`.
#[derive(Debug, Clone, PartialEq)]
pub struct KinematicChain {
    /// The URDF file.
    pub source: PathBuf,
    /// The robot's name.
    pub robot_name: String,
    /// Links from the root.
    pub links: Vec<ChainLink>,
    /// Joints from the root.
    pub joints: Vec<ChainJoint>,
    /// Indices into `joints` of the movable joints: the order of a configuration vector `q`.
    pub movable: Vec<usize>,
}

/// Reads and parses a URDF file.
pub fn read_urdf(path: &Path) -> Result<rapier3d_urdf::urdf_rs::Robot, RobotError> {
    let text = crate::input::read_text(path, crate::input::TEXT_CAP).map_err(|message| {
        RobotError::Read {
            path: path.to_owned(),
            message,
        }
    })?;
    parse_urdf(&text, path)
}

/// Parses and checks URDF `text` (`path` names it in errors): what [`read_urdf`] does after
/// reading the file.
pub fn parse_urdf(text: &str, path: &Path) -> Result<rapier3d_urdf::urdf_rs::Robot, RobotError> {
    let depth = xml_depth(text);
    if depth > MAX_XML_DEPTH {
        // The XML reader recurses per element: 50 000 nested elements overflowed the stack.
        return Err(RobotError::Parse {
            path: path.to_owned(),
            message: format!(
                "elements nested {depth} deep: a URDF nests at most {MAX_XML_DEPTH} (robot, link, inertial, …)"
            ),
        });
    }
    let robot = rapier3d_urdf::urdf_rs::read_from_string(text).map_err(|e| RobotError::Parse {
        path: path.to_owned(),
        message: e.to_string(),
    })?;
    check_urdf(&robot, path)?;
    Ok(robot)
}

/// Deepest element nesting a URDF may have (a URDF needs about 5).
pub const MAX_XML_DEPTH: usize = 64;

fn iso(pose: &rapier3d_urdf::urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    // URDF rpy: fixed axes x, y, z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll).
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

/// No link `name` in `robot` (read from `source`): the error lists the links it has.
fn missing_link(robot: &urdf_rs::Robot, source: &Path, name: &str) -> RobotError {
    RobotError::Missing {
        path: source.to_owned(),
        kind: "link",
        name: name.to_owned(),
        available: robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .collect::<Vec<&str>>()
            .join(", "),
    }
}

/// The root link's name and the indices into `robot.joints` of the joints from it to `tip`
/// (walked from the tip through parent joints).
fn joints_from_root(
    robot: &urdf_rs::Robot,
    source: &Path,
    tip: &str,
) -> Result<(String, Vec<usize>), RobotError> {
    let mut joint_idx = Vec::new();
    let mut current = tip.to_owned();
    while let Some((k, j)) = robot
        .joints
        .iter()
        .enumerate()
        .find(|(_, j)| j.child.link == current)
    {
        if joint_idx.contains(&k) {
            return Err(RobotError::Structure {
                path: source.to_owned(),
                message: format!("joint `{}` closes a loop", j.name),
            });
        }
        joint_idx.push(k);
        current = j.parent.link.clone();
    }
    joint_idx.reverse();
    Ok((current, joint_idx))
}

/// A URDF link as the chain holds it (inertia turned into the link frame's axes).
fn chain_link(l: &urdf_rs::Link) -> ChainLink {
    let inertial = iso(&l.inertial.origin);
    let r = inertial.rotation.to_rotation_matrix();
    ChainLink {
        name: l.name.clone(),
        mass: l.inertial.mass.value,
        com_link: Point3::from(inertial.translation.vector),
        inertia_link: r.matrix() * inertia_matrix(&l.inertial.inertia) * r.matrix().transpose(),
    }
}

/// A URDF joint of the chain (read from `source`): revolute, continuous or fixed, with a
/// non-zero axis, ordered limits and damping, friction and effort ≥ 0.
fn chain_joint(j: &urdf_rs::Joint, source: &Path) -> Result<ChainJoint, RobotError> {
    use rapier3d_urdf::urdf_rs::JointType;
    let movable_joint = match j.joint_type {
        JointType::Revolute | JointType::Continuous => true,
        JointType::Fixed => false,
        ref other => {
            return Err(RobotError::Structure {
                path: source.to_owned(),
                message: format!(
                    "joint `{}` is {other:?}: only revolute, continuous and fixed joints are supported",
                    j.name
                ),
            });
        }
    };
    let invalid =
        |field: &'static str, value: f64, requirement: &'static str| RobotError::Invalid {
            path: source.to_owned(),
            element: "joint",
            name: j.name.clone(),
            field,
            value,
            requirement,
        };
    let axis = Vector3::from(j.axis.xyz.0);
    let axis = Unit::try_new(axis, 1e-9)
        .ok_or_else(|| invalid("axis", axis.norm(), "a non-zero vector"))?;
    let limits = match j.joint_type {
        JointType::Revolute => (j.limit.lower, j.limit.upper),
        _ => (f64::NEG_INFINITY, f64::INFINITY),
    };
    if limits.0 > limits.1 {
        return Err(invalid("limit.upper", limits.1, "≥ limit.lower"));
    }
    let (damping, friction) = j
        .dynamics
        .as_ref()
        .map_or((0.0, 0.0), |d| (d.damping, d.friction));
    for (field, value) in [
        ("dynamics.damping", damping),
        ("dynamics.friction", friction),
        ("limit.effort", j.limit.effort),
    ] {
        if !(value >= 0.0) {
            return Err(invalid(field, value, "≥ 0"));
        }
    }
    Ok(ChainJoint {
        name: j.name.clone(),
        movable: movable_joint,
        parent_from_joint: iso(&j.origin),
        axis,
        limits,
        effort: j.limit.effort,
        damping,
        friction,
    })
}

impl KinematicChain {
    /// The chain from the root of `robot` (read from `source`) to the link `tip`.
    pub fn from_urdf(
        robot: &rapier3d_urdf::urdf_rs::Robot,
        source: &Path,
        tip: &str,
    ) -> Result<Self, RobotError> {
        if !robot.links.iter().any(|l| l.name == tip) {
            return Err(missing_link(robot, source, tip));
        }
        let (root, joint_idx) = joints_from_root(robot, source, tip)?;
        let link_of = |name: &str| robot.links.iter().find(|l| l.name == name);
        let mut links = Vec::new();
        let mut joints = Vec::new();
        let mut movable = Vec::new();
        let root = link_of(&root).ok_or_else(|| missing_link(robot, source, &root))?;
        links.push(chain_link(root));
        for &k in &joint_idx {
            let j = &robot.joints[k];
            let joint = chain_joint(j, source)?;
            let movable_joint = joint.movable;
            if movable_joint {
                movable.push(joints.len());
            }
            joints.push(joint);
            let child =
                link_of(&j.child.link).ok_or_else(|| missing_link(robot, source, &j.child.link))?;
            if movable_joint && !(child.inertial.mass.value > 0.0) {
                return Err(RobotError::Invalid {
                    path: source.to_owned(),
                    element: "link",
                    name: child.name.clone(),
                    field: "inertial.mass",
                    value: child.inertial.mass.value,
                    requirement: "> 0 for a link that moves",
                });
            }
            links.push(chain_link(child));
        }
        Ok(Self {
            source: source.to_owned(),
            robot_name: robot.name.clone(),
            links,
            joints,
            movable,
        })
    }

    /// Number of movable joints (the length of `q`).
    pub fn dof(&self) -> usize {
        self.movable.len()
    }

    /// Index into `q` of the movable joint `name`, or an error naming the file and listing the
    /// movable joints.
    pub fn dof_index(&self, name: &str) -> Result<usize, RobotError> {
        self.movable
            .iter()
            .position(|&k| self.joints[k].name == name)
            .ok_or_else(|| RobotError::Missing {
                path: self.source.clone(),
                kind: "movable joint on the chain to the instrument",
                name: name.to_owned(),
                available: self
                    .movable
                    .iter()
                    .map(|&k| self.joints[k].name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// World poses of every link (`links` order) and of every joint frame (`joints` order) at
    /// configuration `q`, with the root at `world_from_root`.
    pub fn poses(
        &self,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        link_poses: &mut Vec<Isometry3<f64>>,
        joint_frames: &mut Vec<Isometry3<f64>>,
    ) {
        link_poses.clear();
        joint_frames.clear();
        link_poses.push(*world_from_root);
        let mut dof = 0;
        for j in &self.joints {
            let world_from_parent = link_poses[link_poses.len() - 1];
            let world_from_joint = world_from_parent * j.parent_from_joint;
            joint_frames.push(world_from_joint);
            let rot = if j.movable {
                let angle = q.get(dof).copied().unwrap_or(0.0);
                dof += 1;
                UnitQuaternion::from_axis_angle(&j.axis, angle)
            } else {
                UnitQuaternion::identity()
            };
            link_poses.push(world_from_joint * rot);
        }
    }

    /// Total mass of the links after (outboard of) joint `k`, kg.
    pub fn outboard_mass(&self, k: usize) -> f64 {
        self.links[k + 1..].iter().map(|l| l.mass).sum()
    }

    /// Generalized gravity torques `Q = Σ_l J_lᵀ m_l g` on every movable joint (`q` order), N·m:
    /// the torques gravity applies; a controller compensates with `−Q`. `links` and `frames` are
    /// scratch buffers (see [`KinematicChain::poses`]), reused so the 1 kHz loop does not allocate.
    pub fn gravity_torques(
        &self,
        world_from_root: &Isometry3<f64>,
        q: &[f64],
        gravity_world: &Vector3<f64>,
        links: &mut Vec<Isometry3<f64>>,
        frames: &mut Vec<Isometry3<f64>>,
        out: &mut [f64],
    ) {
        self.poses(world_from_root, q, links, frames);
        self.gravity_torques_at(links, frames, gravity_world, out);
    }

    /// [`KinematicChain::gravity_torques`] from link poses and joint frames already computed by
    /// [`KinematicChain::poses`].
    pub fn gravity_torques_at(
        &self,
        links: &[Isometry3<f64>],
        frames: &[Isometry3<f64>],
        gravity_world: &Vector3<f64>,
        out: &mut [f64],
    ) {
        for (slot, &k) in out.iter_mut().zip(&self.movable) {
            let o = frames[k].translation.vector;
            let axis = frames[k].rotation * self.joints[k].axis.into_inner();
            *slot = (k + 1..self.links.len())
                .map(|l| {
                    let com = links[l] * self.links[l].com_link;
                    axis.cross(&(com.coords - o))
                        .dot(&(gravity_world * self.links[l].mass))
                })
                .sum();
        }
    }
}

/// Inertia matrix from URDF's six numbers.
pub fn inertia_matrix(i: &rapier3d_urdf::urdf_rs::Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}
