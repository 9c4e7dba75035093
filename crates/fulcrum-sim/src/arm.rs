//! The passive-wrist arm as a scene describes it: which joints are actuated, which form the
//! passive spherical wrist, which link is the instrument; and the kinematics the controller and
//! the sensors use (wrist point, instrument direction, wrist Jacobian, start pose by IK).

use crate::robot::{KinematicChain, RobotError};
use nalgebra::{DMatrix, DVector, Isometry3, Matrix3, Point3, Unit, Vector3};

/// A passive-wrist arm: a [`KinematicChain`] with roles.
#[derive(Debug, Clone)]
pub struct Arm {
    /// The chain from the URDF root to the instrument link.
    pub chain: KinematicChain,
    /// Pose of the URDF root in the world.
    pub world_from_root: Isometry3<f64>,
    /// Indices into `q` of the actuated joints, in the scene's order.
    pub actuated: Vec<usize>,
    /// Indices into `q` of the passive wrist joints.
    pub wrist: Vec<usize>,
    /// Chain joint index of the first wrist joint: its origin is the wrist point.
    wrist_joint: usize,
    /// Instrument axis in the instrument link frame (unit), wrist towards tip.
    pub instrument_axis_link: Unit<Vector3<f64>>,
    /// Instrument length, wrist point to tip, m.
    pub instrument_length: f64,
}

/// The arm's forward kinematics at one configuration: every link pose and joint frame, the wrist
/// point and the instrument direction. Computed once by [`Arm::pose`] and passed to whatever
/// needs it (Jacobian, joint axes, gravity torques), so no result depends on which kinematics
/// call ran last. Reused across steps without allocating.
#[derive(Debug, Clone)]
pub struct ArmPose {
    /// World pose of every link (`chain.links` order).
    links: Vec<Isometry3<f64>>,
    /// World pose of every joint frame (`chain.joints` order).
    frames: Vec<Isometry3<f64>>,
    /// The wrist point, m.
    wrist_world: Point3<f64>,
    /// The instrument direction, wrist towards tip.
    dir_world: Unit<Vector3<f64>>,
}

impl Default for ArmPose {
    fn default() -> Self {
        Self {
            links: Vec::new(),
            frames: Vec::new(),
            wrist_world: Point3::origin(),
            dir_world: Vector3::x_axis(),
        }
    }
}

impl ArmPose {
    /// The wrist point, m.
    pub fn wrist_world(&self) -> Point3<f64> {
        self.wrist_world
    }

    /// The instrument direction (wrist towards tip).
    pub fn dir_world(&self) -> Unit<Vector3<f64>> {
        self.dir_world
    }

    /// World poses of every link (`chain.links` order).
    pub fn links_world(&self) -> &[Isometry3<f64>] {
        &self.links
    }

    /// World poses of every joint frame (`chain.joints` order).
    pub fn frames_world(&self) -> &[Isometry3<f64>] {
        &self.frames
    }
}

impl Arm {
    /// Assigns roles to the chain's joints (by name) and checks the arm is a passive-wrist arm:
    /// the actuated joints come before the wrist joints, and every wrist axis passes through the
    /// wrist point.
    pub fn new(
        chain: KinematicChain,
        world_from_root: Isometry3<f64>,
        actuated: &[String],
        wrist: &[String],
        instrument_axis_link: Vector3<f64>,
        instrument_length: f64,
    ) -> Result<Self, RobotError> {
        let source = chain.source.clone();
        let structure = |message: String| RobotError::Structure {
            path: source.clone(),
            message,
        };
        let actuated_idx = actuated
            .iter()
            .map(|n| chain.dof_index(n))
            .collect::<Result<Vec<_>, _>>()?;
        let wrist_idx = wrist
            .iter()
            .map(|n| chain.dof_index(n))
            .collect::<Result<Vec<_>, _>>()?;
        if wrist_idx.is_empty() {
            return Err(structure("the scene names no wrist joints".into()));
        }
        if let (Some(a), Some(w)) = (actuated_idx.iter().max(), wrist_idx.iter().min())
            && a > w
        {
            return Err(structure(format!(
                "actuated joint `{}` comes after wrist joint `{}` on the chain: the actuated joints must place the wrist",
                chain.joints[chain.movable[*a]].name, chain.joints[chain.movable[*w]].name
            )));
        }
        let axis = Unit::try_new(instrument_axis_link, 1e-9)
            .ok_or_else(|| structure("robot.instrument_axis is the zero vector".into()))?;
        if !(instrument_length > 0.0) {
            return Err(RobotError::Invalid {
                path: chain.source.clone(),
                element: "link",
                name: chain.links.last().map_or(String::new(), |l| l.name.clone()),
                field: "instrument_length",
                value: instrument_length,
                requirement: "> 0",
            });
        }
        let wrist_joint = chain.movable[wrist_idx[0]];
        let arm = Self {
            chain,
            world_from_root,
            actuated: actuated_idx,
            wrist: wrist_idx,
            wrist_joint,
            instrument_axis_link: axis,
            instrument_length,
        };
        // Every wrist axis must pass through the wrist point (checked at q = 0).
        let q = vec![0.0; arm.chain.dof()];
        let mut pose = ArmPose::default();
        arm.pose(&q, &mut pose);
        let w = pose.frames[wrist_joint].translation.vector;
        for &d in &arm.wrist {
            let k = arm.chain.movable[d];
            let f = pose.frames[k];
            let a = f.rotation * arm.chain.joints[k].axis.into_inner();
            let r = w - f.translation.vector;
            let miss = (r - a * r.dot(&a)).norm();
            if miss > 1e-6 {
                return Err(structure(format!(
                    "wrist joint `{}` does not pass through the wrist point (misses it by {miss} m): not a spherical wrist",
                    arm.chain.joints[k].name
                )));
            }
        }
        Ok(arm)
    }

