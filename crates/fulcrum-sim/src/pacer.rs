//! The paced loop's clock, for live hands: one control period of the wall clock per step. It
//! asks the system for real-time scheduling once ([`request_realtime`]: SCHED_FIFO at a
//! priority, memory locked, optionally pinned to a core — what ros2_control does for its loop),
//! and sleeps to each step's deadline on the monotonic clock with an absolute deadline
//! (`clock_nanosleep(TIMER_ABSTIME)`), so a late wake-up is never carried into the next period.
//!
//! It sleeps to [`SPIN_BEFORE_DUE_S`] before the deadline and spins the rest: a core woken from
//! idle answers late (measured at 1 kHz under SCHED_FIFO on an idle machine: 6–86 misses in
//! 6 000 steps sleeping to the deadline, 1 with the spin). Under SCHED_FIFO the spin is at most
//! a quarter of the period: a real-time task that spins all the time is throttled
//! (`sched_rt_runtime_us`: 950 ms of each second), which stalled a 4 kHz loop that spun for
//! 54 ms. Without SCHED_FIFO (the system refused: no CAP_SYS_NICE, an rtprio limit of 0) the loop
//! competes with whatever else runs (measured beside `stress-ng --cpu 0`: 429 misses in 6 000
//! steps, none under SCHED_FIFO; docs/live.md). What was granted is reported ([`Scheduling`]),
//! never a failure.

use crate::histogram::Histogram;
use std::time::{Duration, Instant};

/// Without real-time scheduling, how long before a step is due the paced loop stops sleeping
/// and spins, s (a normal thread's sleep wakes up to about 0.1 ms late on a loaded machine).
pub const SPIN_BEFORE_DUE_S: f64 = 3e-4;

/// The default SCHED_FIFO priority of the paced loop (ros2_control's for its control loop).
pub const DEFAULT_RT_PRIORITY: u8 = 50;

/// What the paced loop asks of the system.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealtimeRequest {
    /// SCHED_FIFO at this priority (1–99; `None`: the normal scheduler).
    pub priority: Option<u8>,
    /// Pin the loop's thread to this core.
    pub cpu: Option<usize>,
    /// Lock the process's memory (`mlockall`): no page fault in the loop.
    pub lock_memory: bool,
}

impl Default for RealtimeRequest {
    fn default() -> Self {
        Self {
            priority: Some(DEFAULT_RT_PRIORITY),
            cpu: None,
            lock_memory: true,
        }
    }
}

/// What the system granted the loop (the summary says it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Scheduling {
    /// SCHED_FIFO's priority when granted.
    pub fifo_priority: Option<u8>,
    /// Memory locked.
    pub memory_locked: bool,
    /// The core the loop is pinned to.
    pub cpu: Option<usize>,
}

/// What [`request_realtime`] got, and what it was refused, each part in words (a warning, never
/// a failure).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Granted {
    /// What the loop has.
    pub scheduling: Scheduling,
    /// What was asked and refused, and why.
    pub refused: Vec<String>,
}

impl Scheduling {
    /// One line: `SCHED_FIFO 50, memory locked, on core 1` or `the normal scheduler (…)`.
    pub fn describe(&self) -> String {
        let mut parts = vec![match self.fifo_priority {
            Some(p) => format!("SCHED_FIFO {p}"),
            None => "the normal scheduler".into(),
        }];
        if self.memory_locked {
            parts.push("memory locked".into());
        }
        if let Some(c) = self.cpu {
            parts.push(format!("on core {c}"));
        }
        parts.join(", ")
    }
}

