//! The robot as the controller and the sensors know it: the kinematic chain from the URDF's root
//! to the instrument link, with forward kinematics, the wrist Jacobian of the actuated joints and
//! gravity compensation. Nothing here is hard coded for one arm: the scene names the joints.

use nalgebra::{Isometry3, Matrix3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
pub use rapier3d_urdf::urdf_rs;
use std::path::{Path, PathBuf};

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

/// Element nesting depth of an XML text, counted without recursion (comments, declarations and
/// self-closing elements handled; quoted `>` inside attributes is rare in URDF and only makes the
/// count larger).
fn xml_depth(text: &str) -> usize {
    let bytes = text.as_bytes();
    let (mut depth, mut deepest, mut i) = (0usize, 0usize, 0usize);
    while let Some(off) = bytes[i..].iter().position(|&b| b == b'<') {
        let start = i + off;
        let end = bytes[start..]
            .iter()
            .position(|&b| b == b'>')
            .map_or(bytes.len(), |e| start + e);
        let tag = &bytes[start + 1..end.min(bytes.len())];
        match tag.first() {
            Some(b'/') => depth = depth.saturating_sub(1),
            Some(b'?') | Some(b'!') => {}
            Some(_) if tag.last() == Some(&b'/') => deepest = deepest.max(depth + 1),
            Some(_) => {
                depth += 1;
                deepest = deepest.max(depth);
            }
            None => {}
        }
        i = (end + 1).min(bytes.len());
    }
    deepest
}

/// The URDF's sanity before anything is built: unique names, a tree, finite origins and axes,
/// masses that are finite and ≥ 0, and for a massive link a symmetric positive-definite inertia
/// that obeys the triangle inequality. Names the link or joint, the field and the value.
fn check_urdf(robot: &urdf_rs::Robot, path: &Path) -> Result<(), RobotError> {
    let invalid = |element: &'static str,
                   name: &str,
                   field: &'static str,
                   value: f64,
                   requirement: &'static str| RobotError::Invalid {
        path: path.to_owned(),
        element,
        name: name.to_owned(),
        field,
        value,
        requirement,
    };
    let structure = |message: String| RobotError::Structure {
        path: path.to_owned(),
        message,
    };
    let mut links = std::collections::BTreeSet::new();
    for l in &robot.links {
        if !links.insert(l.name.as_str()) {
            return Err(structure(format!("two links are named `{}`", l.name)));
        }
        let m = l.inertial.mass.value;
        if !(m.is_finite() && (0.0..=1e6).contains(&m)) {
            return Err(invalid(
                "link",
                &l.name,
                "inertial.mass",
                m,
                "finite, in [0, 1e6] kg",
            ));
        }
        for v in l
            .inertial
            .origin
            .xyz
            .0
            .iter()
            .chain(&l.inertial.origin.rpy.0)
        {
            if !(v.is_finite() && v.abs() <= 1e3) {
                return Err(invalid(
                    "link",
                    &l.name,
                    "inertial.origin",
                    *v,
                    "finite, within 1 km",
                ));
            }
        }
        let i = &l.inertial.inertia;
        for v in [i.ixx, i.ixy, i.ixz, i.iyy, i.iyz, i.izz] {
            if !(v.is_finite() && v.abs() <= 1e6) {
                return Err(invalid(
                    "link",
                    &l.name,
                    "inertial.inertia",
                    v,
                    "finite, within 1e6 kg·m²",
                ));
            }
        }
        if m > 0.0 {
            let e = inertia_matrix(i).symmetric_eigenvalues();
            let (lo, sum) = (e.min(), e.sum());
            if !(lo > 0.0) {
                return Err(invalid(
                    "link",
                    &l.name,
                    "inertial.inertia (smallest principal moment)",
                    lo,
                    "> 0: a massive link's inertia is positive definite",
                ));
            }
            // Each principal moment is at most the sum of the other two (a real body).
            if let Some(&big) = e.iter().find(|&&p| p > (sum - p) * (1.0 + 1e-9)) {
                return Err(invalid(
                    "link",
                    &l.name,
                    "inertial.inertia (a principal moment)",
                    big,
                    "at most the sum of the other two (the triangle inequality of a real body)",
                ));
            }
        }
    }
    let mut joints = std::collections::BTreeSet::new();
    let mut children = std::collections::BTreeSet::new();
    for j in &robot.joints {
        if !joints.insert(j.name.as_str()) {
            return Err(structure(format!("two joints are named `{}`", j.name)));
        }
        for (role, link) in [("parent", &j.parent.link), ("child", &j.child.link)] {
            if !links.contains(link.as_str()) {
                return Err(structure(format!(
                    "joint `{}`: its {role} link `{link}` is not in the URDF",
                    j.name
                )));
            }
        }
        if !children.insert(j.child.link.as_str()) {
            return Err(structure(format!(
                "link `{}` is the child of two joints: the links do not form a tree",
                j.child.link
            )));
        }
        for v in j.origin.xyz.0.iter().chain(&j.origin.rpy.0) {
            if !(v.is_finite() && v.abs() <= 1e3) {
                return Err(invalid(
                    "joint",
                    &j.name,
                    "origin",
                    *v,
                    "finite, within 1 km",
                ));
            }
        }
        for v in &j.axis.xyz.0 {
            if !v.is_finite() {
                return Err(invalid("joint", &j.name, "axis", *v, "finite"));
            }
        }
    }
    let roots = robot
        .links
        .iter()
        .filter(|l| !children.contains(l.name.as_str()))
        .count();
    if roots != 1 && !robot.links.is_empty() {
        return Err(structure(format!(
            "{roots} links have no parent joint: a URDF tree has exactly one root"
        )));
    }
    Ok(())
}

