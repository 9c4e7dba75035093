//! The two-way live protocol: binary frames, a device's position through the virtual coupling,
//! the state sent back, and bad peers (wrong frames, absurd numbers, a second peer, a flood).

use fulcrum_sim::agent::live::{MAX_READS_PER_STEP, PROTOCOL_VERSION, STATE_BYTES};
use fulcrum_sim::agent::{
    HandAgent as _, HandFeedback, HandPhase, Impedance, LiveHand, Perception, StopReason,
};
use fulcrum_sim::range::Timeout;
use fulcrum_sim::scene::{AgentSection, LiveSection, Scene};
use fulcrum_sim::world::World;
use nalgebra::{Point3, Vector3};
use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::Duration;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenes")
        .join(name)
}

fn perception() -> Perception {
    Perception {
        t: 0.0,
        handle_world: Point3::new(0.0, 0.0, 0.3),
        handle_velocity_world: Vector3::zeros(),
        incision_world: Point3::origin(),
        haptic_force_world: Vector3::zeros(),
        tip_world: Point3::new(0.0, 0.0, -0.1),
    }
}

fn live() -> (LiveHand, UdpSocket) {
    let hand = LiveHand::bind(
        "127.0.0.1:0".parse().expect("addr"),
        Impedance {
            stiffness: 100.0,
            damping: 0.0,
        },
        Duration::from_secs(5),
        Duration::from_secs(5),
    )
    .expect("bind")
    .with_coupling(Impedance {
        stiffness: 1000.0,
        damping: 0.0,
    });
    let device = UdpSocket::bind("127.0.0.1:0").expect("bind");
    device
        .connect(hand.local_addr().expect("addr"))
        .expect("connect");
    device
        .set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    (hand, device)
}

