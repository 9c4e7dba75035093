//! The robot in rapier3d: a reduced-coordinate multibody loaded from the URDF with rapier3d-urdf.
//!
//! rapier runs in f32 (rapier3d-urdf exists only for that build); everything crossing this module's
//! boundary is f64 nalgebra. Facts about rapier 0.36 this relies on (ARCHITECTURE.md): the loader
//! starts at q = 0 and ignores `<dynamics>`, so the start pose, damping and friction are set
//! here; a joint torque is an equal and opposite torque pair on the child and parent bodies; user
//! forces persist across steps and are reset every step.

use crate::body_wall::ImplicitLateral;
use nalgebra::{Isometry3, Point3, Vector3};
use rapier3d::prelude::*;

mod load;

fn v32(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x as f32, v.y as f32, v.z as f32)
}

fn v64(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

/// One movable joint of the chain, located in rapier.
#[derive(Debug, Clone, Copy)]
struct JointSlot {
    handle: MultibodyJointHandle,
    child: RigidBodyHandle,
    parent: RigidBodyHandle,
    /// Index of this joint's degree of freedom in the multibody's generalized coordinates.
    dof: usize,
    /// The parent is the fixed root: no reaction torque to apply.
    parent_fixed: bool,
}

/// The trocar: a kinematic body at the incision, tied to the instrument by a line–point joint
/// that carries the body wall's linear lateral spring-damper implicitly. The joint's first frame
/// is fixed on the shaft (at the wrist point, x along the instrument axis), its second at the
/// incision on the trocar body: rapier measures the joint's error in the first frame, so its x
/// (free) slides along the shaft and its y and z (sprung) are the wall's lateral deflection
/// whatever the insertion, with no re-anchoring. The joint changes only when the spring does (a
/// nonlinear model's tangent, an anisotropic one's axis, the shaft leaving the body); a moving
/// incision moves only the trocar body.
#[derive(Debug, Clone, Copy)]
struct Trocar {
    body: RigidBodyHandle,
    joint: ImpulseJointHandle,
    link: usize,
    /// The shaft frame on the instrument link: the wrist point, x along the instrument axis.
    shaft_link: Isometry3<f64>,
    /// What the joint holds now: the y axis's spring and damper, the z axis's, and the
    /// rotation of the shaft frame about x that puts y along an anisotropic wall's stiff axis
    /// (`None` before the first update).
    spring: Option<([f32; 4], Option<nalgebra::UnitQuaternion<f64>>)>,
}

/// A joint limit from the URDF. rapier builds a limit constraint for every limited axis of a
/// multibody on every step (with a solve against the multibody's mass matrix each) although it
/// acts only once the joint is beyond the limit: inside, its impulse bounds are [0, 0]. So the
/// limit is handed to rapier only while the joint is beyond it or within `2·|q̇|·dt` of it
/// ([`PhysicsRobot::step`]). An inert constraint's impulse is exactly zero, so the numbers are
/// the same bit for bit (`tests/urdf_model.rs` drives the arm into a limit and back beside one
/// with every limit always armed).
#[derive(Debug, Clone, Copy)]
struct Limit {
    /// The link of the multibody whose joint is limited.
    link: usize,
    /// The limited axis (its bit in the joint's masks and its index in its coordinates).
    axis: JointAxesMask,
    index: usize,
    /// Its degree of freedom in the multibody's generalized velocity.
    dof: usize,
    min: Real,
    max: Real,
    /// Handed to rapier for the coming step.
    armed: bool,
}

/// How [`PhysicsRobot::load`] sets the robot up. Per-joint slices are in chain order.
#[derive(Debug, Clone, Copy)]
pub struct LoadOptions<'a> {
    /// Pose of the URDF root in the world.
    pub world_from_root: Isometry3<f64>,
    /// Start configuration, rad.
    pub q0: &'a [f64],
    /// Viscous damping, N·m·s/rad.
    pub damping: &'a [f64],
    /// Dry friction, N·m: the largest torque friction can produce (rapier's per-DoF
    /// `frictions`, MuJoCo's `frictionloss`).
    pub friction: &'a [f64],
    /// Physics time step, s.
    pub dt: f64,
    /// Gravity, m/s².
    pub gravity_world: Vector3<f64>,
}

/// The robot simulated by rapier.
pub struct PhysicsRobot {
    world: PhysicsWorld,
    trocar: Option<Trocar>,
    slots: Vec<JointSlot>,
    /// Rigid body of each chain link (`KinematicChain::links` order).
    link_bodies: Vec<RigidBodyHandle>,
    /// Multibody handle used to reach the multibody.
    any_joint: MultibodyJointHandle,
    /// The URDF's joint limits, armed in rapier only near them.
    limits: Vec<Limit>,
    /// Every limit armed on every step (as rapier does by itself), for checks.
    every_limit: bool,
}

