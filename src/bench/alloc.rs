//! A counting global allocator for the bench: the binary installs it (`src/main.rs`), the bench
//! switches counting on around the timed steps and reads how many allocations happened. While
//! counting is off, each allocation costs one relaxed atomic load more than the system allocator.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};

static ON: AtomicBool = AtomicBool::new(false);
static COUNT: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);

/// The system allocator, counting allocations and reallocations while [`Counter`] is active.
pub struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if ON.load(Relaxed) {
            COUNT.fetch_add(1, Relaxed);
            BYTES.fetch_add(layout.size() as u64, Relaxed);
        }
        System.alloc(layout)
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        if ON.load(Relaxed) {
            COUNT.fetch_add(1, Relaxed);
            BYTES.fetch_add(layout.size() as u64, Relaxed);
        }
        System.alloc_zeroed(layout)
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if ON.load(Relaxed) {
            COUNT.fetch_add(1, Relaxed);
            BYTES.fetch_add(new_size as u64, Relaxed);
        }
        System.realloc(ptr, layout, new_size)
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout)
    }
}

/// Counts allocations (all threads) between [`Counter::start`] and [`Counter::stop`].
pub struct Counter {
    count0: u64,
    bytes0: u64,
}

impl Counter {
    pub fn start() -> Self {
        ON.store(true, Relaxed);
        Counter {
            count0: COUNT.load(Relaxed),
            bytes0: BYTES.load(Relaxed),
        }
    }
    /// `(allocations, bytes requested)` since [`Self::start`].
    pub fn stop(self) -> (u64, u64) {
        let r = (
            COUNT.load(Relaxed) - self.count0,
            BYTES.load(Relaxed) - self.bytes0,
        );
        ON.store(false, Relaxed);
        r
    }
}

/// True when [`Counting`] is the global allocator of this process (checked by allocating).
pub fn installed() -> bool {
    let c = Counter::start();
    let b = std::hint::black_box(Box::new(7u64));
    drop(b);
    c.stop().0 > 0
}
