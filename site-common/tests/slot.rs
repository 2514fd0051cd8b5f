//! LatestSlot under concurrent writers and a reader: every value read is whole (its fields
//! agree), versions never go back, and the reader ends on the last store.

// Helpers outside #[test] functions may unwrap too: a failure there is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use teleop_site::LatestSlot;

/// A value whose fields must agree: `words[i] == stamp + i`, `neg == !stamp`, `f == stamp`.
#[derive(Clone, Copy, Debug)]
struct Witness {
    writer: u64,
    stamp: u64,
    words: [u64; 24],
    neg: u64,
    f: f64,
}

impl Witness {
    fn new(writer: u64, stamp: u64) -> Self {
        let mut words = [0; 24];
        for (i, w) in words.iter_mut().enumerate() {
            *w = stamp.wrapping_add(i as u64);
        }
        Self {
            writer,
            stamp,
            words,
            neg: !stamp,
            f: stamp as f64,
        }
    }

    fn is_whole(&self) -> bool {
        self.neg == !self.stamp
            && self.f == self.stamp as f64
            && self
                .words
                .iter()
                .enumerate()
                .all(|(i, &w)| w == self.stamp.wrapping_add(i as u64))
    }
}

#[test]
fn one_writer_one_reader_never_tears_and_versions_match_stores() {
    // The writer stores until the reader has seen this many fresh values, so the two really
    // overlap however the threads are scheduled.
    const FRESH_WANTED: u64 = 20_000;
    let slot = Arc::new(LatestSlot::<Witness>::new());
    let enough = Arc::new(AtomicBool::new(false));
    let writer = {
        let (slot, enough) = (Arc::clone(&slot), Arc::clone(&enough));
        std::thread::spawn(move || {
            let mut k = 0;
            while !enough.load(Ordering::Acquire) {
                k += 1;
                slot.store(Witness::new(0, k));
            }
            k
        })
    };
    let (mut reads, mut last_version, mut fresh) = (0u64, 0u64, 0u64);
    while fresh < FRESH_WANTED {
        if let Some((w, version)) = slot.load() {
            reads += 1;
            assert!(w.is_whole(), "torn read: {w:?}");
            // One writer storing stamps 1, 2, …: the version is the stamp.
            assert_eq!(w.stamp, version);
            assert!(version >= last_version, "version went back");
            if version > last_version {
                fresh += 1;
            }
            last_version = version;
        }
    }
    enough.store(true, Ordering::Release);
    let stored = writer.join().unwrap();
    let (w, v) = slot.load().unwrap();
    assert_eq!(
        (w.stamp, v),
        (stored, stored),
        "the last store is the one left"
    );
    assert!(reads >= fresh && stored >= fresh);
}

#[test]
fn several_writers_never_tear_and_versions_only_grow() {
    const WRITERS: u64 = 3;
    const N: u64 = 50_000;
    let slot = Arc::new(LatestSlot::<Witness>::new());
    let writers: Vec<_> = (0..WRITERS)
        .map(|id| {
            let slot = Arc::clone(&slot);
            std::thread::spawn(move || {
                for k in 1..=N {
                    slot.store(Witness::new(id, k * 7 + id));
                }
            })
        })
        .collect();
    let mut last_version = 0;
    let mut last_stamp = [0u64; WRITERS as usize];
    let mut fresh = 0u64;
    while slot.stores() < WRITERS * N {
        if let Some((w, version)) = slot.load() {
            assert!(w.is_whole(), "torn read: {w:?}");
            assert!(version >= last_version);
            fresh += u64::from(version > last_version);
            last_version = version;
            // Each writer's own stamps rise, so a writer's value seen later is never older.
            let seen = &mut last_stamp[w.writer as usize];
            assert!(w.stamp >= *seen, "writer {} went back", w.writer);
            *seen = w.stamp;
        }
    }
    for w in writers {
        w.join().unwrap();
    }
    assert_eq!(slot.load().unwrap().1, WRITERS * N);
    eprintln!(
        "{fresh} fresh values read while {WRITERS} writers stored {}",
        WRITERS * N
    );
}