/// A rotation taking x to `axis` (about z by π when `axis` is −x).
fn x_along(axis: &nalgebra::Unit<Vector3<f64>>) -> nalgebra::UnitQuaternion<f64> {
    nalgebra::UnitQuaternion::rotation_between(&Vector3::x(), axis).unwrap_or_else(|| {
        nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

/// The trocar joint's lateral spring and damper on one lateral axis. A force-based motor with
/// zero stiffness *and* zero damping has zero compliance in rapier — a rigid velocity lock that
/// would drag the shaft along with the incision — so a spring of nothing delivers no force (max
/// force 0) instead.
fn set_spring(joint: &mut GenericJoint, axis: JointAxis, stiffness: f64, damping: f64) {
    let (k, c) = (stiffness as f32, damping as f32);
    let max_force = if k > 0.0 || c > 0.0 { f32::MAX } else { 0.0 };
    joint.set_motor_position(axis, 0.0, k, c);
    joint.set_motor_max_force(axis, max_force);
}

/// Takes every joint limit out of the multibody (they are armed by [`PhysicsRobot::step`]).
fn take_limits(mb: &mut Multibody) -> Vec<Limit> {
    let mut out = Vec::new();
    for (id, link) in mb.links_mut().enumerate() {
        let assembly_id = link.assembly_id();
        let data = &mut link.joint.data;
        let mut free_dof = 0;
        for index in 0..SPATIAL_DIM {
            let axis = JointAxesMask::from_bits_truncate(1 << index);
            if data.locked_axes.contains(axis) {
                continue;
            }
            if data.limit_axes.contains(axis) {
                out.push(Limit {
                    link: id,
                    axis,
                    index,
                    dof: assembly_id + free_dof,
                    min: data.limits[index].min,
                    max: data.limits[index].max,
                    armed: false,
                });
                data.limit_axes.remove(axis);
            }
            free_dof += 1;
        }
    }
    out
}

impl PhysicsRobot {
    fn with_multibody<R>(&mut self, f: impl FnOnce(&mut Multibody, &mut RigidBodySet) -> R) -> R {
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.any_joint)
            .unwrap_or_else(|| unreachable!("the robot's multibody exists while the robot does"));
        f(mb, &mut self.world.bodies)
    }

    /// Sets the joint angles (chain order) with zero velocity.
    pub fn set_configuration(&mut self, q: &[f64]) {
        let current = self.joint_positions();
        let slots = self.slots.clone();
        self.with_multibody(|mb, bodies| {
            for (s, (&target, now)) in slots.iter().zip(q.iter().zip(current)) {
                let link = mb.links().position(|l| l.rigid_body_handle() == s.child);
                if let Some(link) = link.and_then(|i| mb.link_mut(i)) {
                    link.joint.apply_displacement(&[(target - now) as f32]);
                }
            }
            mb.generalized_velocity_mut().fill(0.0);
            mb.forward_kinematics(bodies, true);
            mb.update_rigid_bodies(bodies, true);
        });
    }

    /// Joint angles, rad (chain order).
    pub fn joint_positions(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.slots.len()];
        self.read_joint_positions(&mut out);
        out
    }

    /// Joint angles into `out` (chain order), rad.
    pub fn read_joint_positions(&self, out: &mut [f64]) {
        for (o, s) in out.iter_mut().zip(&self.slots) {
            *o = self
                .world
                .multibody_joints
                .get(s.handle)
                .and_then(|(mb, link)| mb.link(link))
                .map_or(f64::NAN, |l| l.joint().coords()[3] as f64);
        }
    }

    /// Joint velocities into `out` (chain order), rad/s.
    pub fn read_joint_velocities(&self, out: &mut [f64]) {
        let Some((mb, _)) = self.world.multibody_joints.get(self.any_joint) else {
            return;
        };
        let v = mb.generalized_velocity();
        for (o, s) in out.iter_mut().zip(&self.slots) {
            *o = v[s.dof] as f64;
        }
    }

    /// Clears every user force and torque (they persist across steps in rapier).
    pub fn clear_forces(&mut self) {
        for (_, b) in self.world.bodies.iter_mut() {
            b.reset_forces(false);
            b.reset_torques(false);
        }
    }

    /// Applies torque `tau` (N·m) on movable joint `j` (chain order) about its axis `axis_world`:
    /// `+tau` on the child link, `−tau` on the parent.
    pub fn apply_joint_torque(&mut self, j: usize, axis_world: &Vector3<f64>, tau: f64) {
        let s = self.slots[j];
        let t = v32(&(axis_world * tau));
        if let Some(b) = self.world.bodies.get_mut(s.child) {
            b.add_torque(t, true);
        }
        if !s.parent_fixed
            && let Some(b) = self.world.bodies.get_mut(s.parent)
        {
            b.add_torque(-t, true);
        }
    }

    /// Applies a force (N, world) at a point (m, world) of chain link `link`.
    pub fn apply_force_at_point(
        &mut self,
        link: usize,
        force_world: &Vector3<f64>,
        point_world: &Point3<f64>,
    ) {
        if let Some(b) = self.world.bodies.get_mut(self.link_bodies[link]) {
            b.add_force_at_point(v32(force_world), v32(&point_world.coords), true);
        }
    }

    /// Applies a torque (N·m, world) on chain link `link`.
    pub fn apply_torque(&mut self, link: usize, torque_world: &Vector3<f64>) {
        if let Some(b) = self.world.bodies.get_mut(self.link_bodies[link]) {
            b.add_torque(v32(torque_world), true);
        }
    }

    /// World pose of chain link `link`.
    pub fn link_pose(&self, link: usize) -> Isometry3<f64> {
        self.world
            .bodies
            .get(self.link_bodies[link])
            .map_or(Isometry3::identity(), |b| {
                nalgebra::Isometry3::<f32>::from(*b.position()).cast::<f64>()
            })
    }

    /// Velocity (m/s, world) of the material point of chain link `link` now at `point_world`,
    /// and the link's angular velocity (rad/s, world).
    pub fn link_velocity_at(
        &self,
        link: usize,
        point_world: &Point3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        self.world.bodies.get(self.link_bodies[link]).map_or(
            (Vector3::zeros(), Vector3::zeros()),
            |b| {
                (
                    v64(b.velocity_at_point(v32(&point_world.coords))),
                    v64(b.angvel()),
                )
            },
        )
    }

    /// Kinetic energy of every link, J.
    pub fn kinetic_energy(&self) -> f64 {
        self.link_bodies
            .iter()
            .filter_map(|h| self.world.bodies.get(*h))
            .map(|b| b.kinetic_energy() as f64)
            .sum()
    }

    /// Gravitational potential energy of every link relative to z = 0, J.
    pub fn potential_energy(&self) -> f64 {
        let g = v64(self.world.gravity);
        self.link_bodies
            .iter()
            .filter_map(|h| self.world.bodies.get(*h))
            .map(|b| -(b.mass() as f64) * g.dot(&v64(b.center_of_mass())))
            .sum()
    }

    /// Adds the trocar at `incision_world`, holding chain link `link` (the instrument) by the
    /// line through `point_link` along `axis_link` (the instrument axis, in the link's frame),
    /// with no spring until [`PhysicsRobot::update_trocar`] gives it one: a lateral spring-damper
    /// that rapier's solver integrates implicitly (force-based motors on the joint's two lateral
    /// axes). Explicit springs held over a step inject energy once the wall is stiff (a 10 kN/m
    /// wall more than tripled the energy of a passive system at one substep); the soft joint does
    /// not.
    pub fn add_trocar(
        &mut self,
        incision_world: &Point3<f64>,
        link: usize,
        point_link: &Point3<f64>,
        axis_link: &nalgebra::Unit<Vector3<f64>>,
    ) {
        let body = self.world.bodies.insert(
            RigidBodyBuilder::kinematic_position_based()
                .can_sleep(false)
                .translation(v32(&incision_world.coords)),
        );
        let shaft_link = Isometry3::from_parts(point_link.coords.into(), x_along(axis_link));
        let mut joint = GenericJointBuilder::new(JointAxesMask::empty()).build();
        for axis in [JointAxis::LinY, JointAxis::LinZ] {
            joint.set_motor_model(axis, MotorModel::ForceBased);
            set_spring(&mut joint, axis, 0.0, 0.0);
        }
        joint.set_local_frame1(shaft_link.cast::<f32>().into());
        joint.set_local_frame2(Isometry3::<f32>::identity().into());
        let handle = self
            .world
            .impulse_joints
            .insert(self.link_bodies[link], body, joint, true);
        self.trocar = Some(Trocar {
            body,
            joint: handle,
            link,
            shaft_link,
            spring: None,
        });
    }

    /// The trocar for the coming step: it moves to `incision_next_world` over the step (a
    /// fixed incision does not move it), and its lateral spring is `spring` (an anisotropic one
    /// with the joint's y axis along its stiff axis, ⟂ to the shaft's direction `dir_world`).
    /// rapier's joint is touched only when the spring changes (each touch costs it the joint
    /// graph's re-assembly).
    pub fn update_trocar(
        &mut self,
        incision_next_world: &Point3<f64>,
        dir_world: &nalgebra::Unit<Vector3<f64>>,
        spring: &ImplicitLateral,
    ) {
        let Some(t) = self.trocar else { return };
        let next = v32(&incision_next_world.coords);
        if self
            .world
            .bodies
            .get(t.body)
            .is_some_and(|b| b.translation() != next)
            && let Some(b) = self.world.bodies.get_mut(t.body)
        {
            b.set_next_kinematic_translation(next);
        }
        let stiff = spring
            .stiff_axis
            .and_then(|a| a.in_plane(dir_world).map(|y| (y, a.ratio)));
        // The stiff axis in the shaft frame: a rotation about its x.
        let roll = stiff.map(|(y_world, _)| {
            let instrument = self.link_pose(t.link);
            let y = (instrument * t.shaft_link).rotation.inverse() * y_world.into_inner();
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), y.z.atan2(y.y))
        });
        let ratio = stiff.map_or(1.0, |(_, r)| r);
        let (k, c) = (spring.stiffness, spring.damping);
        let values = [k * ratio, c * ratio, k, c].map(|v| v as f32);
        if t.spring == Some((values, roll)) {
            return;
        }
        if let Some(j) = self.world.impulse_joints.get_mut(t.joint, true) {
            if roll.is_some() || t.spring.is_some_and(|(_, r)| r.is_some()) {
                let frame = t.shaft_link * roll.unwrap_or_else(nalgebra::UnitQuaternion::identity);
                j.data.set_local_frame1(frame.cast::<f32>().into());
            }
            set_spring(&mut j.data, JointAxis::LinY, k * ratio, c * ratio);
            set_spring(&mut j.data, JointAxis::LinZ, k, c);
        }
        if let Some(tr) = self.trocar.as_mut() {
            tr.spring = Some((values, roll));
        }
    }

    /// World poses of the trocar joint's two frames as rapier holds them (diagnostics): the
    /// one at the incision on the trocar body, and the one on the shaft (at the wrist point, x
    /// along the instrument).
    pub fn trocar_frames_world(&self) -> Option<(Isometry3<f64>, Isometry3<f64>)> {
        let t = self.trocar?;
        let j = self.world.impulse_joints.get(t.joint)?;
        let shaft = self.world.bodies.get(self.link_bodies[t.link])?;
        let trocar = self.world.bodies.get(t.body)?;
        let on_shaft = nalgebra::Isometry3::<f32>::from(*shaft.position() * j.data.local_frame1);
        let at_incision =
            nalgebra::Isometry3::<f32>::from(*trocar.position() * j.data.local_frame2);
        Some((at_incision.cast(), on_shaft.cast()))
    }

    /// Advances the physics by one step of `dt` (as given at load time).
    pub fn step(&mut self) {
        self.arm_limits();
        self.world.step();
    }

    /// Hands rapier the joint limits the coming step can reach (see [`Limit`]).
    fn arm_limits(&mut self) {
        if self.limits.is_empty() {
            return;
        }
        let dt = self.world.integration_parameters.dt;
        let every = self.every_limit;
        let mut limits = std::mem::take(&mut self.limits);
        self.with_multibody(|mb, _| {
            for l in &mut limits {
                let Some(q) = mb.link(l.link).map(|link| link.joint().coords()[l.index]) else {
                    continue;
                };
                let reach = 2.0 * mb.generalized_velocity()[l.dof].abs() * dt;
                // Written so that a NaN coordinate arms the limit (rapier then sees what it
                // would have seen).
                let armed = every || !(q > l.min + reach && q < l.max - reach);
                if armed != l.armed
                    && let Some(link) = mb.link_mut(l.link)
                {
                    link.joint.data.limit_axes.set(l.axis, armed);
                    l.armed = armed;
                }
            }
        });
        self.limits = limits;
    }

    /// Hands rapier every joint limit on every step (`true`), as it would be without
    /// [`PhysicsRobot::step`]'s arming near them, or only near them (`false`, the default): for
    /// the check that both give the same numbers.
    pub fn arm_every_limit(&mut self, every: bool) {
        self.every_limit = every;
    }

    /// How many joint limits the last step handed to rapier, of how many the URDF sets.
    pub fn armed_limits(&self) -> (usize, usize) {
        (
            self.limits.iter().filter(|l| l.armed).count(),
            self.limits.len(),
        )
    }
}
