//! The virtual wall in the loop, against a hand computation; the live hand on loopback.

use fulcrum_sim::agent::{HandAgent as _, Impedance, LiveHand, Perception, StopReason};
use fulcrum_sim::arm::ArmPose;
use fulcrum_sim::range::{NonNegative, Timeout};
use fulcrum_sim::scene::{AgentSection, LiveSection, Scene};
use fulcrum_sim::world::World;
use nalgebra::{Matrix3, Point3, Vector3};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::Duration;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

#[test]
fn wall_force_lever_and_joint_torques_match_a_hand_computation() {
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads");
    // The wall alone: no hand, no damping, no gravity compensation, noiseless sensors; the
    // wrist placed so that the tilted instrument's tip is ≈ 4.9 mm inside the wall.
    scene.agent = None;
    scene.controller.damping = NonNegative::of(0.0);
    scene.controller.gravity_compensation = false;
    scene.sensors.wrist_noise_std_deg = NonNegative::of(0.0);
    scene.start.wrist_world = Some([0.0, -0.1, 0.3]);
    let mut world = World::new(&scene, &path).expect("world");
    let r1 = world.step();
    assert_eq!(
        r1.torques, [0.0; 3],
        "no tip estimate before the first sample"
    );
    // The state the controller of step 2 sees.
    let bank = world.estimators();
    let tip = bank
        .tip(bank.tip_selector("ekf+refined").expect("label"))
        .expect("tip");
    let fulcrum = bank
        .output("ekf+refined")
        .expect("label")
        .fulcrum_world
        .expect("f");
    let q = world.measured_joint_positions().to_vec();
    let arm = world.arm().clone();
    let r2 = world.step();
    let wall = r2.wall.expect("wall");

    // Wall: 2000 N/m along +z at the estimated depth below z = −0.075.
    let depth = -0.075 - tip.z;
    assert!(depth > 0.004 && depth < 0.006, "{depth}");
    assert!((wall.estimated_penetration.expect("depth") - depth).abs() < 1e-12);
    let f_tip = Vector3::new(0.0, 0.0, 2000.0 * depth);
    assert!((wall.tip_force_world - f_tip).norm() < 1e-9);

    // Lever about the fulcrum estimate, from the measured wrist: axial part kept, lateral part
    // reversed and scaled by (L − d)/d.
    let mut fk = ArmPose::default();
    let (p, _) = arm.wrist_and_direction(&q, &mut fk);
    let d = (fulcrum - p).norm();
    let u = (fulcrum - p) / d;
    let axial = u * f_tip.dot(&u);
    let f_wrist = axial - (f_tip - axial) * ((0.4 - d) / d);
    assert!(
        (wall.haptic_force_world - f_wrist).norm() < 1e-9,
        "{} vs {}",
        wall.haptic_force_world,
        f_wrist
    );

    // τ = Jᵀ F with J by central differences of the wrist position in the actuated joints.
    let mut jac = Matrix3::zeros();
    for (c, &k) in arm.actuated.iter().enumerate() {
        let h = 1e-6;
        let (mut qp, mut qm) = (q.clone(), q.clone());
        qp[k] += h;
        qm[k] -= h;
        let (wp, _) = arm.wrist_and_direction(&qp, &mut fk);
        let (wm, _) = arm.wrist_and_direction(&qm, &mut fk);
        jac.set_column(c, &((wp - wm) / (2.0 * h)));
    }
    let tau = jac.transpose() * f_wrist;
    for c in 0..3 {
        assert!(
            (r2.torques[c] - tau[c]).abs() < 1e-6 * (1.0 + tau[c].abs()),
            "joint {c}: {} vs {}",
            r2.torques[c],
            tau[c]
        );
    }
    assert!(!r2.torque_limited);
}