/// Sends, then steps the hand until its socket had them all (loopback delivery is not
/// instant); the force of the last step.
fn deliver(hand: &mut LiveHand, from: &UdpSocket, messages: &[Vec<u8>]) -> Vector3<f64> {
    let before = hand.stats().received;
    for m in messages {
        from.send(m).expect("send");
    }
    let mut force = Vector3::zeros();
    for _ in 0..400 {
        force = hand.act(&perception()).force_world;
        if hand.stats().received >= before + messages.len() as u64 {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    force
}

fn frame(kind: u8, seq: u64, numbers: &[f64]) -> Vec<u8> {
    let mut b = vec![PROTOCOL_VERSION, kind];
    b.extend(seq.to_le_bytes());
    for v in numbers {
        b.extend(v.to_le_bytes());
    }
    b
}

fn feedback() -> HandFeedback {
    HandFeedback {
        t: 1.25,
        handle_world: Point3::new(0.0, 0.0, 0.3),
        handle_velocity_world: Vector3::new(0.1, 0.0, 0.0),
        haptic_force_world: Vector3::new(0.0, 0.0, 2.0),
        tip_estimate_world: None,
        tip_true_world: Point3::new(0.0, 0.0, -0.1),
        fulcrum_estimate_world: Some(Point3::origin()),
        wall_penetration_true: Some(-0.01),
        phase: HandPhase::External,
        stop: None,
    }
}

fn f64_at(b: &[u8], k: usize) -> f64 {
    f64::from_le_bytes(b[k..k + 8].try_into().expect("8 bytes"))
}

#[test]
fn binary_frames_are_read_and_wrong_ones_dropped_and_counted() {
    let (mut hand, device) = live();
    let f = deliver(&mut hand, &device, &[frame(1, 1, &[1.5, 0.0, -2.0])]);
    assert_eq!(f, Vector3::new(1.5, 0.0, -2.0));
    let mut truncated = frame(1, 2, &[9.0, 9.0, 9.0]);
    truncated.pop();
    let mut version = frame(1, 3, &[9.0, 9.0, 9.0]);
    version[0] = PROTOCOL_VERSION + 1;
    let f = deliver(
        &mut hand,
        &device,
        &[
            truncated,
            version,
            frame(9, 4, &[9.0, 9.0, 9.0]),
            frame(3, 5, &[f64::NAN, 0.0, 0.3]),
            frame(3, 6, &[1e300, 0.0, 0.3]),
            frame(2, 7, &[0.0, -1e300, 0.3]),
            frame(1, 1, &[9.0, 9.0, 9.0]),
        ],
    );
    // All dropped: the last good command holds.
    assert_eq!(f, Vector3::new(1.5, 0.0, -2.0));
    let s = hand.stats();
    assert_eq!(
        (s.accepted, s.malformed, s.non_finite, s.out_of_order),
        (1, 3, 3, 1),
        "{s:?}"
    );
    // A position 1 cm beside the handle: the coupling's 1000 N/m pulls it with 10 N.
    let f = deliver(&mut hand, &device, &[frame(3, 8, &[0.01, 0.0, 0.3])]);
    assert!((f - Vector3::new(10.0, 0.0, 0.0)).norm() < 1e-9, "{f}");
    // With the device's velocity: the coupling's damper on the difference (none here: 0 N·s/m),
    // and the text form of the same.
    let f = deliver(
        &mut hand,
        &device,
        &[frame(3, 9, &[0.0, 0.02, 0.3, 0.5, 0.0, 0.0])],
    );
    assert!((f - Vector3::new(0.0, 20.0, 0.0)).norm() < 1e-9, "{f}");
    let f = deliver(&mut hand, &device, &[b"10 position 0 0 0.29".to_vec()]);
    assert!((f - Vector3::new(0.0, 0.0, -10.0)).norm() < 1e-9, "{f}");
    let f = deliver(&mut hand, &device, &[b"11 position 0 0 1e300".to_vec()]);
    assert!(
        (f - Vector3::new(0.0, 0.0, -10.0)).norm() < 1e-9,
        "an absurd position holds the last: {f}"
    );
    device.send(&frame(4, 12, &[])).expect("send");
    let mut stop = None;
    for _ in 0..400 {
        stop = hand.act(&perception()).stop;
        if stop.is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(stop, Some(StopReason::Released));
}

#[test]
fn the_state_goes_back_to_the_peer_in_its_own_form() {
    let (mut hand, device) = live();
    // A device position 1 cm below the handle: the device is to render the coupling's
    // reaction, 10 N up.
    deliver(&mut hand, &device, &[frame(3, 41, &[0.0, 0.0, 0.29])]);
    hand.feedback(&feedback());
    let mut buf = [0u8; 1024];
    let n = device.recv(&mut buf).expect("a state frame");
    let b = &buf[..n];
    assert_eq!(n, STATE_BYTES);
    assert_eq!((b[0], b[1]), (PROTOCOL_VERSION, 128));
    assert_eq!(u64::from_le_bytes(b[2..10].try_into().expect("8")), 41);
    assert_eq!(f64_at(b, 10), 1.25);
    // handle, its velocity, then the force to display.
    assert_eq!(f64_at(b, 18 + 8 * 3), 0.1);
    assert!(
        (f64_at(b, 18 + 8 * 8) - 10.0).abs() < 1e-9,
        "{}",
        f64_at(b, 18 + 8 * 8)
    );
    // No tip estimate yet: NaN; the fulcrum estimate; the wall's penetration.
    assert!(f64_at(b, 18 + 8 * 9).is_nan());
    assert_eq!(f64_at(b, 18 + 8 * 15), 0.0);
    assert_eq!(f64_at(b, 18 + 8 * 18), -0.01);
    assert_eq!(
        (b[STATE_BYTES - 2], b[STATE_BYTES - 1]),
        (HandPhase::External as u8, 0)
    );
    // A text command is answered in text; with a force command the device displays what the
    // robot renders at the handle.
    deliver(&mut hand, &device, &[b"42 force 0 0 1".to_vec()]);
    hand.feedback(&feedback());
    let n = device.recv(&mut buf).expect("a state message");
    let text = std::str::from_utf8(&buf[..n]).expect("text");
    let words: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(&words[..3], &["42", "state", "1.25"], "{text}");
    assert_eq!(words.len(), 3 + 19 + 2, "{text}");
    assert_eq!(&words[9..12], &["0", "0", "2"], "{text}");
    assert_eq!(words[12], "NaN", "{text}");
    assert_eq!(&words[22..], &["external", "-"], "{text}");
    assert_eq!(hand.stats().replies, 2);
}

#[test]
fn a_second_peer_is_ignored_and_counted_and_a_flood_is_read_in_bounded_steps() {
    let (mut hand, device) = live();
    deliver(&mut hand, &device, &[b"1 force 1 0 0".to_vec()]);
    let intruder = UdpSocket::bind("127.0.0.1:0").expect("bind");
    intruder
        .connect(hand.local_addr().expect("addr"))
        .expect("connect");
    let f = deliver(
        &mut hand,
        &intruder,
        &[b"2 force 0 0 50".to_vec(), b"3 release".to_vec()],
    );
    assert_eq!(
        f,
        Vector3::new(1.0, 0.0, 0.0),
        "the first peer keeps the handle"
    );
    assert_eq!(hand.stats().foreign, 2);
    // A flood from the peer: every step reads at most MAX_READS_PER_STEP datagrams, and the
    // newest command is applied once they are read.
    let n = 2000u64;
    for seq in 2..2 + n {
        device
            .send(format!("{seq} force 0 {} 0", seq as f64 * 1e-3).as_bytes())
            .expect("send");
    }
    std::thread::sleep(Duration::from_millis(50));
    let mut steps = 0;
    let mut last;
    loop {
        let before = hand.stats().received;
        last = hand.act(&perception()).force_world;
        let read = hand.stats().received - before;
        assert!(
            read <= MAX_READS_PER_STEP as u64,
            "{read} datagrams in a step"
        );
        steps += 1;
        if read == 0 || steps > 1000 {
            break;
        }
    }
    let s = hand.stats();
    // The kernel's buffer drops what overflows it (on this machine about the last 1700): the
    // newest datagram that arrived is the command, the gaps before it are counted as lost.
    let newest = (s.accepted + s.lost) as f64 * 1e-3;
    assert!(
        (last.y - newest).abs() < 1e-9,
        "{last} against seq {newest}e3: {s:?}"
    );
    assert!(
        s.accepted > 100 && s.malformed == 0 && s.clamped == 0,
        "{s:?}"
    );
}

#[test]
fn a_device_held_still_against_the_wall_through_the_coupling_gains_no_energy() {
    // The paper's wall scene with a live hand whose device is held 2 cm below the start of the
    // handle (pressing the tip into the wall through the 1000 N/m coupling): the handle is
    // pulled down, the wall renders its push, and the energy of the whole — the world's
    // (kinetic, gravity, body wall) plus the coupling's ½ k |x_d − x|² plus the wall's ½ k s² of
    // the true tip — may only decay. The wall is rendered at a tip estimate, not the true tip:
    // its spring at the estimate is not exactly a potential of the true state; measured, the
    // energy never rose above its start (0.2 J, the coupling's) and decayed to 1.4e-9 J in 4 s,
    // the tip 4.6 mm into the wall. Bound: the start plus f32 physics slack, 1e-6 of it.
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("port")
        .port();
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads");
    // No gravity (its compensation on the measured joints is not a potential).
    scene.gravity = [0.0; 3];
    scene.controller.gravity_compensation = false;
    let k = 1000.0;
    scene.agent = Some(AgentSection::Live(LiveSection {
        address: format!("127.0.0.1:{port}"),
        stale_after: Timeout::of(60.0),
        wait_first: Timeout::of(5.0),
        coupling_stiffness: fulcrum_sim::range::NonNegative::of(k),
        coupling_damping: fulcrum_sim::range::NonNegative::of(2.0),
        ..LiveSection::default()
    }));
    let mut world = World::new(&scene, &path).expect("world");
    let wall = *world.virtual_wall().expect("a wall");
    let device = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let handle0 = world.truth().wrist_world;
    let held = handle0 - Vector3::new(0.0, 0.0, 0.02);
    device
        .send_to(
            format!("1 position {} {} {}", held.x, held.y, held.z).as_bytes(),
            ("127.0.0.1", port),
        )
        .expect("send");
    std::thread::sleep(Duration::from_millis(50));
    let energy = |w: &World| {
        let x = w.truth().wrist_world;
        let s = wall.penetration(&w.truth().tip_world).max(0.0);
        w.energy() + 0.5 * k * (held - x).norm_squared() + 0.5 * wall.stiffness * s * s
    };
    let e0 = energy(&world);
    let mut peak: f64 = e0;
    let mut deepest: f64 = 0.0;
    for _ in 0..4000 {
        let r = world.step();
        assert!(r.hand.and_then(|h| h.stop).is_none(), "the hand let go");
        let e = energy(&world);
        peak = peak.max(e);
        deepest = deepest.max(wall.penetration(&r.truth.tip_world));
    }
    let e_end = energy(&world);
    assert!(
        deepest > 0.0,
        "the device never pressed the tip into the wall"
    );
    assert!(
        peak <= e0 * (1.0 + 1e-6),
        "energy rose to {peak} J from {e0} J"
    );
    assert!(
        e_end < 0.01 * e0,
        "energy {e_end} J did not decay from {e0} J"
    );
}
