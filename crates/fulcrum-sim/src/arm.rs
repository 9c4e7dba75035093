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

/// Scratch buffers for forward kinematics without allocation in the loop.
#[derive(Debug, Clone, Default)]
pub struct FkScratch {
    pub(crate) links: Vec<Isometry3<f64>>,
    pub(crate) frames: Vec<Isometry3<f64>>,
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
        let mut scratch = FkScratch::default();
        arm.chain.poses(
            &arm.world_from_root,
            &q,
            &mut scratch.links,
            &mut scratch.frames,
        );
        let w = scratch.frames[wrist_joint].translation.vector;
        for &d in &arm.wrist {
            let k = arm.chain.movable[d];
            let f = scratch.frames[k];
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

    /// Wrist point and instrument direction (world) at configuration `q`.
    pub fn wrist_and_direction(
        &self,
        q: &[f64],
        scratch: &mut FkScratch,
    ) -> (Point3<f64>, Unit<Vector3<f64>>) {
        self.chain.poses(
            &self.world_from_root,
            q,
            &mut scratch.links,
            &mut scratch.frames,
        );
        let w = Point3::from(scratch.frames[self.wrist_joint].translation.vector);
        let last = scratch.links[scratch.links.len() - 1];
        (
            w,
            Unit::new_normalize(last.rotation * self.instrument_axis_link.into_inner()),
        )
    }

    /// World rotation axes of every movable joint at the last [`Arm::wrist_and_direction`] call
    /// (`q` order), and the wrist point's Jacobian columns for the actuated joints:
    /// `J = [a_i × (w − o_i)]`, 3 × (number of actuated joints).
    pub fn actuated_jacobian(&self, scratch: &FkScratch) -> Matrix3<f64> {
        let w = scratch.frames[self.wrist_joint].translation.vector;
        let mut j = Matrix3::zeros();
        for (c, &d) in self.actuated.iter().take(3).enumerate() {
            let k = self.chain.movable[d];
            let f = scratch.frames[k];
            let a = f.rotation * self.chain.joints[k].axis.into_inner();
            j.set_column(c, &a.cross(&(w - f.translation.vector)));
        }
        j
    }

    /// World axis of movable joint `dof` at the last forward kinematics.
    pub fn joint_axis_world(&self, dof: usize, scratch: &FkScratch) -> Vector3<f64> {
        let k = self.chain.movable[dof];
        scratch.frames[k].rotation * self.chain.joints[k].axis.into_inner()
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
        let mut scratch = FkScratch::default();
        let error = |q: &[f64], scratch: &mut FkScratch| -> DVector<f64> {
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
                "cannot place the wrist at {wrist_world:?} with the instrument along {:?}: out of the arm's reach",
                dir_world.into_inner()
            ),
        })
    }
}