fn iso(pose: &rapier3d_urdf::urdf_rs::Pose) -> Isometry3<f64> {
    let [x, y, z] = pose.xyz.0;
    let [r, p, yaw] = pose.rpy.0;
    // URDF rpy: fixed axes x, y, z, i.e. R = Rz(yaw) Ry(pitch) Rx(roll).
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_euler_angles(r, p, yaw),
    )
}

impl KinematicChain {
    /// The chain from the root of `robot` (read from `source`) to the link `tip`.
    pub fn from_urdf(
        robot: &rapier3d_urdf::urdf_rs::Robot,
        source: &Path,
        tip: &str,
    ) -> Result<Self, RobotError> {
        use rapier3d_urdf::urdf_rs::JointType;
        let missing = |kind, name: &str, available: Vec<&str>| RobotError::Missing {
            path: source.to_owned(),
            kind,
            name: name.to_owned(),
            available: available.join(", "),
        };
        if !robot.links.iter().any(|l| l.name == tip) {
            return Err(missing(
                "link",
                tip,
                robot.links.iter().map(|l| l.name.as_str()).collect(),
            ));
        }
        // Walk from the tip to the root through parent joints.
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
        let link_of = |name: &str| robot.links.iter().find(|l| l.name == name);
        let mut links = Vec::new();
        let mut joints = Vec::new();
        let mut movable = Vec::new();
        let root = link_of(&current).ok_or_else(|| {
            missing(
                "link",
                &current,
                robot.links.iter().map(|l| l.name.as_str()).collect(),
            )
        })?;
        let make_link = |l: &rapier3d_urdf::urdf_rs::Link| {
            let inertial = iso(&l.inertial.origin);
            let r = inertial.rotation.to_rotation_matrix();
            ChainLink {
                name: l.name.clone(),
                mass: l.inertial.mass.value,
                com_link: Point3::from(inertial.translation.vector),
                inertia_link: r.matrix()
                    * inertia_matrix(&l.inertial.inertia)
                    * r.matrix().transpose(),
            }
        };
        links.push(make_link(root));
        for &k in &joint_idx {
            let j = &robot.joints[k];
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
            let axis = Vector3::from(j.axis.xyz.0);
            let axis = Unit::try_new(axis, 1e-9).ok_or_else(|| RobotError::Invalid {
                path: source.to_owned(),
                element: "joint",
                name: j.name.clone(),
                field: "axis",
                value: axis.norm(),
                requirement: "a non-zero vector",
            })?;
            let limits = match j.joint_type {
                JointType::Revolute => (j.limit.lower, j.limit.upper),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            if limits.0 > limits.1 {
                return Err(RobotError::Invalid {
                    path: source.to_owned(),
                    element: "joint",
                    name: j.name.clone(),
                    field: "limit.upper",
                    value: limits.1,
                    requirement: "≥ limit.lower",
                });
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
                    return Err(RobotError::Invalid {
                        path: source.to_owned(),
                        element: "joint",
                        name: j.name.clone(),
                        field,
                        value,
                        requirement: "≥ 0",
                    });
                }
            }
            if movable_joint {
                movable.push(joints.len());
            }
            joints.push(ChainJoint {
                name: j.name.clone(),
                movable: movable_joint,
                parent_from_joint: iso(&j.origin),
                axis,
                limits,
                effort: j.limit.effort,
                damping,
                friction,
            });
            let child = link_of(&j.child.link).ok_or_else(|| {
                missing(
                    "link",
                    &j.child.link,
                    robot.links.iter().map(|l| l.name.as_str()).collect(),
                )
            })?;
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
            links.push(make_link(child));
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
