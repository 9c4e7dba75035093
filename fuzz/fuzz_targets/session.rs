//! The live session's rules over any sequence of datagrams: every datagram counted exactly once
//! (accepted, dropped or from another peer), never a panic, and whatever came before, a device
//! that then sends a well-formed increasing stream has the handle within `RESYNC_AFTER` of its
//! datagrams and keeps it (no datagram can end a trial).
#![no_main]

use fulcrum_sim::agent::LiveStats;
use fulcrum_sim::agent::live::{RESYNC_AFTER, Session};
use libfuzzer_sys::fuzz_target;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

fuzz_target!(|data: &[u8]| {
    let peer = |k: u8| SocketAddr::from(([127, 0, 0, 1], 9000 + u16::from(k % 4)));
    let mut session = Session::new(Duration::from_millis(125));
    let mut stats = LiveStats::default();
    let t0 = Instant::now();
    let mut t = t0;
    // Records of: the sender (one of four), milliseconds since the last, a length, the bytes.
    let mut rest = data;
    while let [who, ms, len, tail @ ..] = rest {
        let n = usize::from(*len).min(tail.len());
        t += Duration::from_millis(u64::from(*ms));
        session.offer(&mut stats, peer(*who), t, &tail[..n]);
        rest = &tail[n..];
    }
    assert_eq!(
        stats.received,
        stats.accepted + stats.dropped() + stats.foreign,
        "{stats:?}"
    );
    // The real device, after a second of the others' silence.
    t += Duration::from_secs(1);
    let device = peer(0);
    let n = 2 * RESYNC_AFTER as u64;
    let accepted: Vec<bool> = (1..=n)
        .map(|k| {
            t += Duration::from_millis(1);
            session.offer(&mut stats, device, t, format!("{k} force 0 0 1").as_bytes())
        })
        .collect();
    let since = accepted.iter().position(|a| *a).unwrap_or(accepted.len());
    assert!(since < RESYNC_AFTER as usize, "{accepted:?} {stats:?}");
    assert!(
        accepted[since..].iter().all(|a| *a),
        "{accepted:?} {stats:?}"
    );
});
