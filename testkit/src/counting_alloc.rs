//! A counting global allocator for the no-allocation tests and benches: it forwards to the
//! system allocator and counts the allocations (and reallocations) of the calling thread only,
//! so other threads (Zenoh's, the test harness's) do not disturb the count.
//!
//! A test or bench that counts declares it as its binary's allocator with
//! [`crate::counting_allocator!`] (declared here instead, every binary linking testkit would
//! count):
//!
//! ```ignore
//! testkit::counting_allocator!();
//! use testkit::counting_alloc::allocations;
//! ```

// A global allocator is an `unsafe impl`; it only forwards to the system allocator.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// The allocator: the system's, counting.
#[derive(Debug)]
pub struct Counting;

thread_local! {
    // `const` initialization: no lazy setup, so using it inside the allocator cannot recurse.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Declares [`Counting`] the global allocator of the binary it is written in (a test or
/// bench file: only a binary's own crate should choose its allocator).
#[macro_export]
macro_rules! counting_allocator {
    () => {
        #[global_allocator]
        static COUNTING_ALLOCATOR: $crate::counting_alloc::Counting =
            $crate::counting_alloc::Counting;
    };
}

/// Allocations made by this thread so far.
pub fn count() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// Allocations made by this thread while running `f`, and its result.
pub fn allocations<T>(f: impl FnOnce() -> T) -> (u64, T) {
    let before = count();
    let out = f();
    (count() - before, out)
}
