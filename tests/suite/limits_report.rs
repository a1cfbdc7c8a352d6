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
/// The smallest and largest activation every muscle reaches along arm26's IK motion with
/// `resolver`, and the share of records below 0.
fn arm26_motion_activations(resolver: ResolverKind) -> Vec<(String, f64, f64, f64)> {
    let motion =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26_InverseKinematics.mot");
    let p = source("arm26.json").with_motion(&motion, Some(6.0)).validate().unwrap();
    let mut o = p.sim_options();
    o.resolver = resolver;
    let run = simulate(&p, &o).unwrap();
    let k = run.trace.steps.len() as f64;
    p.model
        .muscles
        .iter()
        .enumerate()
        .map(|(i, mu)| {
            let a = run.trace.steps.iter().map(|r| r.activation[i]);
            let lo = a.clone().fold(f64::INFINITY, f64::min);
            let hi = a.clone().fold(f64::NEG_INFINITY, f64::max);
            let below = a.filter(|x| *x < 0.0).count() as f64 / k;
            (mu.name.clone(), lo, hi, below)
        })
        .collect()
}

#[test]
fn qp_and_effort_keep_arm26_activations_in_the_unit_interval_along_its_motion() {
    // Before: TRIlong ended at −0.099 under qp (53 % of the run below 0) and −0.011 under
    // effort; BICshort reached −0.015 under qp.
    for resolver in [ResolverKind::Qp, ResolverKind::Effort] {
        for (name, lo, hi, below) in arm26_motion_activations(resolver) {
            assert!(
                lo >= -LIMIT_TOLERANCE,
                "{resolver}: {name} reaches activation {lo} ({:.1} % below 0)",
                100.0 * below
            );
            assert!(hi <= 1.0 + LIMIT_TOLERANCE, "{resolver}: {name} reaches activation {hi}");
        }
    }
}

/// arm26 with every muscle in `family` (that family's OpenSim defaults, and for De Groote a
/// fibre damping of 0.01, OpenSim's default being none; Millard's default is 0.1).
fn arm26_in(family: sinew::model::CurveFamily) -> sinew::Problem {
    let src = source("arm26.json");
    let mut file = src.file.clone();
    for m in &mut file.muscles {
        m.model = Some(family);
        if family != sinew::model::CurveFamily::Thelen2003 {
            m.thelen2003 = None;
        }
        if family == sinew::model::CurveFamily::DeGroote2016 {
            m.degroote2016 = Some(sinew::model::curves::DeGroote2016 { fiber_damping: 0.01, ..Default::default() });
        }
    }
    sinew::Problem::from_parsed(&file, &src.path).unwrap()
}

#[test]
fn the_tension_windows_floor_is_the_force_at_zero_activation_at_its_end() {
    use sinew::model::CurveFamily;
    use sinew::resolver::rate_bounds;
    let mut rng = sinew::math::SplitMix64::new(29);
    let h = 5e-3;
    for family in [CurveFamily::Thelen2003, CurveFamily::DeGroote2016, CurveFamily::Millard2012] {
        let p = arm26_in(family);
        let (mut binding, mut damped_differs) = (0, 0);
        for _ in 0..4000 {
            let i = (rng.uniform() * 6.0) as usize % 6;
            let (hill, lim) = (&p.model.muscles[i].hill, &p.limits[i]);
            // A fibre from 0.8 to 1.6 L_opt (passive force up to well above F_min), a tension
            // from F_min to 30 % F_max, a path moving at up to 0.3 m/s either way.
            let x = hill.l_opt * (0.8 + 0.8 * rng.uniform());
            let phi = hill.f_max * (0.01 + 0.29 * rng.uniform());
            let s = hill.tendon_length(phi);
            let l_rate = 0.6 * rng.uniform() - 0.3;
            let b = rate_bounds(hill, lim, s, phi, x, l_rate, h);
            if b.conflict {
                continue;
            }
            let end = |u: f64| (hill.force(s + h * (l_rate + u)), x - h * u);
            let (phi_end, x_end) = end(b.lo);
            let floor = hill.force_at_activation(0.0, x_end, b.lo);
            assert!(
                phi_end >= floor - 1e-9 * hill.f_max,
                "{}: window-end tension {phi_end} N below the force at a = 0, {floor} N",
                family.name()
            );
            assert!(
                hill.activation(phi_end, x_end, b.lo) >= -1e-6,
                "{}: negative activation at the window's end",
                family.name()
            );
            // Where the floor binds, the bound is its root: a slower rate breaks it.
            let (phi_slower, x_slower) = end(b.lo - 1e-6);
            if phi_slower < hill.force_at_activation(0.0, x_slower, b.lo - 1e-6) && b.lo > b.hi - 1.0 {
                binding += 1;
                // The damped families' floor depends on the rate (their damping force).
                if family != CurveFamily::Thelen2003 {
                    let at_rest = hill.force_at_activation(0.0, x_end, 0.0);
                    damped_differs += ((floor - at_rest).abs() > 1e-9 * hill.f_max) as usize;
                }
            }
        }
        assert!(binding > 100, "{}: the floor binds in {binding} of 4000 states", family.name());
        if family != CurveFamily::Thelen2003 {
            assert!(
                damped_differs * 2 > binding,
                "{}: damping moves the floor ({damped_differs}/{binding})",
                family.name()
            );
        }
    }
}

