//! Static optimisation along a motion allocates nothing per frame (issue 13): a counting
//! global allocator (per thread) around the frame loop of Arm26's IK motion.

mod common;
use common::*;
use sinew::motion::static_opt::{FrameSolver, MotionStaticOptSettings};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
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

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn static_opt_along_a_motion_allocates_nothing_per_frame() {
    let mot =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26_InverseKinematics.mot");
    let p = sinew::motion::with_motion(&load("arm26.json"), &mot, Some(6.0)).unwrap();
    let m = p.reference.motion().unwrap();
    let mut fs = FrameSolver::new(&p, &MotionStaticOptSettings::default());
    // The first frame sizes the solver's buffers and its warm start.
    fs.solve(m, 0);
    let before = allocations();
    let mut worst: f64 = 0.0;
    for k in 1..m.time.len() {
        fs.solve(m, k);
        assert!(fs.failure().is_none(), "frame {k}");
        worst = worst.max(fs.torque_residual);
    }
    assert_eq!(allocations() - before, 0, "allocations over {} frames", m.time.len() - 1);
    assert!(worst < 1e-6, "torque residual {worst} N·m");
}
