//! The CPU engine's memory estimate (`CpuEngine::memory_bytes`, what
//! `check` prints and the run's memory check uses) against what the engine
//! allocates, counted by this test binary's allocator: the engine built on
//! packing-small's settled bed (1000 spheres, a Verlet list of a dense bed)
//! and stepped. One test in this file: the counters are the process's.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use talus::engine::cpu::CpuEngine;
use talus::engine::Engine;

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

fn grew(bytes: usize) {
    let now = LIVE.fetch_add(bytes, Ordering::SeqCst) + bytes;
    PEAK.fetch_max(now, Ordering::SeqCst);
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::SeqCst);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                grew(new_size - layout.size());
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::SeqCst);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The estimate must not fall below what the engine takes (the memory
/// check would let a run start that then runs out), and should not be
/// more than twice it (it would refuse runs that fit).
#[test]
fn the_cpu_memory_estimate_covers_what_the_engine_allocates() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::settled_bed(dir.path(), "duration_s = 0.8");
    // One worker, started before counting: its own set-up is not the
    // engine's.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| ());
    let estimate = CpuEngine::memory_bytes(&s) as f64;
    let (measured, listed) = pool.install(|| {
        let base = LIVE.load(Ordering::SeqCst);
        PEAK.store(base, Ordering::SeqCst);
        let mut engine = CpuEngine::new(&s).unwrap();
        for _ in 0..200 {
            engine.step().unwrap();
        }
        let listed = engine.neighbour_stats().1;
        let peak = PEAK.load(Ordering::SeqCst) - base;
        drop(engine);
        (peak as f64, listed)
    });
    eprintln!(
        "1000 spheres, {listed:.1} listed partners each: estimate {:.0} kB, allocated at most {:.0} kB ({:.2}x)",
        estimate / 1e3,
        measured / 1e3,
        estimate / measured
    );
    assert!(
        estimate >= measured,
        "the estimate {estimate} B is below the {measured} B allocated"
    );
    assert!(
        estimate <= 2.0 * measured,
        "the estimate {estimate} B is over twice the {measured} B allocated"
    );
}
