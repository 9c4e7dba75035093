//! The live hand on loopback: text and binary commands, a device's position through the virtual
//! coupling, the state sent back, going stale, and bad peers (wrong frames, absurd numbers, a
//! second peer, a flood).

use fulcrum_sim::agent::live::{MAX_READS_PER_STEP, PROTOCOL_VERSION, STATE_BYTES};
use fulcrum_sim::agent::{
    Device, HandAgent as _, HandFeedback, HandPhase, Impedance, LiveHand, Perception, StopReason,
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

/// The first stop the hand reports, acting every 5 ms for up to 2 s (a datagram sent to it
/// arrives within that on loopback).
fn first_stop(hand: &mut LiveHand) -> Option<StopReason> {
    for _ in 0..400 {
        let stop = hand.act(&perception(0.0)).stop;
        if stop.is_some() {
            return stop;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    None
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

/// A live hand on a free loopback port (targets pulled with 100 N/m, positions coupled with
/// 1000 N/m, no damping), stale after 5 s, and a device socket connected to it.
fn live() -> (LiveHand, UdpSocket) {
    live_with(Duration::from_secs(5))
}

fn live_with(stale: Duration) -> (LiveHand, UdpSocket) {
    let hand = LiveHand::bind(
        "127.0.0.1:0".parse().expect("addr"),
        Impedance {
            stiffness: 100.0,
            damping: 0.0,
        },
        stale,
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
fn deliver(hand: &mut LiveHand, from: &UdpSocket, messages: &[&[u8]]) -> Vector3<f64> {
    let before = hand.stats().received;
    for m in messages {
        from.send(m).expect("send");
    }
    let mut force = Vector3::zeros();
    for _ in 0..400 {
        force = hand.act(&perception(0.0)).force_world;
        if hand.stats().received >= before + messages.len() as u64 {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    force
}

/// A free loopback port, and `scenes/haptic-wall.toml` (its path and the scene) for a live hand
/// to listen on it.
fn haptic_wall_and_a_free_port() -> (u16, PathBuf, Scene) {
    let port = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("port")
        .port();
    let path = scene_path("haptic-wall.toml");
    let scene = Scene::load(&path).expect("loads").into_scene();
    (port, path, scene)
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
    let f = deliver(&mut hand, &device, &[&frame(1, 1, &[1.5, 0.0, -2.0])]);
    assert_eq!(f, Vector3::new(1.5, 0.0, -2.0));
    let mut truncated = frame(1, 2, &[9.0, 9.0, 9.0]);
    truncated.pop();
    let mut version = frame(1, 3, &[9.0, 9.0, 9.0]);
    version[0] = PROTOCOL_VERSION + 1;
    let f = deliver(
        &mut hand,
        &device,
        &[
            &truncated,
            &version,
            &frame(9, 4, &[9.0, 9.0, 9.0]),
            &frame(3, 5, &[f64::NAN, 0.0, 0.3]),
            &frame(3, 6, &[1e300, 0.0, 0.3]),
            &frame(2, 7, &[0.0, -1e300, 0.3]),
            &frame(1, 1, &[9.0, 9.0, 9.0]),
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
    let f = deliver(&mut hand, &device, &[&frame(3, 8, &[0.01, 0.0, 0.3])]);
    assert!((f - Vector3::new(10.0, 0.0, 0.0)).norm() < 1e-9, "{f}");
    // With the device's velocity: the coupling's damper on the difference (none here: 0 N·s/m),
    // and the text form of the same.
    let f = deliver(
        &mut hand,
        &device,
        &[&frame(3, 9, &[0.0, 0.02, 0.3, 0.5, 0.0, 0.0])],
    );
    assert!((f - Vector3::new(0.0, 20.0, 0.0)).norm() < 1e-9, "{f}");
    let f = deliver(&mut hand, &device, &[b"10 position 0 0 0.29"]);
    assert!((f - Vector3::new(0.0, 0.0, -10.0)).norm() < 1e-9, "{f}");
    let f = deliver(&mut hand, &device, &[b"11 position 0 0 1e300"]);
    assert!(
        (f - Vector3::new(0.0, 0.0, -10.0)).norm() < 1e-9,
        "an absurd position holds the last: {f}"
    );
    device.send(&frame(4, 12, &[])).expect("send");
    assert_eq!(first_stop(&mut hand), Some(StopReason::Released));
}

#[test]
fn the_state_goes_back_to_the_peer_in_its_own_form() {
    let (mut hand, device) = live();
    // A device position 1 cm below the handle: the device is to render the coupling's
    // reaction, 10 N up.
    deliver(&mut hand, &device, &[&frame(3, 41, &[0.0, 0.0, 0.29])]);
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
    deliver(&mut hand, &device, &[b"42 force 0 0 1"]);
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
    deliver(&mut hand, &device, &[b"1 force 1 0 0"]);
    let intruder = UdpSocket::bind("127.0.0.1:0").expect("bind");
    intruder
        .connect(hand.local_addr().expect("addr"))
        .expect("connect");
    let f = deliver(&mut hand, &intruder, &[b"2 force 0 0 50", b"3 release"]);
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
        last = hand.act(&perception(0.0)).force_world;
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
    let (port, path, mut scene) = haptic_wall_and_a_free_port();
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
    let mut world = World::from_scene(&scene, &path).expect("world");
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

#[test]
fn live_hand_on_loopback_keeps_the_good_messages_and_counts_the_rest() {
    let (mut hand, sender) = live_with(Duration::from_secs(5));
    let f = deliver(&mut hand, &sender, &[b"1 force 1.5 0 -2"]);
    assert_eq!(f, Vector3::new(1.5, 0.0, -2.0));
    let f = deliver(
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
    let f = deliver(&mut hand, &sender, &[b"5 target 0.01 0 0.3"]);
    assert!((f - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-12, "{f}");
    sender.send(b"6 release").expect("send");
    assert_eq!(first_stop(&mut hand), Some(StopReason::Released));
    // Once: a later message cannot restart the hand, and no stop is reported again.
    sender.send(b"7 force 1 1 1").expect("send");
    std::thread::sleep(Duration::from_millis(20));
    let after = hand.act(&perception(0.0));
    assert_eq!((after.stop, after.force_world), (None, Vector3::zeros()));
}

#[test]
fn a_stale_live_stream_lets_go() {
    let (mut hand, sender) = live_with(Duration::from_millis(50));
    deliver(&mut hand, &sender, &[b"1 force 0 0 1"]);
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
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.agent = Some(AgentSection::Live(LiveSection {
        address: format!("127.0.0.1:{port}"),
        stale_after: Timeout::of(0.2),
        wait_first: Timeout::of(5.0),
        ..LiveSection::default()
    }));
    let mut world = World::from_scene(&scene, &path).expect("world");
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
    let (mut hand, sender) = live_with(Duration::from_secs(5));
    let mut long = b"1 force 1 0 0 ".to_vec();
    long.extend(std::iter::repeat_n(b' ', 5000));
    long.extend(b"junk");
    deliver(&mut hand, &sender, &[&long]);
    assert_eq!((hand.stats().malformed, hand.stats().accepted), (1, 0));
    let f = deliver(&mut hand, &sender, &[b"1 force 1 0 0"]);
    assert_eq!(f, Vector3::new(1.0, 0.0, 0.0));
    // A corrupt huge seq is not believed; the stream goes on.
    let f = deliver(
        &mut hand,
        &sender,
        &[b"18446744073709551615 force 9 9 9", b"2 force 2 0 0"],
    );
    assert_eq!(f, Vector3::new(2.0, 0.0, 0.0));
    // 3 and 4 never arrive: two lost.
    let f = deliver(&mut hand, &sender, &[b"5 force 3 0 0"]);
    assert_eq!(f, Vector3::new(3.0, 0.0, 0.0));
    // A sender that restarts at 0 is followed.
    let f = deliver(&mut hand, &sender, &[b"0 force 4 0 0", b"1 force 5 0 0"]);
    assert_eq!(f, Vector3::new(5.0, 0.0, 0.0));
    // An absurd (finite) force is clamped to the 200 N default, along its direction.
    let f = deliver(&mut hand, &sender, &[b"2 force 1e308 0 0"]);
    assert!((f - Vector3::new(200.0, 0.0, 0.0)).norm() < 1e-9, "{f}");
    let s = hand.stats();
    assert_eq!((s.out_of_order, s.lost), (1, 2), "{s:?}");
    assert!(s.clamped >= 1, "{s:?}");
}

#[test]
fn a_peer_silent_for_half_the_stale_time_hands_over_and_a_busy_one_never_does() {
    let (mut hand, device) = live_with(Duration::from_millis(400));
    assert_eq!(hand.handover_after(), Duration::from_millis(200));
    deliver(&mut hand, &device, &[b"100 force 1 0 0"]);
    // A restarted device program: another port, its seq from 1.
    let restarted = UdpSocket::bind("127.0.0.1:0").expect("bind");
    restarted
        .connect(hand.local_addr().expect("addr"))
        .expect("connect");
    let f = deliver(&mut hand, &restarted, &[b"1 force 0 2 0"]);
    assert_eq!(
        f,
        Vector3::new(1.0, 0.0, 0.0),
        "too soon: still the first's"
    );
    assert_eq!((hand.stats().foreign, hand.stats().handovers), (1, 0));
    std::thread::sleep(Duration::from_millis(250));
    // Garbage from the newcomer takes nothing over; its first valid command does.
    let f = deliver(&mut hand, &restarted, &[b"junk", b"2 force 0 3 0"]);
    assert_eq!(f, Vector3::new(0.0, 3.0, 0.0));
    let s = hand.stats();
    assert_eq!((s.foreign, s.handovers, s.out_of_order), (2, 1, 0), "{s:?}");
    // The old peer is now the foreign one.
    let f = deliver(&mut hand, &device, &[b"101 force 9 9 9"]);
    assert_eq!(f, Vector3::new(0.0, 3.0, 0.0));
    assert_eq!(hand.stats().foreign, 3);
}

#[test]
fn a_clamped_command_is_counted_once_however_many_steps_it_acts() {
    let (mut hand, device) = live();
    deliver(&mut hand, &device, &[b"1 force 0 0 1e6"]);
    for _ in 0..50 {
        let f = hand.act(&perception(0.0)).force_world;
        assert!((f.z - 200.0).abs() < 1e-9, "{f}");
    }
    assert_eq!(hand.stats().clamped, 1);
    // A target far away: clamped on every step it pulls, counted once.
    deliver(&mut hand, &device, &[b"2 target 50 0 0.3"]);
    for _ in 0..50 {
        hand.act(&perception(0.0));
    }
    deliver(&mut hand, &device, &[b"3 force 0 0 1"]);
    assert_eq!(hand.stats().clamped, 2);
}

#[test]
fn the_text_state_writes_tiny_and_huge_numbers_short_and_exactly() {
    let (mut hand, device) = live();
    deliver(&mut hand, &device, &[b"5 force 0 0 1"]);
    let mut f = feedback();
    f.t = 0.001;
    f.handle_velocity_world = Vector3::new(1.2345678901234567e-20, -3e-7, 0.0);
    f.haptic_force_world = Vector3::new(6.02e23, 0.5, 1e-4);
    hand.feedback(&f);
    let mut buf = [0u8; 1024];
    let n = device.recv(&mut buf).expect("a state message");
    let text = std::str::from_utf8(&buf[..n]).expect("text");
    let words: Vec<&str> = text.split_whitespace().collect();
    assert_eq!(&words[2..3], &["0.001"], "{text}");
    assert_eq!(
        &words[6..12],
        &[
            "1.2345678901234567e-20",
            "-3e-7",
            "0",
            "6.02e23",
            "0.5",
            "0.0001"
        ],
        "{text}"
    );
    for (w, v) in words[6..12]
        .iter()
        .zip([1.2345678901234567e-20, -3e-7, 0.0, 6.02e23, 0.5, 1e-4])
    {
        assert_eq!(w.parse::<f64>().expect("a number"), v);
    }
    assert!(n < 300, "{n} bytes: {text}");
}

/// The wall force a hand feels at the handle: constant `f0` N down, plus a `vib` N sine at 30 Hz
/// (in the vibration band).
fn pressing(t: f64, f0: f64, vib: f64) -> Perception {
    Perception {
        haptic_force_world: Vector3::new(0.0, 0.0, f0)
            + Vector3::new(vib * (std::f64::consts::TAU * 30.0 * t).sin(), 0.0, 0.0),
        ..perception(t)
    }
}

#[test]
fn a_live_hand_lets_go_as_unsafe_when_the_contact_vibrates_after_its_grace_time() {
    use fulcrum_sim::agent::{StopCriterion, UnsafeWatch};
    let criterion = StopCriterion::default();
    let watch = || UnsafeWatch::new(criterion, 1e-3).expect("valid");
    // A steady press: never unsafe.
    let (steady, device) = live();
    let mut steady = steady.with_unsafe_stop(watch());
    deliver(&mut steady, &device, &[b"1 force 0 0 -1"]);
    for k in 0..3000 {
        let a = steady.act(&pressing(k as f64 * 1e-3, 2.0, 0.0));
        assert_eq!(a.stop, None, "a steady press stopped at step {k}");
    }
    // 3 N at 30 Hz, RMS 2.1 N against the 1 N threshold: unsafe once the window is full and
    // the 0.5 s grace from the first touch (t = 1 s here) is over.
    let (hand, device) = live();
    let mut hand = hand.with_unsafe_stop(watch());
    deliver(&mut hand, &device, &[b"1 force 0 0 -1"]);
    let mut stop = None;
    for k in 0..3000 {
        let t = k as f64 * 1e-3;
        let p = if t < 1.0 {
            perception(t)
        } else {
            pressing(t, 2.0, 3.0)
        };
        if let Some(s) = hand.act(&p).stop {
            stop = Some((t, s));
            break;
        }
    }
    let (t, s) = stop.expect("never stopped");
    assert!(
        (1.5..1.5 + 2e-3).contains(&t),
        "stopped at {t} s, not at the end of the grace time"
    );
    match s {
        StopReason::Unsafe { value, threshold } => {
            assert!(value > 1.5 && threshold == 1.0, "{value} / {threshold}")
        }
        other => panic!("{other:?}"),
    }
    // Let go once: nothing more is applied.
    assert_eq!(hand.act(&perception(3.0)).force_world, Vector3::zeros());
}

#[test]
fn a_live_hand_waits_for_its_first_command_and_says_its_bound_port() {
    let (mut hand, device) = live();
    assert!(hand.waiting(), "no command yet");
    device.send(b"1 force 0 0 1").expect("send");
    let mut polls = 0;
    while hand.waiting() {
        polls += 1;
        assert!(polls < 2000, "the command never arrived");
        std::thread::sleep(Duration::from_millis(1));
    }
    // The command read while waiting is the first step's.
    assert_eq!(
        hand.act(&perception(0.0)).force_world,
        Vector3::new(0.0, 0.0, 1.0)
    );
    // A scene on port 0: the world says the port it got.
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.agent = Some(AgentSection::Live(LiveSection {
        address: "127.0.0.1:0".into(),
        wait_first: Timeout::of(0.05),
        ..LiveSection::default()
    }));
    let mut world = World::from_scene(&scene, &path).expect("world");
    let a = world.live_address().expect("a live hand");
    assert!(a.ip().is_loopback() && a.port() != 0, "{a}");
    // Nobody comes: the wait ends after wait_first, and the first step lets go as stale.
    let t0 = std::time::Instant::now();
    while world.hand_waiting() {
        assert!(t0.elapsed() < Duration::from_secs(5), "waited forever");
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(t0.elapsed() >= Duration::from_millis(50));
    let r = world.step();
    assert_eq!(r.hand.and_then(|h| h.stop), Some(StopReason::Stale));
}

/// Counts the runner's calls while the hand waits, and keeps each step's hand force.
#[derive(Default)]
struct Watcher {
    waits: u64,
    forces: Vec<Vector3<f64>>,
}

impl fulcrum_sim::run::Observer<()> for Watcher {
    fn waiting(&mut self, _world: &World) -> Result<fulcrum_sim::run::Flow, ()> {
        self.waits += 1;
        Ok(fulcrum_sim::run::Flow::Continue)
    }

    fn step(
        &mut self,
        r: &fulcrum_sim::world::StepReport,
        _world: &World,
    ) -> Result<fulcrum_sim::run::Flow, ()> {
        self.forces.extend(r.hand.map(|h| h.force_world));
        Ok(fulcrum_sim::run::Flow::Continue)
    }
}

#[test]
fn the_runner_holds_the_first_step_until_the_person_takes_the_handle() {
    let path = scene_path("haptic-wall.toml");
    let mut scene = Scene::load(&path).expect("loads").into_scene();
    scene.agent = Some(AgentSection::Live(LiveSection {
        address: "127.0.0.1:0".into(),
        wait_first: Timeout::of(10.0),
        ..LiveSection::default()
    }));
    let mut world = World::from_scene(&scene, &path).expect("world");
    let address = world.live_address().expect("bound");
    let sender = std::thread::spawn(move || {
        let s = UdpSocket::bind("127.0.0.1:0").expect("bind");
        // The person comes 150 ms late, pushes for 20 commands, lets go.
        std::thread::sleep(Duration::from_millis(150));
        for seq in 1..=20u64 {
            s.send_to(format!("{seq} force 0 0.5 0").as_bytes(), address)
                .expect("send");
            std::thread::sleep(Duration::from_millis(1));
        }
        s.send_to(b"21 release", address).expect("send");
    });
    let mut watcher = Watcher::default();
    let outcome = fulcrum_sim::run::Runner::for_steps(1_000_000)
        .realtime(true)
        .run(&mut world, &mut [&mut watcher])
        .expect("runs");
    sender.join().expect("sender");
    assert_eq!(
        outcome.stop,
        fulcrum_sim::run::StopCause::Hand(StopReason::Released)
    );
    // Polled every millisecond or so for the 150 ms; not one step without the hand (without
    // the hold, the paced world would have run ~150 hand-less steps first).
    assert!(watcher.waits >= 50, "{} polls", watcher.waits);
    assert_eq!(watcher.forces[0], Vector3::new(0.0, 0.5, 0.0));
    assert!(outcome.steps >= 15, "{} steps", outcome.steps);
}

/// A command's age runs from its arrival in the socket (the kernel's stamp), not from when a
/// step read it: one that waited 30 ms before the step is 30 ms old at it.
#[cfg(unix)]
#[test]
fn a_commands_age_counts_the_time_it_waited_in_the_socket() {
    let (mut hand, device) = live();
    device.send(b"1 force 0 0 1").expect("send");
    std::thread::sleep(Duration::from_millis(30));
    let t0 = std::time::Instant::now();
    assert_eq!(
        hand.act(&perception(0.0)).force_world,
        Vector3::new(0.0, 0.0, 1.0),
        "delivered within 30 ms on loopback"
    );
    let read_after = t0.elapsed().as_secs_f64();
    let [_, _, max] = hand.stats().command_age_s;
    // At least the 30 ms it sat there (less the 10 µs of the histogram's bin), at most that
    // plus the time the step took and a loaded machine's scheduling.
    assert!(
        max >= 0.030 - 1e-5 && max < 0.030 + read_after + 0.5,
        "age {max} s"
    );
}

#[test]
fn a_bad_unsafe_criterion_is_refused_by_the_scene_used_or_not() {
    let live = std::fs::read_to_string(scene_path("haptic-live.toml")).expect("reads");
    let dir = tempfile::tempdir().expect("tempdir");
    for (extra, field) in [
        ("stop = { band_hz = [100.0, 5.0] }", "agent.stop.band_hz"),
        ("stop = { window = 0.0 }", "agent.stop.window"),
        ("stop = { window = 1e5 }", "agent.stop.window"),
        ("stop = { threshold = -1.0 }", "agent.stop.threshold"),
        (
            "unsafe_stop = false\nstop = { grace = -0.5 }",
            "agent.stop.grace",
        ),
    ] {
        let text = live.replace(
            "coupling_stiffness = 1000.0",
            &format!("coupling_stiffness = 1000.0\n{extra}"),
        );
        let path = dir.path().join("bad.toml");
        std::fs::write(
            &path,
            text.replace("../urdf/", &format!("{}/", scene_path("../urdf").display())),
        )
        .expect("writes");
        let e = match Scene::load(&path) {
            Ok(_) => panic!("{extra} accepted"),
            Err(e) => fulcrum_sim::error_chain(&e),
        };
        assert!(e.contains("bad.toml") && e.contains(field), "{extra}: {e}");
    }
}

#[test]
fn a_device_whose_velocity_lies_cannot_pump_energy_through_the_coupling() {
    // The red team's device: it sends its position and a velocity 20× the one its positions
    // show. The damper used it as v_d and became a source of energy: the handle reached 8–18 m/s
    // and the instrument left the body in 0.1–0.2 s. Now the velocity is checked against the
    // positions and, not believed, the damper holds the handle to the ground (it only
    // dissipates); the handle follows the device at its own speed.
    let (port, path, mut scene) = haptic_wall_and_a_free_port();
    scene.virtual_wall = None;
    scene.agent = Some(AgentSection::Live(LiveSection {
        address: format!("127.0.0.1:{port}"),
        stale_after: Timeout::of(60.0),
        unsafe_stop: false,
        ..LiveSection::default()
    }));
    scene.start.wrist_world = Some([0.0, 0.0, 0.3]);
    let mut world = World::from_scene(&scene, &path).expect("world");
    let device = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let handle0 = world.truth().wrist_world;
    // ±2 cm sideways at 2 Hz: at most 0.25 m/s; the device says 20 times that.
    let (amplitude, w) = (0.02, std::f64::consts::TAU * 2.0);
    let mut fastest: f64 = 0.0;
    for k in 0..1500u64 {
        let t = k as f64 * 1e-3;
        let x = handle0 + Vector3::new(0.0, amplitude * (w * t).sin(), 0.0);
        let v = 20.0 * amplitude * w * (w * t).cos();
        device
            .send_to(
                format!("{} position {} {} {} 0 {v} 0", k + 1, x.x, x.y, x.z).as_bytes(),
                ("127.0.0.1", port),
            )
            .expect("send");
        // Paced about as a device is, so the positions' arrival times show their velocity.
        std::thread::sleep(Duration::from_micros(900));
        let r = world.step();
        assert!(
            r.hand.and_then(|h| h.stop).is_none(),
            "the hand let go at {t} s: {r:?}"
        );
        assert!(r.inserted, "the instrument left the body at {t} s");
        fastest = fastest.max(world.handle_velocity_world().norm());
    }
    let stats = world.live_stats().expect("a live hand");
    assert!(
        stats.implausible_velocity > stats.accepted / 2,
        "most velocities disbelieved: {stats:?}"
    );
    assert!(fastest < 0.6, "the handle reached {fastest} m/s");
}

#[test]
fn a_handle_faster_than_the_limit_lets_go_too_fast() {
    let (hand, _device) = live();
    let mut hand = hand.with_max_handle_speed(1.0);
    let mut p = perception(0.0);
    p.handle_velocity_world = Vector3::new(0.0, 0.9, 0.0);
    assert_eq!(hand.act(&p).stop, None);
    p.handle_velocity_world = Vector3::new(0.0, 1.5, 0.0);
    assert_eq!(
        hand.act(&p).stop,
        Some(StopReason::TooFast {
            speed: 1.5,
            limit: 1.0
        })
    );
}

#[test]
fn coupling_gains_outside_the_passivity_bound_are_refused() {
    // The red team's gains: 1e6 N/m without damping made a device held still chatter at the force
    // clamp at 2.8 m/s. b must be above k·T/2 (500 N·s/m here).
    let dir = tempfile::tempdir().expect("tmp");
    let path = scene_path("haptic-live.toml");
    let text = std::fs::read_to_string(&path)
        .expect("reads")
        .replace(
            "\"../urdf/",
            &format!("\"{}/", scene_path("../urdf").display()),
        )
        .replace("coupling_stiffness = 1000.0", "coupling_stiffness = 1e6")
        .replace("coupling_damping = 10.0", "coupling_damping = 0.0");
    let p = dir.path().join("live.toml");
    std::fs::write(&p, text).expect("writes");
    let e = Scene::load(&p).expect_err("refused").to_string();
    assert!(
        e.contains("agent.coupling_damping") && e.contains("passivity") && e.contains("500"),
        "{e}"
    );
}
