//! Shared helpers for the integration tests, and the counting allocator of the
//! allocation-free checks.
#![allow(dead_code)]

use sinew::io::problem::ProblemSource;
use sinew::math::SplitMix64;
use sinew::Problem;
use std::path::PathBuf;

/// The inner problem of evaluation `ev` of `p`: muscles only, weights `w`, recruitment `c`,
/// `limits`, look-ahead `h` (s), the default static-optimisation cost.
pub fn inner<'a>(
    p: &'a Problem,
    ev: &'a sinew::sim::Evaluation,
    w: &'a sinew::math::DVec,
    c: &'a sinew::math::DVec,
    limits: &'a [sinew::model::MuscleLimits],
    h: f64,
) -> sinew::resolver::InnerProblem<'a> {
    sinew::resolver::InnerProblem {
        model: &p.model,
        b_s: &ev.b_s,
        b: &ev.b,
        muscles: &ev.muscles,
        weights: w,
        recruitment: c,
        limits,
        lookahead_s: h,
        kinematics: &ev.model.kin,
        torque: &ev.tau,
        static_opt_cost: Default::default(),
        actuators: None,
    }
}

/// Path of a bundled problem file.
pub fn problem_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems").join(name)
}

/// Load a bundled problem.
pub fn load(name: &str) -> Problem {
    Problem::from_file(problem_path(name)).expect("bundled problem loads")
}

/// Read a bundled problem's file form (to patch it before validation).
pub fn source(name: &str) -> ProblemSource {
    ProblemSource::read(&problem_path(name)).expect("bundled problem reads")
}

/// `k` random vectors of length `n` with entries uniform in `[-r, r]`.
pub fn random_vectors(rng: &mut SplitMix64, n: usize, r: f64) -> Vec<f64> {
    (0..n).map(|_| r * (2.0 * rng.uniform() - 1.0)).collect()
}

/// Relative error `‖a − b‖∞ / max(‖b‖∞, floor)`.
pub fn rel_err(a: &[f64], b: &[f64], floor: f64) -> f64 {
    let num = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    let den = b.iter().map(|y| y.abs()).fold(0.0, f64::max).max(floor);
    num / den
}

/// A random state near the problem's target (±0.35 rad, ±1 rad/s) with forces between 2 %
/// and 50 % of F_max, evaluated by the closed loop (pinv), so that `b_s`, `b` and the muscle
/// state form a realistic inner problem.
/// A random `(q, q̇, S)` around the problem's target: q within ±0.35 rad of it, q̇ in ±1 rad/s,
/// every tendon at 2–50 % of its F_max.
pub fn random_state(p: &Problem, rng: &mut SplitMix64) -> sinew::math::DVec {
    use sinew::math::DVec;
    let (n, m) = (p.model.dof(), p.model.n_muscles());
    let target = p.reference.target();
    let mut x = DVec::zeros(2 * n + m);
    for j in 0..n {
        x[j] = target[j] + 0.35 * (2.0 * rng.uniform() - 1.0);
        x[n + j] = 2.0 * rng.uniform() - 1.0;
    }
    for (i, mu) in p.model.muscles.iter().enumerate() {
        let f = mu.hill.f_max * (0.02 + 0.48 * rng.uniform());
        x[2 * n + i] = mu.hill.tendon_length(f);
    }
    x
}

/// The closed loop evaluated (pseudoinverse) at a [`random_state`] and a random time.
pub fn random_evaluation(p: &Problem, rng: &mut SplitMix64) -> sinew::sim::Evaluation {
    let x = random_state(p, rng);
    let cl = p.closed_loop();
    let mut pinv = sinew::resolver::Pinv::new(sinew::resolver::PinvSettings::default());
    cl.evaluate(&mut pinv, rng.uniform(), &x)
}

/// Muscle limits that no test state reaches (activation, force and lengthening at 10⁶).
pub fn wide_limits(m: usize) -> Vec<sinew::model::MuscleLimits> {
    vec![
        sinew::model::MuscleLimits {
            a_min: 0.0,
            a_max: 1e6,
            force_min_frac: 0.0,
            force_max_frac: 1e6,
            lengthening_max_per_l_opt: 1e6,
            lookahead_s: None,
            window_margin: 0.0,
        };
        m
    ]
}

/// Heap allocations counted per thread, so that tests running in parallel in this binary do
/// not see each other's: [`allocations`] before and after a loop gives the loop's count.
mod counting {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    pub struct Counting;

    thread_local! {
        pub static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
    }

    // SAFETY: every call forwards to the system allocator unchanged; only a counter moves.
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
}

/// Allocations (and reallocations) made so far by the calling thread.
pub fn allocations() -> usize {
    counting::ALLOCATIONS.with(|c| c.get())
}

/// A file of `tests/data/opensim/` (`rel` below it).
pub fn opensim_data(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(rel)
}

/// gait10dof18musc's `model` (`subject01.osim` or `subject01_spring.osim`) along the walk of
/// OpenSim's "Working with Static Optimization" tutorial: 0.5–1.9 s, coordinates low-passed at
/// 6 Hz, the strong actuators appended and the ground reactions.
pub fn g10_walk(model: &str) -> Problem {
    use sinew::io::problem::{with_window, ActuatorPatch};
    let g = |n: &str| opensim_data(&format!("gait10dof18musc/{n}"));
    let s = ProblemSource::read(&g(model)).unwrap().with_motion(&g("subject01_walk_IK.mot"), Some(6.0));
    let s = ProblemSource { file: with_window(&s.file, Some(0.5), Some(1.9)).unwrap(), path: s.path };
    let patch = ActuatorPatch::read(&[g("gait10dof18musc_Strong_actuators.xml")], false, None, None).unwrap();
    let p = s.with_external_loads(Some(&g("subject01_walk_grf.xml")), None).with_actuators(&patch).unwrap();
    p.validate().unwrap()
}