    /// Forward kinematics at configuration `q`, into `pose`.
    pub fn pose(&self, q: &[f64], pose: &mut ArmPose) {
        self.chain
            .poses(&self.world_from_root, q, &mut pose.links, &mut pose.frames);
        pose.wrist_world = Point3::from(pose.frames[self.wrist_joint].translation.vector);
        let last = pose.links[pose.links.len() - 1];
        pose.dir_world =
            Unit::new_normalize(last.rotation * self.instrument_axis_link.into_inner());
    }

    /// Wrist point and instrument direction (world) at configuration `q` (forward kinematics
    /// into `pose`).
    pub fn wrist_and_direction(
        &self,
        q: &[f64],
        pose: &mut ArmPose,
    ) -> (Point3<f64>, Unit<Vector3<f64>>) {
        self.pose(q, pose);
        (pose.wrist_world, pose.dir_world)
    }

    /// The wrist point's Jacobian columns for the actuated joints at `pose`:
    /// `J = [a_i × (w − o_i)]`, 3 × (number of actuated joints).
    pub fn actuated_jacobian(&self, pose: &ArmPose) -> Matrix3<f64> {
        let w = pose.wrist_world.coords;
        let mut j = Matrix3::zeros();
        for (c, &d) in self.actuated.iter().take(3).enumerate() {
            let k = self.chain.movable[d];
            let f = pose.frames[k];
            let a = f.rotation * self.chain.joints[k].axis.into_inner();
            j.set_column(c, &a.cross(&(w - f.translation.vector)));
        }
        j
    }

    /// World axis of movable joint `dof` at `pose`.
    pub fn joint_axis_world(&self, dof: usize, pose: &ArmPose) -> Vector3<f64> {
        let k = self.chain.movable[dof];
        pose.frames[k].rotation * self.chain.joints[k].axis.into_inner()
    }

    /// Generalized gravity torques on every movable joint (`q` order) at `pose`, N·m (see
    /// [`KinematicChain::gravity_torques`]).
    pub fn gravity_torques(&self, pose: &ArmPose, gravity_world: &Vector3<f64>, out: &mut [f64]) {
        self.chain
            .gravity_torques_at(&pose.links, &pose.frames, gravity_world, out);
    }

    /// A configuration with the wrist at `wrist_world` and the instrument along `dir_world`,
    /// by damped least squares from `q_init`. Fails (naming the targets) if it cannot reach them
    /// within 1 µm and 1 µrad.
    pub fn inverse_kinematics(
        &self,
        q_init: &[f64],
        wrist_world: &Point3<f64>,
        dir_world: &Unit<Vector3<f64>>,
    ) -> Result<Vec<f64>, RobotError> {
        let n = self.chain.dof();
        let mut q = q_init.to_vec();
        let mut scratch = ArmPose::default();
        let error = |q: &[f64], scratch: &mut ArmPose| -> DVector<f64> {
            let (w, d) = self.wrist_and_direction(q, scratch);
            let e_p = wrist_world - w;
            let e_d = d.cross(dir_world);
            DVector::from_iterator(6, e_p.iter().chain(e_d.iter()).copied())
        };
        for _ in 0..200 {
            let e = error(&q, &mut scratch);
            if e.rows(0, 3).norm() < 1e-7 && e.rows(3, 3).norm() < 1e-7 {
                return Ok(q);
            }
            let mut jac = DMatrix::zeros(6, n);
            for k in 0..n {
                let h = 1e-7;
                let mut qp = q.clone();
                qp[k] += h;
                let mut qm = q.clone();
                qm[k] -= h;
                let col = (error(&qm, &mut scratch) - error(&qp, &mut scratch)) / (2.0 * h);
                jac.set_column(k, &col);
            }
            let lambda = 1e-6;
            let jt = jac.transpose();
            let step = (&jt * &jac + DMatrix::identity(n, n) * lambda)
                .lu()
                .solve(&(&jt * &e))
                .unwrap_or_else(|| DVector::zeros(n));
            for (qk, s) in q.iter_mut().zip(step.iter()) {
                *qk += s.clamp(-0.3, 0.3);
            }
        }
        Err(RobotError::Structure {
            path: self.chain.source.clone(),
            message: format!(
                "cannot place the wrist at [{:.4}, {:.4}, {:.4}] m with the instrument along [{:.3}, {:.3}, {:.3}]: out of the arm's reach",
                wrist_world.x, wrist_world.y, wrist_world.z, dir_world.x, dir_world.y, dir_world.z
            ),
        })
    }
}
