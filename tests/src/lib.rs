//! Shared helpers of Ringside's end-to-end tests: where the real captures are, and a
//! skip message when they are not.
//!
//! The test files under `tests/` exercise the crates together: import of every real capture,
//! differential tests against `bvh_anim`, the bad-input corpus, and later the whole pipeline.

use std::path::PathBuf;

/// The folder of real captures (`../shared/mocap` beside the repository), if present.
/// Prints a skip message and returns `None` when it is missing.
#[must_use]
pub fn mocap_dir(test: &str) -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/mocap");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipping {test}: {} is missing (real captures live beside the repository)",
            dir.display()
        );
        None
    }
}

/// One real capture by file name, or `None` (with a skip message) when the folder is absent.
#[must_use]
pub fn mocap_file(test: &str, name: &str) -> Option<PathBuf> {
    mocap_dir(test).map(|d| d.join(name))
}

/// The repository root.
#[must_use]
pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A global allocator that counts live heap bytes per thread and remembers the peak, so a
/// test measures only its own allocations even when tests run in parallel. A test binary
/// that bounds memory installs it:
/// `#[global_allocator] static A: ringside_tests::peak::PeakCounter = ringside_tests::peak::PeakCounter;`
pub mod peak {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    /// The counting allocator.
    pub struct PeakCounter;

    thread_local! {
        static LIVE: Cell<usize> = const { Cell::new(0) };
        static PEAK: Cell<usize> = const { Cell::new(0) };
    }

    #[allow(unsafe_code)]
    // SAFETY: forwards to the system allocator unchanged; only counts sizes.
    unsafe impl GlobalAlloc for PeakCounter {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            let _ = LIVE.try_with(|l| {
                let v = l.get() + layout.size();
                l.set(v);
                let _ = PEAK.try_with(|p| p.set(p.get().max(v)));
            });
            // SAFETY: same contract as the caller's.
            unsafe { System.alloc(layout) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            let _ = LIVE.try_with(|l| l.set(l.get().saturating_sub(layout.size())));
            // SAFETY: same contract as the caller's.
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    /// Peak bytes allocated on this thread (above what was live before) while running `f`;
    /// 0 unless [`PeakCounter`] is the global allocator.
    pub fn peak_during<T>(f: impl FnOnce() -> T) -> (T, usize) {
        let base = LIVE.with(Cell::get);
        PEAK.with(|p| p.set(base));
        let out = f();
        (out, PEAK.with(Cell::get) - base)
    }
}
