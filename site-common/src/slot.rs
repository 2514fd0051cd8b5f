//! A latest-value slot: Zenoh callbacks store, the control loop loads, and the loop never
//! waits, allocates or sees a half-written value.
//!
//! It is a triple buffer (three copies of the value; the writer fills the one it owns and swaps
//! it with the "middle" one in a single atomic exchange; the reader swaps the middle one with
//! the one it owns when the middle one is fresh). Written in safe Rust: each copy sits in a
//! `Mutex`, used only as a checked ownership cell. The exchange protocol gives every copy
//! exactly one owner at a time, so the reader's `try_lock` on its copy always succeeds at once
//! (one uncontended atomic operation) and never waits; if it ever failed, that would be a bug
//! in this module, and `load` would report no value rather than block or tear.
//!
//! Writers (Zenoh callbacks, possibly on several threads) serialize among themselves on a
//! writer mutex; that wait is on Zenoh's threads, never the loop's. Only one thread should
//! call [`LatestSlot::load`] at a time (the loop); a second concurrent reader gets `None`.

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard, TryLockError};

/// Bit of `middle` telling that the middle copy holds a store the reader has not taken.
const FRESH: usize = 0b100;
/// Bits of `middle` holding the index of the middle copy.
const INDEX: usize = 0b011;

/// One copy: the value and its version (the number of the store that wrote it).
type Copy3<T> = Mutex<Option<(T, u64)>>;

/// What the writers share: the index of the copy they own, and the store count.
#[derive(Debug)]
struct WriterSide {
    back: usize,
    stores: u64,
}

/// Latest-value slot. See the module documentation.
#[derive(Debug)]
pub struct LatestSlot<T: Copy> {
    copies: [Copy3<T>; 3],
    /// Index of the middle copy, with [`FRESH`].
    middle: AtomicUsize,
    /// Index of the reader's copy (only the reader touches it; atomic for `&self`).
    front: AtomicUsize,
    writer: Mutex<WriterSide>,
    /// Guards `front` against a second concurrent reader (a usage error; see the module doc).
    reading: Mutex<()>,
    /// Number of stores so far (also readable without loading).
    stores: AtomicU64,
}

/// Locks `m` if it is free, ignoring poisoning (a `Copy` assignment cannot panic, so a
/// poisoned copy still holds a whole value).
fn try_own<T>(m: &Mutex<T>) -> Option<MutexGuard<'_, T>> {
    match m.try_lock() {
        Ok(g) => Some(g),
        Err(TryLockError::Poisoned(p)) => Some(p.into_inner()),
        Err(TryLockError::WouldBlock) => None,
    }
}

/// Locks `m`, waiting if needed (writer side only), ignoring poisoning.
fn own<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

impl<T: Copy> Default for LatestSlot<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy> LatestSlot<T> {
    /// An empty slot. (Allocation-free; the sites put it in an `Arc` at start-up.)
    pub const fn new() -> Self {
        Self {
            copies: [Mutex::new(None), Mutex::new(None), Mutex::new(None)],
            middle: AtomicUsize::new(1),
            front: AtomicUsize::new(0),
            writer: Mutex::new(WriterSide { back: 2, stores: 0 }),
            reading: Mutex::new(()),
            stores: AtomicU64::new(0),
        }
    }

    /// Stores `value` as the latest. Called from Zenoh callbacks; waits only for other writers.
    pub fn store(&self, value: T) {
        let mut w = own(&self.writer);
        let version = w.stores + 1;
        {
            // The writers' copy is owned by whoever holds `writer`: never contended.
            let Some(mut copy) = try_own(&self.copies[w.back]) else {
                return;
            };
            *copy = Some((value, version));
        }
        w.stores = version;
        // Publish the filled copy as the middle one and take the old middle one as ours.
        let old = self.middle.swap(w.back | FRESH, Ordering::AcqRel);
        w.back = old & INDEX;
        self.stores.store(version, Ordering::Release);
    }

    /// The latest stored value and its version (1 for the first store, +1 per store), or `None`
    /// before the first store. Never waits; never allocates.
    pub fn load(&self) -> Option<(T, u64)> {
        let _reader = try_own(&self.reading)?;
        let mut front = self.front.load(Ordering::Relaxed);
        if self.middle.load(Ordering::Acquire) & FRESH != 0 {
            let old = self.middle.swap(front, Ordering::AcqRel);
            front = old & INDEX;
            self.front.store(front, Ordering::Relaxed);
        }
        let copy = try_own(&self.copies[front])?;
        *copy
    }

    /// Number of stores so far (the version the next fresh `load` will return at least).
    pub fn stores(&self) -> u64 {
        self.stores.load(Ordering::Acquire)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_then_latest_with_versions() {
        let s = LatestSlot::<u32>::new();
        assert_eq!(s.load(), None);
        s.store(7);
        assert_eq!(s.load(), Some((7, 1)));
        assert_eq!(s.load(), Some((7, 1)), "a load does not consume");
        s.store(8);
        s.store(9);
        assert_eq!(s.load(), Some((9, 3)));
        assert_eq!(s.stores(), 3);
    }
}
