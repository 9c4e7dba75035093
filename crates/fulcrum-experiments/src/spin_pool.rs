//! A batch of items worked on by the calling thread and helper threads that spin between
//! batches: the Python package's vector environment steps its worlds with it.
//!
//! A vector step is short (16 worlds ≈ 200 µs) and comes back-to-back from a Python loop.
//! Handing each one to a thread pool whose workers have gone to sleep costs a wake-up (measured
//! ≈ 80–90 µs here with rayon, ≈ 65 µs spawning a scoped thread), which ate the second core's
//! gain. The helpers keep spinning for a short while after each batch, so the next call finds
//! them awake; idle longer than that, they park (one wake-up, once).
//!
//! Each thread has a home range of the items (the caller the first, each helper the next) and
//! claims them one at a time from its front; a thread whose range is done takes the last item of
//! the range with the most left. So a core that runs slower (the cores of a virtual machine seldom
//! run at the same speed, and not at the same speed from one second to the next) takes fewer
//! items instead of holding the batch up, and each thread steps about the same items from one
//! batch to the next (their state stays in its core's cache). On a machine busy with other work,
//! where a helper gets no core, the others take its items: with none, a batch costs what it would
//! on one thread. Which thread works on an item never changes what `work` computes.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long a helper spins after a batch before parking: longer than a Python loop takes to
/// come back with the next step (tens of µs), short enough not to hold a core for long.
const IDLE_SPIN: Duration = Duration::from_micros(500);
/// How long the caller spins for the helpers' last items before yielding its core.
const WAIT_SPIN: Duration = Duration::from_micros(50);
/// The most helper threads a pool starts.
pub const MAX_HELPERS: usize = 255;

struct Shared<T> {
    items: Vec<Mutex<T>>,
    /// The unclaimed items of each thread's home range in this batch, `front..back`: the
    /// caller's first, then each helper's.
    unclaimed: Mutex<Vec<(usize, usize)>>,
    /// The home ranges, fixed for the pool's life.
    homes: Vec<(usize, usize)>,
    /// Items of the batch not yet finished.
    pending: AtomicUsize,
    /// Batches posted so far (a helper starts on a new one when this moves).
    posted: AtomicU64,
    /// The first panic of the batch (a broken invariant), as its message.
    panicked: Mutex<Option<String>>,
    quit: AtomicBool,
    work: fn(&mut T),
}

impl<T> Shared<T> {
    /// The next item for thread `me`: the front of its home range, else the back of the range
    /// with the most left.
    fn claim(&self, me: usize) -> Option<usize> {
        let mut u = self
            .unclaimed
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        let (front, back) = u[me];
        if front < back {
            u[me].0 += 1;
            return Some(front);
        }
        let (fullest, &(f, b)) = u.iter().enumerate().max_by_key(|(_, (f, b))| b - f)?;
        if f >= b {
            return None;
        }
        u[fullest].1 -= 1;
        Some(b - 1)
    }

    /// Claims and works on items until none is left.
    fn drain(&self, me: usize) {
        while let Some(k) = self.claim(me) {
            let mut item = self.items[k].lock().unwrap_or_else(PoisonError::into_inner);
            if let Err(p) = catch_unwind(AssertUnwindSafe(|| (self.work)(&mut item))) {
                let message = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "a panic without a message".into());
                self.panicked
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner)
                    .get_or_insert(message);
            }
            drop(item);
            self.pending.fetch_sub(1, Ordering::AcqRel);
        }
    }
}

/// Items and the threads that work on them; [`SpinPool::run`] puts every item through `work`.
pub struct SpinPool<T: Send + 'static> {
    shared: Arc<Shared<T>>,
    threads: Vec<JoinHandle<()>>,
}

