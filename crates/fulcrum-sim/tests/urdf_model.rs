//! The controller's model of the robot (our chain from the URDF) and rapier's multibody from the
//! same URDF agree on every link pose, and gravity torques match finite differences of the
//! potential energy.

use fulcrum_sim::physics::{LoadOptions, PhysicsRobot};
use fulcrum_sim::robot::{KinematicChain, read_urdf};
use nalgebra::{Isometry3, Vector3};
use std::path::PathBuf;

fn urdf() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../urdf/achilles.urdf")
}

fn chain() -> KinematicChain {
    let path = urdf();
    let robot = read_urdf(&path).expect("reads");
    KinematicChain::from_urdf(&robot, &path, "instrument").expect("chain")
}

/// The arm loaded 0.45 m behind the origin at `q0`, at rest.
fn load(
    c: &KinematicChain,
    q0: &[f64],
    damping: &[f64],
    friction: &[f64],
    dt: f64,
    gravity_world: Vector3<f64>,
) -> PhysicsRobot {
    let options = LoadOptions {
        world_from_root: Isometry3::translation(-0.45, 0.0, 0.0),
        q0,
        damping,
        friction,
        dt,
        gravity_world,
    };
    PhysicsRobot::load(&urdf(), c, &options).expect("loads")
}

#[test]
fn chain_has_the_arms_joints_in_order() {
    let c = chain();
    let names: Vec<&str> = c
        .movable
        .iter()
        .map(|&k| c.joints[k].name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "j_yaw",
            "j_shoulder",
            "j_elbow",
            "w_roll_x",
            "w_pitch_y",
            "w_spin"
        ]
    );
    assert_eq!(c.links.first().map(|l| l.name.as_str()), Some("base"));
}

#[test]
fn our_forward_kinematics_matches_rapier() {
    let c = chain();
    let world_from_root = Isometry3::translation(-0.45, 0.0, 0.0);
    let configs = [
        [0.0; 6],
        [0.3, -0.4, 1.2, 0.2, -0.3, 0.5],
        [-0.8, 0.9, -1.5, -0.6, 0.7, -2.0],
    ];
    for q in configs {
        let robot = PhysicsRobot::load(
            &urdf(),
            &c,
            &LoadOptions {
                world_from_root,
                q0: &q,
                damping: &[0.0; 6],
                friction: &[0.0; 6],
                dt: 1e-3,
                gravity_world: Vector3::new(0.0, 0.0, -9.81),
            },
        )
        .expect("loads");
        let read = robot.joint_positions();
        for (a, b) in read.iter().zip(&q) {
            // f32 joint coordinates.
            assert!((a - b).abs() < 1e-6, "joint reads {a}, set {b}");
        }
        let mut links = Vec::new();
        let mut frames = Vec::new();
        c.poses(&world_from_root, &q, &mut links, &mut frames);
        for (k, ours) in links.iter().enumerate() {
            let theirs = robot.link_pose(k);
            let dp = (ours.translation.vector - theirs.translation.vector).norm();
            let dr = ours.rotation.angle_to(&theirs.rotation);
            // f32 physics: positions to ~1e-6 m over a 1 m chain, rotations to ~1e-6 rad.
            assert!(
                dp < 1e-5 && dr < 1e-5,
                "{q:?} link {}: Δp {dp}, Δθ {dr}",
                c.links[k].name
            );
        }
    }
}

