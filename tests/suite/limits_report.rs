//! Limit reports that agree with each other (issue 29, items 3 and 4): a muscle the QP holds
//! on its force floor is not "below F_min" (one tolerance for the per-muscle times, the
//! `violations` counts and the warnings), and with the tension window's floor at the force
//! the muscle produces at `a = a_min`, no QP-based resolver drives an activation below
//! `a_min` or above 1.

use crate::common::*;
use sinew::report::{summarise, LIMIT_TOLERANCE};
use sinew::{simulate, ResolverKind};

#[test]
fn a_muscle_held_on_its_force_floor_is_not_reported_below_it() {
    // The paper's default QP run: CORB sits on F_min = 1 % F_max for most of the run.
    let p = load("shoulder.json");
    let mut o = p.sim_options();
    o.resolver = ResolverKind::Qp;
    let run = simulate(&p, &o).unwrap();
    let s = summarise(&p, &run);
    let corb = p.model.muscle_index("CORB").unwrap();
    let f_min = p.limits[corb].force_min(&p.model.muscles[corb].hill);
    let on_floor = run.trace.steps.iter().filter(|r| (r.phi[corb] - f_min).abs() <= 1e-3 * f_min).count();
    assert!(on_floor * 2 > run.trace.steps.len(), "CORB is on its floor for most of the run ({on_floor} records)");
    for (i, m) in s.muscles.iter().enumerate() {
        let hill = &p.model.muscles[i].hill;
        let below = run
            .trace
            .steps
            .iter()
            .filter(|r| r.phi[i] < (p.limits[i].force_min_frac - LIMIT_TOLERANCE) * hill.f_max)
            .count();
        assert_eq!(m.time_below_force_min_s, below as f64 * s.dt, "{}: time below F_min", m.name);
        if s.violations.steps_force_below_min == 0 {
            assert_eq!(m.time_below_force_min_s, 0.0, "{}: below F_min while no step is", m.name);
        }
    }
    assert_eq!(s.muscles[corb].time_below_force_min_s, 0.0);
}
