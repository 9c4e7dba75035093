//! A helper thread that spins between jobs, for the vector environment's step.
//!
//! A vector step is short (16 worlds ≈ 200 µs) and comes back-to-back from a Python loop.
//! Handing each one to a thread pool whose workers have gone to sleep costs a wake-up (measured
//! ≈ 80–90 µs here with rayon, ≈ 65 µs spawning a scoped thread), which ate the second core's
//! gain. This helper keeps spinning for a short while after each job, so the next call finds it
//! awake; idle longer than that, it parks (one wake-up, once). The helper's share comes in small
//! jobs that the caller takes over when the helper has not started them: on a machine busy with
//! other work (the helper gets no core), a step costs what it would on one thread.

use std::collections::VecDeque;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

type Job = Box<dyn FnOnce() + Send>;

/// How long the helper spins after a batch before parking: longer than a Python loop takes to
/// come back with the next step (tens of µs), short enough not to hold a core for long.
const IDLE_SPIN: Duration = Duration::from_micros(500);
/// How long the caller spins for the helper's last job before yielding its core.
const WAIT_SPIN: Duration = Duration::from_micros(50);

struct Shared {
    /// The batch's jobs not yet started; the helper and the caller both take from the front.
    jobs: Mutex<VecDeque<Job>>,
    /// Jobs of the batch not yet finished.
    pending: AtomicUsize,
    posted: AtomicU64,
    quit: AtomicBool,
}

/// One helper thread; [`SpinWorker::run_all`] shares a batch of jobs between it and the caller.
pub(crate) struct SpinWorker {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl SpinWorker {
    pub(crate) fn new() -> std::io::Result<Self> {
        let shared = Arc::new(Shared {
            jobs: Mutex::new(VecDeque::new()),
            pending: AtomicUsize::new(0),
            posted: AtomicU64::new(0),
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

    /// Runs `here` on this thread while the helper starts on `jobs`; then this thread takes
    /// the jobs the helper has not started (on a machine busy with other work the helper may
    /// get no core: the batch then costs what it would on this thread alone). Returns each
    /// job's result in order (`None` if it panicked: a broken invariant) and `here`'s.
    pub(crate) fn run_all<A: Send + 'static, B>(
        &self,
        jobs: Vec<Box<dyn FnOnce() -> A + Send>>,
        here: impl FnOnce() -> B,
    ) -> (Vec<Option<A>>, B) {
        let n = jobs.len();
        let out: Arc<Mutex<Vec<Option<A>>>> = Arc::new(Mutex::new((0..n).map(|_| None).collect()));
        self.shared.pending.store(n, Ordering::Release);
        {
            let mut queue = self
                .shared
                .jobs
                .lock()
                .unwrap_or_else(PoisonError::into_inner);
            for (k, job) in jobs.into_iter().enumerate() {
                let slot = out.clone();
                let shared = self.shared.clone();
                queue.push_back(Box::new(move || {
                    let a = catch_unwind(AssertUnwindSafe(job)).ok();
                    slot.lock().unwrap_or_else(PoisonError::into_inner)[k] = a;
                    shared.pending.fetch_sub(1, Ordering::AcqRel);
                }));
            }
        }
        self.shared.posted.fetch_add(1, Ordering::AcqRel);
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
        let b = here();
        while let Some(job) = self.take() {
            job();
        }
        let start = Instant::now();
        while self.shared.pending.load(Ordering::Acquire) > 0 {
            if start.elapsed() < WAIT_SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        let results = std::mem::take(&mut *out.lock().unwrap_or_else(PoisonError::into_inner));
        (results, b)
    }

    fn take(&self) -> Option<Job> {
        self.shared
            .jobs
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .pop_front()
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
            if idle_since.elapsed() < IDLE_SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(Duration::from_millis(50));
            }
        }
        seen = s.posted.load(Ordering::Acquire);
        loop {
            let job = s
                .jobs
                .lock()
                .unwrap_or_else(PoisonError::into_inner)
                .pop_front();
            match job {
                Some(job) => job(),
                None => break,
            }
        }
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
