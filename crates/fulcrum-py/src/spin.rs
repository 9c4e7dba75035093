//! A helper thread that spins between jobs, for the vector environment's step.
//!
//! A vector step is short (16 worlds ≈ 200 µs) and comes back-to-back from a Python loop.
//! Handing each one to a thread pool whose workers have gone to sleep costs a wake-up (measured
//! ≈ 80–90 µs here with rayon, ≈ 65 µs spawning a scoped thread), which ate the second core's
//! gain. This helper keeps spinning for a short while after each job, so the next call finds it
//! awake; idle longer than that, it parks (one wake-up, once).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

type Job = Box<dyn FnOnce() + Send>;

/// How long the helper (and the caller, waiting for it) spins before parking (or yielding).
const SPIN: Duration = Duration::from_millis(2);

struct Shared {
    job: Mutex<Option<Job>>,
    posted: AtomicU64,
    finished: AtomicU64,
    quit: AtomicBool,
}

/// One helper thread; [`SpinWorker::join`] runs a job on it while the caller runs another.
pub(crate) struct SpinWorker {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl SpinWorker {
    pub(crate) fn new() -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            job: Mutex::new(None),
            posted: AtomicU64::new(0),
            finished: AtomicU64::new(0),
            quit: AtomicBool::new(false),
        });
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name("fulcrum-vector".into())
            .spawn(move || work(&s))?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    /// Runs `there` on the helper and `here` on this thread, and returns both results (`None`
    /// for `there` if it panicked: a broken invariant, reported by the caller).
    pub(crate) fn join<A: Send + 'static, B>(
        &self,
        there: impl FnOnce() -> A + Send + 'static,
        here: impl FnOnce() -> B,
    ) -> (Option<A>, B) {
        let out: Arc<Mutex<Option<A>>> = Arc::new(Mutex::new(None));
        let slot = out.clone();
        *self
            .shared
            .job
            .lock()
            .unwrap_or_else(PoisonError::into_inner) = Some(Box::new(move || {
            let a = there();
            *slot.lock().unwrap_or_else(PoisonError::into_inner) = Some(a);
        }));
        let seq = self.shared.posted.fetch_add(1, Ordering::AcqRel) + 1;
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
        let b = here();
        let start = Instant::now();
        while self.shared.finished.load(Ordering::Acquire) < seq {
            if start.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        let a = out.lock().unwrap_or_else(PoisonError::into_inner).take();
        (a, b)
    }
}

fn work(s: &Shared) {
    let mut seen = 0;
    loop {
        let idle_since = Instant::now();
        loop {
            if s.quit.load(Ordering::Acquire) {
                return;
            }
            if s.posted.load(Ordering::Acquire) > seen {
                break;
            }
            if idle_since.elapsed() < SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(Duration::from_millis(50));
            }
        }
        // One job in flight at a time: `join` waits for it before posting the next.
        seen = s.posted.load(Ordering::Acquire);
        let job = s.job.lock().unwrap_or_else(PoisonError::into_inner).take();
        if let Some(job) = job {
            let _ = catch_unwind(AssertUnwindSafe(job));
        }
        s.finished.store(seen, Ordering::Release);
    }
}

impl Drop for SpinWorker {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}
