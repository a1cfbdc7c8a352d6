//! Static optimisation along a motion allocates nothing per frame (issue 13): a counting
//! global allocator (per thread) around the frame loop of Arm26's IK motion.

use crate::common::*;
use sinew::static_opt::along::{FrameSolver, MotionStaticOptSettings};

#[test]
fn static_opt_along_a_motion_allocates_nothing_per_frame() {
    let mot =
        std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26_InverseKinematics.mot");
    let p = source("arm26.json").with_motion(&mot, Some(6.0)).validate().unwrap();
    let m = p.reference.motion().unwrap();
    let mut fs = FrameSolver::new(&p.model, &MotionStaticOptSettings::default());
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