/// Asks the system for `req` for the calling thread (and, for the memory, the process). Each
/// part the system refuses is said in [`Granted::refused`]; the rest is kept.
pub fn request_realtime(req: &RealtimeRequest) -> Granted {
    let mut got = Granted::default();
    #[cfg(target_os = "linux")]
    {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue,
            ThreadSchedulePolicy, set_thread_priority_and_policy, thread_native_id,
        };
        if let Some(cpu) = req.cpu {
            let mut set = nix::sched::CpuSet::new();
            match set
                .set(cpu)
                .and_then(|()| nix::sched::sched_setaffinity(nix::unistd::Pid::from_raw(0), &set))
            {
                Ok(()) => got.scheduling.cpu = Some(cpu),
                Err(e) => got.refused.push(format!("core {cpu}: {}", e.desc())),
            }
        }
        if req.lock_memory {
            use nix::sys::mman::{MlockAllFlags, mlockall};
            match mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
                Ok(()) => got.scheduling.memory_locked = true,
                Err(e) => got.refused.push(format!(
                    "locked memory: {} (RLIMIT_MEMLOCK, `ulimit -l`)",
                    e.desc()
                )),
            }
        }
        if let Some(p) = req.priority {
            let priority = ThreadPriorityValue::try_from(p)
                .map(ThreadPriority::Crossplatform)
                .map_err(|e| e.to_string());
            let policy = ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo);
            match priority.and_then(|pr| {
                set_thread_priority_and_policy(thread_native_id(), pr, policy)
                    .map_err(|e| format!("{e:?}"))
            }) {
                Ok(()) => got.scheduling.fifo_priority = Some(p),
                Err(e) => got.refused.push(format!(
                    "SCHED_FIFO {p}: {e} (needs CAP_SYS_NICE or an rtprio limit, `ulimit -r`, of at least {p})"
                )),
            }
        }
    }
    #[cfg(not(target_os = "linux"))]
    {
        if req.priority.is_some() || req.cpu.is_some() || req.lock_memory {
            got.refused
                .push("real-time scheduling: only on Linux here".into());
        }
    }
    got
}

/// The scheduling policy the calling thread has now, as the system reports it (for the tests
/// that check [`request_realtime`] says the truth): SCHED_FIFO's priority, if it is that.
pub fn current_fifo_priority() -> Option<u8> {
    #[cfg(target_os = "linux")]
    {
        use thread_priority::{
            RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, thread_native_id,
            thread_schedule_policy_param,
        };
        match thread_schedule_policy_param(thread_native_id()) {
            Ok((ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo), params)) => {
                u8::try_from(params.sched_priority).ok()
            }
            _ => None,
        }
    }
    #[cfg(not(target_os = "linux"))]
    None
}

/// How a run paced to the wall clock kept its period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealtimeStats {
    /// The loop's period, from one step's start to the next's, s: p50, p99 and the largest.
    pub period_s: [f64; 3],
    /// Steps that ended after the next was due: the loop could not keep up there.
    pub deadline_misses: u64,
    /// The latest a step ended after the next was due, s (0: never late).
    pub worst_lateness_s: f64,
    /// What the system granted the loop.
    pub scheduling: Scheduling,
}

/// The paced loop's clock (see the module docs).
#[derive(Debug)]
pub struct Pacer {
    period: Duration,
    scheduling: Scheduling,
    /// The monotonic clock at the first step.
    epoch: Option<Duration>,
    last_start: Option<Instant>,
    periods: Histogram,
    misses: u64,
    worst: f64,
}

/// The monotonic clock (CLOCK_MONOTONIC, as `Instant` on Linux), as a duration since its zero.
fn monotonic_now() -> Duration {
    #[cfg(target_os = "linux")]
    {
        nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
            .map(Duration::from)
            .unwrap_or_default()
    }
    #[cfg(not(target_os = "linux"))]
    {
        use std::sync::OnceLock;
        static ZERO: OnceLock<Instant> = OnceLock::new();
        ZERO.get_or_init(Instant::now).elapsed()
    }
}

impl Pacer {
    /// A clock of `period` per step, for a loop that has `scheduling`.
    pub fn new(period: Duration, scheduling: Scheduling) -> Self {
        Self {
            period,
            scheduling,
            epoch: None,
            last_start: None,
            // 1 µs bins up to 100 ms.
            periods: Histogram::new(1e-6, 100_000),
            misses: 0,
            worst: 0.0,
        }
    }

    /// A step starts: its period since the last one's start is counted (the clock starts at the
    /// first step).
    pub fn step_starts(&mut self) {
        let now = Instant::now();
        self.epoch.get_or_insert_with(monotonic_now);
        if let Some(last) = self.last_start {
            self.periods.push(now.duration_since(last).as_secs_f64());
        }
        self.last_start = Some(now);
    }