#[test]
fn scene_errors_name_the_wall_fields() {
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads");
    scene.virtual_wall.as_mut().expect("wall").tip = "kalman".into();
    let e = World::new(&scene, &path)
        .err()
        .expect("unknown tip")
        .to_string();
    assert!(
        e.contains("virtual_wall.tip") && e.contains("kalman"),
        "{e}"
    );
    let mut scene = Scene::load(&path).expect("loads");
    scene.virtual_wall = None;
    let e = World::new(&scene, &path)
        .err()
        .expect("no wall")
        .to_string();
    assert!(e.contains("agent.kind"), "{e}");
    // The subject's values are checked once, where the hand is built, with the field's name.
    let mut scene = Scene::load(&path).expect("loads");
    if let Some(AgentSection::Scripted(scripted)) = scene.agent.as_mut() {
        scripted.subject.stiffness = 0.0;
    }
    let e = World::new(&scene, &path)
        .err()
        .expect("no stiffness")
        .to_string();
    assert!(e.contains("agent.subject.stiffness = 0"), "{e}");
}

fn perception(t: f64) -> Perception {
    Perception {
        t,
        handle_world: Point3::new(0.0, 0.0, 0.3),
        handle_velocity_world: Vector3::zeros(),
        incision_world: Point3::origin(),
        haptic_force_world: Vector3::zeros(),
        tip_world: Point3::new(0.0, 0.0, -0.1),
    }
}

fn live(stale: Duration) -> (LiveHand, UdpSocket) {
    let hand = LiveHand::bind(
        "127.0.0.1:0".parse().expect("addr"),
        Impedance {
            stiffness: 100.0,
            damping: 0.0,
        },
        stale,
        Duration::from_secs(5),
    )
    .expect("bind");
    let sender = UdpSocket::bind("127.0.0.1:0").expect("bind");
    sender
        .connect(hand.local_addr().expect("addr"))
        .expect("connect");
    (hand, sender)
}