#[test]
fn the_initial_forces_are_not_below_the_passive_force() {
    // The initial static optimisation's floor is the force at a = 0 at rest: arm26 from each
    // seed starts with no negative activation, in every family (with De Groote's curves seed
    // 0 started below TRIlong's passive force, and the QP saturated at t = 0).
    use sinew::model::CurveFamily;
    for family in [CurveFamily::Thelen2003, CurveFamily::DeGroote2016, CurveFamily::Millard2012] {
        initial_forces_hold_a_non_negative_activation(&arm26_in(family));
    }
}

fn initial_forces_hold_a_non_negative_activation(p: &sinew::Problem) {
    let mut started = 0;
    for seed in 0..10 {
        let q0 = sinew::run::simulate::initial_posture(p, seed).unwrap();
        // Seed 7's posture (elbow at −9.7°) cannot be held within the limits, before as now.
        let Ok(init) =
            sinew::sim::InitialState::at_rest_with_loads(&p.model, &p.actuators, q0, &p.loads, &p.limits, &p.name)
        else {
            continue;
        };
        started += 1;
        let lengths = p.model.muscle_lengths(init.q.as_slice());
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let x = lengths[i] - init.s[i];
            let a = mu.hill.activation(init.phi[i], x, 0.0);
            // The forces and contractile lengths agree to the fixed-point passes (≈ 1e-8).
            assert!(
                a >= -LIMIT_TOLERANCE,
                "{} seed {seed}: {} starts at activation {a}",
                mu.hill.family().name(),
                mu.name
            );
        }
    }
    assert!(started >= 8, "{started} of 10 seeds start");
}

#[test]
fn the_qp_over_provisional_floors_solves_the_qp_over_the_exact_boxes() {
    // The QP resolvers leave the activation floor's root unsearched where it would be the
    // lower bound (the bound is then the upper end of its bracket) and search it only for the
    // muscles whose provisional bound the solution meets. The answer must be the QP over the
    // exact boxes: its KKT conditions hold there, including where the exact lower bound is
    // below the provisional one and active at the solution.
    use sinew::model::{CurveFamily, MuscleLimits};
    use sinew::resolver::{rate_bounds, rate_bounds_provisional, BoxKind, QpResolver, Resolver};
    for family in [CurveFamily::Thelen2003, CurveFamily::DeGroote2016, CurveFamily::Millard2012] {
        let p = arm26_in(family);
        let m = p.model.n_muscles();
        let mut rng = sinew::math::SplitMix64::new(35);
        let mut qp = QpResolver::new(Default::default());
        let (mut solved, mut provisional, mut refined_active) = (0, 0, 0);
        for trial in 0..400 {
            let ev = random_evaluation(&p, &mut rng);
            let lim = MuscleLimits {
                a_min: 0.05 * rng.uniform(),
                a_max: 0.3 + 0.7 * rng.uniform(),
                force_min_frac: 0.01,
                force_max_frac: 0.6,
                lengthening_max_per_l_opt: 2.0 + 8.0 * rng.uniform(),
                lookahead_s: None,
                window_margin: 0.002 * rng.uniform(),
            };
            let limits = vec![lim.clone(); m];
            let w = sinew::math::DVec::from_fn(m, |_, _| 0.5 + rng.uniform());
            let c = sinew::math::DVec::zeros(m);
            let h = 0.002 + 0.05 * rng.uniform();
            let ip = inner(&p, &ev, &w, &c, &limits, h);
            let st = &ev.muscles;
            let (mut lo, mut hi, mut lo_provisional) = (vec![0.0; m], vec![0.0; m], vec![0.0; m]);
            for (i, mu) in p.model.muscles.iter().enumerate() {
                let args = (st.s[i], st.phi[i], st.l_ce[i], st.length_rate[i]);
                let exact = rate_bounds(&mu.hill, &lim, args.0, args.1, args.2, args.3, h);
                let (prov, kind) = rate_bounds_provisional(&mu.hill, &lim, args.0, args.1, args.2, args.3, h);
                // The provisional box lies inside the exact one, with the same upper bound.
                assert_eq!(prov.hi, exact.hi, "{} trial {trial}: upper bounds differ", family.name());
                match kind {
                    BoxKind::Exact => assert_eq!(prov, exact, "{} trial {trial}", family.name()),
                    BoxKind::ProvisionalFloor => {
                        assert!(prov.lo >= exact.lo, "{} trial {trial}: provisional below exact", family.name());
                        provisional += 1;
                    }
                }
                (lo[i], hi[i], lo_provisional[i]) = (exact.lo, exact.hi, prov.lo);
            }
            let sol = qp.resolve(&ip);
            if sol.status != sinew::resolver::ResolveStatus::Solved {
                continue;
            }
            solved += 1;
            let exact_qp = sinew::qp::BoxEqQp {
                w: w.as_slice(),
                c: c.as_slice(),
                b_mat: &ev.b_s,
                b: ev.b.as_slice(),
                lo: &lo,
                hi: &hi,
            };
            let kkt = sinew::qp::kkt_violation(&exact_qp, &sol.u);
            assert!(kkt < 1e-9, "{} trial {trial}: KKT violation {kkt:e} over the exact boxes", family.name());
            refined_active += (0..m)
                .filter(|&i| lo_provisional[i] > lo[i] + 1e-9 && (sol.u[i] - lo[i]).abs() <= 1e-9 * (1.0 + lo[i].abs()))
                .count();
        }
        println!(
            "{}: {solved} solved, {provisional} provisional floors, {refined_active} met and searched",
            family.name()
        );
        assert!(solved > 100, "{}: {solved} of 400 solved", family.name());
        assert!(provisional > 100, "{}: {provisional} provisional floors", family.name());
        assert!(refined_active > 10, "{}: the exact floor is active in {refined_active} solutions", family.name());
    }
}