    /// `done` steps are done: waits until the next is due (counting a miss when it already is).
    pub fn wait_for(&mut self, done: u64) {
        let Some(epoch) = self.epoch else { return };
        let due = epoch + self.period * u32::try_from(done).unwrap_or(u32::MAX);
        let now = monotonic_now();
        if now > due {
            let late = (now - due).as_secs_f64();
            if self.misses == 0 {
                use std::io::Write as _;
                // Never a panic for a closed stderr.
                let _ = writeln!(
                    std::io::stderr(),
                    "warning: the loop fell behind real time at step {done} ({:.2} ms late): it keeps going and counts the steps that end late",
                    late * 1e3
                );
            }
            self.misses += 1;
            self.worst = self.worst.max(late);
            return;
        }
        // Sleep to the absolute deadline less a short spin: a core woken from idle answers late
        // (measured at 1 kHz idle under SCHED_FIFO: 6–86 misses in 6 000 steps sleeping to the
        // deadline, against 2 spinning its last 0.3 ms). Under SCHED_FIFO the spin is at most a
        // quarter of the period, so a 4 kHz loop is never throttled for spinning.
        let spin = if self.scheduling.fifo_priority.is_some() {
            Duration::from_secs_f64(SPIN_BEFORE_DUE_S).min(self.period / 4)
        } else {
            Duration::from_secs_f64(SPIN_BEFORE_DUE_S)
        };
        if let Some(wake) = due.checked_sub(spin)
            && wake > now
        {
            sleep_until(wake);
        }
        while monotonic_now() < due {
            std::hint::spin_loop();
        }
    }

    /// The period kept so far (`None` before two steps: no period yet).
    pub fn stats(&self) -> Option<RealtimeStats> {
        (self.periods.count() > 0).then(|| RealtimeStats {
            period_s: self.periods.summary(),
            deadline_misses: self.misses,
            worst_lateness_s: self.worst,
            scheduling: self.scheduling,
        })
    }
}

/// Sleeps until the monotonic clock reads `due` (an absolute deadline: interrupted sleeps resume
/// to the same instant).
fn sleep_until(due: Duration) {
    #[cfg(target_os = "linux")]
    {
        use nix::time::{ClockId, ClockNanosleepFlags, clock_nanosleep};
        let at = nix::sys::time::TimeSpec::from(due);
        while let Err(nix::errno::Errno::EINTR) = clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &at,
        ) {}
    }
    #[cfg(not(target_os = "linux"))]
    {
        let now = monotonic_now();
        if let Some(wait) = due.checked_sub(now) {
            std::thread::sleep(wait);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_paced_loop_keeps_its_period_on_average_and_counts_its_misses() {
        // Not a timing test of the machine: 20 steps of 2 ms must take at least 38 ms of wall
        // clock (the deadlines are absolute), and a step made late on purpose is a miss.
        let mut pacer = Pacer::new(Duration::from_millis(2), Scheduling::default());
        let t0 = Instant::now();
        for done in 1..=20u64 {
            pacer.step_starts();
            if done == 10 {
                std::thread::sleep(Duration::from_millis(5));
            }
            pacer.wait_for(done);
        }
        assert!(
            t0.elapsed() >= Duration::from_millis(38),
            "{:?}",
            t0.elapsed()
        );
        let s = pacer.stats().expect("periods");
        assert!(
            s.deadline_misses >= 1 && s.worst_lateness_s >= 0.002,
            "{s:?}"
        );
    }

    #[test]
    fn what_was_granted_is_what_the_system_reports() {
        // On a thread of its own: a granted SCHED_FIFO must not outlive the test.
        std::thread::spawn(|| {
            let got = request_realtime(&RealtimeRequest {
                priority: Some(10),
                cpu: Some(0),
                lock_memory: false,
            });
            assert_eq!(
                got.scheduling.fifo_priority,
                current_fifo_priority(),
                "{got:?}"
            );
            assert!(
                got.scheduling.fifo_priority.is_some()
                    || got.refused.iter().any(|r| r.contains("SCHED_FIFO")),
                "{got:?}"
            );
            let no = request_realtime(&RealtimeRequest {
                priority: None,
                cpu: Some(100_000),
                lock_memory: false,
            });
            assert!(
                no.scheduling.cpu.is_none() && no.refused.iter().any(|r| r.contains("core 100000")),
                "{no:?}"
            );
        })
        .join()
        .expect("joins");
    }
}