/// Sends, then waits until the hand's socket has them (loopback delivery is not instant).
fn send_all(hand: &mut LiveHand, sender: &UdpSocket, messages: &[&[u8]]) -> Vector3<f64> {
    let before = hand.stats().received;
    for m in messages {
        sender.send(m).expect("send");
    }
    let mut force = Vector3::zeros();
    for _ in 0..200 {
        force = hand.act(&perception(0.0)).force_world;
        if hand.stats().received >= before + messages.len() as u64 {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    force
}

#[test]
fn live_hand_on_loopback_keeps_the_good_messages_and_counts_the_rest() {
    let (mut hand, sender) = live(Duration::from_secs(5));
    let f = send_all(&mut hand, &sender, &[b"1 force 1.5 0 -2"]);
    assert_eq!(f, Vector3::new(1.5, 0.0, -2.0));
    let f = send_all(
        &mut hand,
        &sender,
        &[
            b"hello",
            b"2 force NaN 0 0",
            b"3 force 1 2",
            b"1 force 9 9 9",
            &[0xff, 0xfe, 0x00],
            b"4 push 1 2 3",
        ],
    );
    // Every one of those dropped: the last good command holds.
    assert_eq!(f, Vector3::new(1.5, 0.0, -2.0));
    let s = hand.stats();
    assert_eq!(
        (
            s.received,
            s.accepted,
            s.malformed,
            s.non_finite,
            s.out_of_order
        ),
        (7, 1, 4, 1, 1),
        "{s:?}"
    );
    // A target is pulled by the impedance: 100 N/m × 1 cm towards +x.
    let f = send_all(&mut hand, &sender, &[b"5 target 0.01 0 0.3"]);
    assert!((f - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{f}");
    sender.send(b"6 release").expect("send");
    let mut stop = None;
    for _ in 0..200 {
        stop = hand.act(&perception(0.0)).stop;
        if stop.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(stop, Some(StopReason::Released));
    // Once: a later message cannot restart the hand, and no stop is reported again.
    sender.send(b"7 force 1 1 1").expect("send");
    std::thread::sleep(Duration::from_millis(20));
    let after = hand.act(&perception(0.0));
    assert_eq!((after.stop, after.force_world), (None, Vector3::zeros()));
}

#[test]
fn a_stale_live_stream_lets_go() {
    let (mut hand, sender) = live(Duration::from_millis(50));
    send_all(&mut hand, &sender, &[b"1 force 0 0 1"]);
    std::thread::sleep(Duration::from_millis(120));
    assert_eq!(hand.act(&perception(0.1)).stop, Some(StopReason::Stale));
}

#[test]
fn a_live_scene_runs_until_the_stream_goes_quiet() {
    // A free port: bind, read, release (the scene needs a fixed address).
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("port")
        .port();
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads");
    scene.agent = Some(AgentSection::Live(LiveSection {
        address: format!("127.0.0.1:{port}"),
        stale_after: Timeout::of(0.2),
        wait_first: Timeout::of(5.0),
        ..LiveSection::default()
    }));
    let mut world = World::new(&scene, &path).expect("world");
    let sender = std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
        for seq in 1..=100u64 {
            let msg = if seq % 10 == 0 {
                "garbage".to_string()
            } else {
                format!("{seq} force 0 0.5 0")
            };
            s.send_to(msg.as_bytes(), ("127.0.0.1", port))
                .expect("send");
            std::thread::sleep(Duration::from_millis(2));
        }
    });
    let mut steps = 0;
    let stop = loop {
        let r = world.step();
        steps += 1;
        if let Some(s) = r.hand.and_then(|h| h.stop) {
            break s;
        }
        assert!(steps < 100_000, "never went stale");
        // Paced loosely to the wall clock so the stream's 0.2 s covers many steps.
        std::thread::sleep(Duration::from_micros(200));
    };
    sender.join().expect("sender");
    assert_eq!(stop, StopReason::Stale);
    let s = world.live_stats().expect("live");
    assert_eq!((s.accepted, s.malformed), (90, 10), "{s:?}");
}

/// Regression (issue 11): an over-long datagram was truncated and its prefix parsed as a valid
/// message; one `seq = 18446744073709551615` locked out every later message; gaps in `seq` were
/// not counted; `1 force 1e308 1e308 1e308` made the physics NaN.
#[test]
fn live_hand_refuses_long_datagrams_survives_a_corrupt_seq_counts_gaps_and_clamps() {
    let (mut hand, sender) = live(Duration::from_secs(5));
    let mut long = b"1 force 1 0 0 ".to_vec();
    long.extend(std::iter::repeat_n(b' ', 5000));
    long.extend(b"junk");
    send_all(&mut hand, &sender, &[&long]);
    assert_eq!((hand.stats().malformed, hand.stats().accepted), (1, 0));
    let f = send_all(&mut hand, &sender, &[b"1 force 1 0 0"]);
    assert_eq!(f, Vector3::new(1.0, 0.0, 0.0));
    // A corrupt huge seq is not believed; the stream goes on.
    let f = send_all(
        &mut hand,
        &sender,
        &[b"18446744073709551615 force 9 9 9", b"2 force 2 0 0"],
    );
    assert_eq!(f, Vector3::new(2.0, 0.0, 0.0));
    // 3 and 4 never arrive: two lost.
    let f = send_all(&mut hand, &sender, &[b"5 force 3 0 0"]);
    assert_eq!(f, Vector3::new(3.0, 0.0, 0.0));
    // A sender that restarts at 0 is followed.
    let f = send_all(&mut hand, &sender, &[b"0 force 4 0 0", b"1 force 5 0 0"]);
    assert_eq!(f, Vector3::new(5.0, 0.0, 0.0));
    // An absurd (finite) force is clamped to the 200 N default, along its direction.
    let f = send_all(&mut hand, &sender, &[b"2 force 1e308 0 0"]);
    assert!((f - Vector3::new(200.0, 0.0, 0.0)).norm() < 1e-9, "{f}");
    let s = hand.stats();
    assert_eq!((s.out_of_order, s.lost), (1, 2), "{s:?}");
    assert!(s.clamped >= 1, "{s:?}");
}