impl<T: Send + 'static> SpinPool<T> {
    /// A pool over `items` worked on by `threads` threads in all: the caller and `threads − 1`
    /// helpers (at most one per item beyond the first, at most [`MAX_HELPERS`]); with 0 or 1 the
    /// caller works alone.
    pub fn new(items: Vec<T>, work: fn(&mut T), threads: usize) -> std::io::Result<Self> {
        let n = items.len();
        let helpers = threads
            .saturating_sub(1)
            .min(n.saturating_sub(1))
            .min(MAX_HELPERS);
        // Home ranges as even as they go: the first `n % parts` one item longer.
        let parts = helpers + 1;
        let mut homes = Vec::with_capacity(parts);
        let mut from = 0;
        for k in 0..parts {
            let len = n / parts + usize::from(k < n % parts);
            homes.push((from, from + len));
            from += len;
        }
        let shared = Arc::new(Shared {
            items: items.into_iter().map(Mutex::new).collect(),
            unclaimed: Mutex::new(vec![(0, 0); parts]),
            homes,
            pending: AtomicUsize::new(0),
            posted: AtomicU64::new(0),
            panicked: Mutex::new(None),
            quit: AtomicBool::new(false),
            work,
        });
        let mut pool = Self {
            shared,
            threads: Vec::with_capacity(helpers),
        };
        for me in 1..parts {
            let s = pool.shared.clone();
            // On an error the threads started so far are stopped by the pool's Drop.
            pool.threads.push(
                std::thread::Builder::new()
                    .name(format!("fulcrum-vector-{me}"))
                    .spawn(move || help(&s, me))?,
            );
        }
        Ok(pool)
    }

    /// The threads that work on a batch, the caller's included.
    pub fn threads(&self) -> usize {
        self.threads.len() + 1
    }

    /// The number of items.
    pub fn len(&self) -> usize {
        self.shared.items.len()
    }

    /// Whether the pool has no items.
    pub fn is_empty(&self) -> bool {
        self.shared.items.is_empty()
    }

    /// Item `k` (outside a batch nothing else holds it).
    pub fn item(&self, k: usize) -> MutexGuard<'_, T> {
        self.shared.items[k]
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
    }

    /// Every item through `work`, on this thread and the helpers; returns when all are done.
    /// `Err` carries the message of a panic in `work` (a broken invariant; that item's state is
    /// whatever the panic left).
    pub fn run(&self) -> Result<(), String> {
        let s = &self.shared;
        let n = s.items.len();
        s.pending.store(n, Ordering::Release);
        s.unclaimed
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .copy_from_slice(&s.homes);
        s.posted.fetch_add(1, Ordering::AcqRel);
        for t in &self.threads {
            t.thread().unpark();
        }
        s.drain(0);
        let start = Instant::now();
        let mut spins = 0u32;
        while s.pending.load(Ordering::Acquire) > 0 {
            spins = spins.wrapping_add(1);
            // The clock is read every 64 spins (a read costs about as much as the spin).
            if !spins.is_multiple_of(64) || start.elapsed() < WAIT_SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        }
        match s
            .panicked
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .take()
        {
            Some(message) => Err(message),
            None => Ok(()),
        }
    }
}

fn help<T>(s: &Shared<T>, me: usize) {
    let mut seen = 0;
    loop {
        let idle_since = Instant::now();
        let mut spins = 0u32;
        loop {
            if s.quit.load(Ordering::Acquire) {
                return;
            }
            if s.posted.load(Ordering::Acquire) > seen {
                break;
            }
            spins = spins.wrapping_add(1);
            if !spins.is_multiple_of(64) || idle_since.elapsed() < IDLE_SPIN {
                std::hint::spin_loop();
            } else {
                std::thread::park_timeout(Duration::from_millis(50));
            }
        }
        seen = s.posted.load(Ordering::Acquire);
        s.drain(me);
    }
}

impl<T: Send + 'static> Drop for SpinPool<T> {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        for t in self.threads.drain(..) {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn double(v: &mut (u64, u64)) {
        v.1 = 2 * v.0;
    }

    #[test]
    fn every_item_once_per_batch_on_any_number_of_threads() {
        // More threads than cores and than items, too: the pool caps them and stays correct.
        for (threads, expected) in [(0, 1), (1, 1), (2, 2), (3, 3), (5, 5), (64, 37)] {
            let pool =
                SpinPool::new((0..37).map(|k| (k, 0)).collect(), double, threads).expect("a pool");
            assert_eq!(pool.threads(), expected);
            for round in 0..200u64 {
                for k in 0..pool.len() {
                    pool.item(k).0 = k as u64 + round;
                }
                pool.run().expect("no panic");
                for k in 0..pool.len() {
                    assert_eq!(pool.item(k).1, 2 * (k as u64 + round));
                }
            }
        }
    }

    fn boom(v: &mut u32) {
        *v += 1;
        assert!(*v != 3, "item reached three");
    }

    #[test]
    fn a_panic_is_returned_and_the_others_still_run() {
        let pool = SpinPool::new(vec![0, 2, 5], boom, 3).expect("a pool");
        let e = pool.run().expect_err("the panic");
        assert!(e.contains("item reached three"), "{e}");
        assert_eq!((0..3).map(|k| *pool.item(k)).collect::<Vec<_>>(), [1, 3, 6]);
        pool.run().expect("no panic");
        assert_eq!((0..3).map(|k| *pool.item(k)).collect::<Vec<_>>(), [2, 4, 7]);
    }
}
