//! A batch of items worked on by the calling thread and one helper thread that spins between
//! batches: the Python package's vector environment steps its worlds with it.
//!
//! A vector step is short (16 worlds ≈ 200 µs) and comes back-to-back from a Python loop.
//! Handing each one to a thread pool whose workers have gone to sleep costs a wake-up (measured
//! ≈ 80–90 µs here with rayon, ≈ 65 µs spawning a scoped thread), which ate the second core's
//! gain. The helper keeps spinning for a short while after each batch, so the next call finds it
//! awake; idle longer than that, it parks (one wake-up, once).
//!
//! The items are claimed one at a time, the caller from the front and the helper from the back,
//! until they meet: a core that runs slower (the two cores of a virtual machine seldom run at the
//! same speed, and not at the same speed from one second to the next) takes fewer items instead
//! of holding the batch up, and each thread keeps stepping about the same items from one batch to
//! the next (their state stays in its core's cache). On a machine busy with other work, where the
//! helper gets no core, the caller claims every item: a batch costs what it would on one thread.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long the helper spins after a batch before parking: longer than a Python loop takes to
/// come back with the next step (tens of µs), short enough not to hold a core for long.
const IDLE_SPIN: Duration = Duration::from_micros(500);
/// How long the caller spins for the helper's last item before yielding its core.
const WAIT_SPIN: Duration = Duration::from_micros(50);

struct Shared<T> {
    items: Vec<Mutex<T>>,
    /// The unclaimed items of the batch: `front..back`.
    unclaimed: Mutex<(usize, usize)>,
    /// Items of the batch not yet finished.
    pending: AtomicUsize,
    /// Batches posted so far (the helper starts on a new one when this moves).
    posted: AtomicU64,
    /// The first panic of the batch (a broken invariant), as its message.
    panicked: Mutex<Option<String>>,
    quit: AtomicBool,
    work: fn(&mut T),
}

impl<T> Shared<T> {
    fn claim(&self, from_front: bool) -> Option<usize> {
        let mut u = self
            .unclaimed
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        if u.0 >= u.1 {
            return None;
        }
        Some(if from_front {
            u.0 += 1;
            u.0 - 1
        } else {
            u.1 -= 1;
            u.1
        })
    }

    /// Claims and works on items until none is left.
    fn drain(&self, from_front: bool) {
        while let Some(k) = self.claim(from_front) {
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
    thread: Option<JoinHandle<()>>,
}

impl<T: Send + 'static> SpinPool<T> {
    /// A pool over `items`; with `helper` (and more than one item), a helper thread shares each
    /// batch with the caller, else the caller works alone.
    pub fn new(items: Vec<T>, work: fn(&mut T), helper: bool) -> std::io::Result<Self> {
        let helper = helper && items.len() > 1;
        let shared = Arc::new(Shared {
            items: items.into_iter().map(Mutex::new).collect(),
            unclaimed: Mutex::new((0, 0)),
            pending: AtomicUsize::new(0),
            posted: AtomicU64::new(0),
            panicked: Mutex::new(None),
            quit: AtomicBool::new(false),
            work,
        });
        let thread = if helper {
            let s = shared.clone();
            Some(
                std::thread::Builder::new()
                    .name("fulcrum-vector".into())
                    .spawn(move || help(&s))?,
            )
        } else {
            None
        };
        Ok(Self { shared, thread })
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

    /// Every item through `work`, on this thread and the helper; returns when all are done.
    /// `Err` carries the message of a panic in `work` (a broken invariant; that item's state is
    /// whatever the panic left).
    pub fn run(&self) -> Result<(), String> {
        let s = &self.shared;
        let n = s.items.len();
        s.pending.store(n, Ordering::Release);
        *s.unclaimed.lock().unwrap_or_else(PoisonError::into_inner) = (0, n);
        s.posted.fetch_add(1, Ordering::AcqRel);
        if let Some(t) = &self.thread {
            t.thread().unpark();
        }
        s.drain(true);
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

fn help<T>(s: &Shared<T>) {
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
        s.drain(false);
    }
}

impl<T: Send + 'static> Drop for SpinPool<T> {
    fn drop(&mut self) {
        self.shared.quit.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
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
    fn every_item_once_per_batch_with_and_without_helper() {
        for helper in [false, true] {
            let pool =
                SpinPool::new((0..37).map(|k| (k, 0)).collect(), double, helper).expect("a pool");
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
        let pool = SpinPool::new(vec![0, 2, 5], boom, true).expect("a pool");
        let e = pool.run().expect_err("the panic");
        assert!(e.contains("item reached three"), "{e}");
        assert_eq!((0..3).map(|k| *pool.item(k)).collect::<Vec<_>>(), [1, 3, 6]);
        pool.run().expect("no panic");
        assert_eq!((0..3).map(|k| *pool.item(k)).collect::<Vec<_>>(), [2, 4, 7]);
    }
}
