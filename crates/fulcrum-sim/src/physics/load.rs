//! [`PhysicsRobot::load`]: the URDF into rapier, its joints matched to the chain's.

use super::{JointSlot, LoadOptions, PhysicsRobot, take_limits, v32};
use crate::robot::{KinematicChain, RobotError};
use rapier3d::prelude::*;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot, UrdfRobotHandles};
use std::path::Path;

impl PhysicsRobot {
    /// Loads `urdf` as a multibody whose root is fixed at `options.world_from_root` and matches
    /// its joints to `chain`.
    pub fn load(
        urdf: &Path,
        chain: &KinematicChain,
        options: &LoadOptions<'_>,
    ) -> Result<Self, RobotError> {
        let (robot, urdf_robot) = UrdfRobot::from_file(urdf, loader_options(options), None)
            .map_err(|e| RobotError::Parse {
                path: urdf.to_owned(),
                message: e.to_string(),
            })?;
        let joint_names: Vec<String> = robot
            .joints
            .iter()
            .map(|j| urdf_robot.joints[j.urdf_joint_index].name.clone())
            .collect();
        let link_names: Vec<String> = robot
            .links
            .iter()
            .map(|l| urdf_robot.links[l.urdf_link_index].name.clone())
            .collect();
        let mut world = new_world(options);
        let handles = robot.insert_using_multibody_joints(
            &mut world.bodies,
            &mut world.colliders,
            &mut world.multibody_joints,
            UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
        );
        let link_bodies = link_bodies(urdf, chain, &link_names, &handles)?;
        let slots = joint_slots(urdf, chain, &joint_names, &handles, link_bodies[0])?;
        let any_joint = slots
            .first()
            .map(|s| s.handle)
            .ok_or_else(|| structure(urdf, "the chain has no movable joint".into()))?;
        let mut robot = Self {
            world,
            trocar: None,
            slots,
            link_bodies,
            any_joint,
            limits: Vec::new(),
            every_limit: false,
        };
        // The multibody counts its fixed root as free until the first forward kinematics.
        robot.with_multibody(|mb, bodies| mb.forward_kinematics(bodies, true));
        robot.locate_dofs(urdf)?;
        robot.set_configuration(options.q0);
        robot.limits = robot.with_multibody(|mb, _| take_limits(mb));
        robot.arm_limits();
        let dofs: Vec<usize> = robot.slots.iter().map(|s| s.dof).collect();
        robot.with_multibody(|mb, _| {
            set_per_dof(mb.damping_mut().as_mut_slice(), &dofs, options.damping);
            set_per_dof(mb.frictions_mut().as_mut_slice(), &dofs, options.friction);
        });
        Ok(robot)
    }

    /// Sets each slot's `dof`: its index in the multibody's generalized coordinates (after the
    /// first forward kinematics).
    fn locate_dofs(&mut self, urdf: &Path) -> Result<(), RobotError> {
        for s in 0..self.slots.len() {
            let handle = self.slots[s].handle;
            let dof = self
                .world
                .multibody_joints
                .get(handle)
                .and_then(|(mb, link)| mb.link(link).map(|l| l.assembly_id()))
                .ok_or_else(|| structure(urdf, "multibody link vanished".into()))?;
            self.slots[s].dof = dof;
        }
        Ok(())
    }
}

/// A [`RobotError::Structure`] about `urdf`.
fn structure(urdf: &Path, message: String) -> RobotError {
    RobotError::Structure {
        path: urdf.to_owned(),
        message,
    }
}

/// How rapier3d-urdf loads the robot for [`PhysicsRobot::load`].
fn loader_options(options: &LoadOptions<'_>) -> UrdfLoaderOptions {
    UrdfLoaderOptions {
        // Masses from the URDF inertials; no collision shapes (nothing here collides) keeps
        // the step cheap.
        create_colliders_from_collision_shapes: false,
        create_colliders_from_visual_shapes: false,
        apply_imported_mass_props: true,
        make_roots_fixed: true,
        // rapier put a body to sleep mid-oscillation in a probe: nothing here may sleep.
        rigid_body_blueprint: RigidBodyBuilder::dynamic().can_sleep(false),
        shift: options.world_from_root.cast::<f32>().into(),
        ..UrdfLoaderOptions::default()
    }
}

/// An empty world with the robot's gravity and time step.
fn new_world(options: &LoadOptions<'_>) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = v32(&options.gravity_world);
    world.integration_parameters.dt = options.dt as f32;
    // One solver iteration: an explicit body-wall spring is stable there (ARCHITECTURE.md), and
    // the step costs a third of the default's.
    world.integration_parameters.num_solver_iterations = 1;
    // Nothing here has CCD enabled: skip the CCD pass (its per-step activity checks).
    world.integration_parameters.max_ccd_substeps = 0;
    world
}

/// The rigid body of each chain link (`chain.links` order).
fn link_bodies(
    urdf: &Path,
    chain: &KinematicChain,
    link_names: &[String],
    handles: &UrdfRobotHandles<Option<MultibodyJointHandle>>,
) -> Result<Vec<RigidBodyHandle>, RobotError> {
    chain
        .links
        .iter()
        .map(|l| {
            link_names
                .iter()
                .position(|n| *n == l.name)
                .map(|i| handles.links[i].body)
                .ok_or_else(|| {
                    structure(
                        urdf,
                        format!("link `{}` was not loaded by rapier3d-urdf", l.name),
                    )
                })
        })
        .collect::<Result<Vec<_>, _>>()
}

/// The chain's movable joints as rapier3d-urdf loaded them (`dof` still 0).
fn joint_slots(
    urdf: &Path,
    chain: &KinematicChain,
    joint_names: &[String],
    handles: &UrdfRobotHandles<Option<MultibodyJointHandle>>,
    root_body: RigidBodyHandle,
) -> Result<Vec<JointSlot>, RobotError> {
    let mut slots = Vec::new();
    for &k in &chain.movable {
        let name = &chain.joints[k].name;
        let i = joint_names.iter().position(|n| n == name).ok_or_else(|| {
            structure(
                urdf,
                format!("joint `{name}` was not loaded by rapier3d-urdf"),
            )
        })?;
        let h = &handles.joints[i];
        let handle = h.joint.ok_or_else(|| {
            structure(
                urdf,
                format!("joint `{name}` could not be a multibody joint"),
            )
        })?;
        slots.push(JointSlot {
            handle,
            child: h.link2,
            parent: h.link1,
            dof: 0,
            parent_fixed: h.link1 == root_body,
        });
    }
    Ok(slots)
}

/// Zeroes `out` and sets `values[i]` at `dofs[i]` (a per-DoF damping or friction).
fn set_per_dof(out: &mut [Real], dofs: &[usize], values: &[f64]) {
    out.fill(0.0);
    for (&dof, &c) in dofs.iter().zip(values) {
        out[dof] = c as f32;
    }
}