#[test]
fn gravity_torques_are_the_gradient_of_potential_energy() {
    let c = chain();
    let root = Isometry3::translation(-0.45, 0.0, 0.0);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let q = [0.3, -0.4, 1.2, 0.2, -0.3, 0.5];
    let potential = |q: &[f64]| -> f64 {
        let mut links = Vec::new();
        let mut frames = Vec::new();
        c.poses(&root, q, &mut links, &mut frames);
        c.links
            .iter()
            .zip(&links)
            .map(|(l, pose)| -l.mass * g.dot(&(pose * l.com_link).coords))
            .sum()
    };
    let mut tau = [0.0; 6];
    c.gravity_torques(&root, &q, &g, &mut Vec::new(), &mut Vec::new(), &mut tau);
    for k in 0..6 {
        let h = 1e-6;
        let mut qp = q;
        let mut qm = q;
        qp[k] += h;
        qm[k] -= h;
        // Q = −∂V/∂q; central differences are exact to O(h²) ≈ 1e-12 here.
        let fd = -(potential(&qp) - potential(&qm)) / (2.0 * h);
        assert!((tau[k] - fd).abs() < 1e-6, "joint {k}: {} vs {fd}", tau[k]);
    }
}

#[test]
fn gravity_compensation_through_joint_torques_holds_the_robot_still_in_rapier() {
    let c = chain();
    let root = Isometry3::translation(-0.45, 0.0, 0.0);
    let g = Vector3::new(0.0, 0.0, -9.81);
    let q0 = [0.2, -0.5, 1.3, 0.3, -0.2, 0.1];
    let mut robot = PhysicsRobot::load(
        &urdf(),
        &c,
        &LoadOptions {
            world_from_root: root,
            q0: &q0,
            damping: &[0.0; 6],
            friction: &[0.0; 6],
            dt: 1e-3,
            gravity_world: g,
        },
    )
    .expect("loads");
    let mut q = [0.0; 6];
    let mut tau = [0.0; 6];
    let mut links = Vec::new();
    let mut frames = Vec::new();
    for _ in 0..1000 {
        robot.read_joint_positions(&mut q);
        c.gravity_torques(&root, &q, &g, &mut Vec::new(), &mut Vec::new(), &mut tau);
        c.poses(&root, &q, &mut links, &mut frames);
        robot.clear_forces();
        for (j, &k) in c.movable.iter().enumerate() {
            let axis = frames[k].rotation * c.joints[k].axis.into_inner();
            robot.apply_joint_torque(j, &axis, -tau[j]);
        }
        robot.step();
    }
    robot.read_joint_positions(&mut q);
    // The roll about the shaft (w_spin, last) has 3e-7 kg·m² of inertia about the shaft:
    // rounding-level coupling torques spin it slowly (≈ 0.01 rad/s), and it does not move the
    // instrument's axis. The five joints that place the axis must hold.
    let drift = q[..5]
        .iter()
        .zip(&q0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Without compensation the arm falls by radians in 1 s; with it only f32 rounding and the
    // one-step lag of the torques remain.
    assert!(drift < 1e-3, "drift {drift} rad: {q:?}");
    let mut q_free = q0;
    q_free[5] = 0.0;
    c.poses(&root, &q_free, &mut links, &mut frames);
    let axis_start = links[links.len() - 1].rotation * Vector3::new(0.0, 0.0, -1.0);
    let axis_end = robot.link_pose(c.links.len() - 1).rotation * Vector3::new(0.0, 0.0, -1.0);
    assert!(
        axis_start.angle(&axis_end) < 1e-3,
        "axis moved {}",
        axis_start.angle(&axis_end)
    );
}

#[test]
fn dry_joint_friction_holds_below_its_limit_and_slips_above() {
    // The wrist pitch joint (index 4) with 0.01 N·m of dry friction, no gravity: a torque of
    // 0.005 N·m must not move it, 0.02 N·m must.
    let c = chain();
    let root = Isometry3::translation(-0.45, 0.0, 0.0);
    let mut friction = [0.0; 6];
    friction[4] = 0.01;
    let moved = |torque: f64| {
        let mut robot = load(&c, &[0.0; 6], &[0.0; 6], &friction, 1e-3, Vector3::zeros());
        let mut links = Vec::new();
        let mut frames = Vec::new();
        c.poses(&root, &[0.0; 6], &mut links, &mut frames);
        let k = c.movable[4];
        let axis = frames[k].rotation * c.joints[k].axis.into_inner();
        for _ in 0..200 {
            robot.clear_forces();
            robot.apply_joint_torque(4, &axis, torque);
            robot.step();
        }
        robot.joint_positions()[4].abs()
    };
    assert!(moved(0.005) < 1e-6, "held: {}", moved(0.005));
    assert!(moved(0.02) > 1e-3, "slipped: {}", moved(0.02));
}

#[test]
fn a_joint_pushed_past_its_limit_is_stopped_there_and_limits_are_armed_only_near_them() {
    // The wrist roll (index 3, limits ±1.5 rad) pushed with 0.05 N·m, no gravity, no damping:
    // free, it would turn by ½·(τ/I)·t² ≫ 1.5 rad in 1 s. The limit is handed to rapier only
    // near it (PhysicsRobot::step): at rest mid-range none of the URDF's five limits is armed,
    // against the limit the roll's is, and it holds the joint there.
    let c = chain();
    let root = Isometry3::translation(-0.45, 0.0, 0.0);
    let mut robot = load(&c, &[0.0; 6], &[0.0; 6], &[0.0; 6], 1e-3, Vector3::zeros());
    robot.step();
    assert_eq!(robot.armed_limits(), (0, 5));
    let mut links = Vec::new();
    let mut frames = Vec::new();
    let mut most = 0.0f64;
    for _ in 0..1000 {
        let q = robot.joint_positions();
        c.poses(&root, &q, &mut links, &mut frames);
        let k = c.movable[3];
        let axis = frames[k].rotation * c.joints[k].axis.into_inner();
        robot.clear_forces();
        robot.apply_joint_torque(3, &axis, 0.05);
        robot.step();
        most = most.max(robot.joint_positions()[3]);
    }
    let q = robot.joint_positions()[3];
    assert_eq!(robot.armed_limits(), (1, 5));
    // rapier's limit is soft (an error-reduction bias): it overshoots by what one step's
    // velocity carries and pulls back; 0.05 rad bounds both.
    assert!((q - 1.5).abs() < 0.05, "held at {q}");
    assert!(most < 1.55, "overshot to {most}");
}

#[test]
fn arming_limits_only_near_them_changes_no_bit() {
    // Two robots driven alike, one with every limit handed to rapier on every step (as rapier
    // does by itself), one with them armed only near them: the roll pushed into its limit, held
    // there and pulled back through the range, under gravity with the URDF's damping and
    // friction. Every joint angle equal bit for bit on every step.
    let c = chain();
    let root = Isometry3::translation(-0.45, 0.0, 0.0);
    let damping: Vec<f64> = c.movable.iter().map(|&k| c.joints[k].damping).collect();
    let friction: Vec<f64> = c.movable.iter().map(|&k| c.joints[k].friction).collect();
    let q0 = [0.2, -0.5, 1.3, 1.4, -0.2, 0.1];
    let g = Vector3::new(0.0, 0.0, -9.81);
    let (mut near, mut every) = (
        load(&c, &q0, &damping, &friction, 5e-4, g),
        load(&c, &q0, &damping, &friction, 5e-4, g),
    );
    every.arm_every_limit(true);
    let mut links = Vec::new();
    let mut frames = Vec::new();
    let mut armed_near = 0;
    for step in 0..2000 {
        let torque = if step < 800 { 0.05 } else { -0.05 };
        let q = near.joint_positions();
        c.poses(&root, &q, &mut links, &mut frames);
        let k = c.movable[3];
        let axis = frames[k].rotation * c.joints[k].axis.into_inner();
        for robot in [&mut near, &mut every] {
            robot.clear_forces();
            robot.apply_joint_torque(3, &axis, torque);
            robot.step();
        }
        let (a, b) = (near.joint_positions(), every.joint_positions());
        let same = a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits());
        assert!(same, "step {step}: {a:?} vs {b:?}");
        armed_near += near.armed_limits().0;
        assert_eq!(every.armed_limits(), (5, 5));
    }
    // The roll's limit was armed while it was pushed against it, and not all the way.
    assert!(armed_near > 100 && armed_near < 2000, "{armed_near}");
}
