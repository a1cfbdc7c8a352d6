//! External loads (spec loads.md, issue #15): point kinematics against finite differences,
//! the exact load rate τ̇_ext against central differences along the motion, q(t) and V(t)
//! unchanged by every known load kind, the muscle torque at rest equal to g − τ_ext, the
//! machine's work against potential energies, the deviation caused by an unknown curl field,
//! and clear errors for bad loads.

use crate::common::*;
use serde_json::{json, Value};
use sinew::math::SplitMix64;
use sinew::math::{DVec, Dual};
use sinew::model::loads::{LoadWorkspace, CURL_FIELD_B_N_S_M};
use sinew::report::summarise;
use sinew::resolver::ResolverKind;
use sinew::run::simulate::simulate;
use sinew::sim::{Integrator, SimOptions, Simulation};
use sinew::{Problem, SinewError};
use std::path::PathBuf;

/// A bundled problem with `loads` set (and any other edit).
fn with_loads(name: &str, loads: Value, edit: impl FnOnce(&mut Value)) -> sinew::Result<Problem> {
    let mut v: Value = serde_json::from_str(&std::fs::read_to_string(problem_path(name)).unwrap()).unwrap();
    v["loads"] = loads;
    edit(&mut v);
    Problem::from_json_str(&v.to_string(), &problem_path(name))
}

/// The problem's options with the paper's fixed-step RK4: these tests compare runs record by
/// record and check the load columns (power, work) against the recorded state exactly, which
/// holds at every record of a fixed-step run (under `dopri5` the records between step ends
/// carry load columns interpolated between the ends).
fn rk4_options(p: &Problem) -> SimOptions {
    SimOptions { integrator: Integrator::Rk4, ..p.sim_options() }
}

fn run(p: &Problem, kind: ResolverKind, t_end: f64) -> Simulation {
    let mut o = rk4_options(p);
    o.resolver = kind;
    o.t_end_s = t_end;
    simulate(p, &o).expect("simulation runs")
}

/// The hand of the planar arm: the forearm's end (the forearm is 0.32 m long, spec
/// model-planar-arm.md).
const HAND: [f64; 3] = [0.32, 0.0, 0.0];

fn curl(known: bool) -> Value {
    let b = CURL_FIELD_B_N_S_M;
    json!([{"kind": "velocity_field", "name": "curl", "known": known, "body": "forearm", "point": HAND,
            "b_n_s_m": [[0.0, b], [-b, 0.0]]}])
}

fn scratch_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-loads-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A joint-torque table for the planar arm (N·m), smooth in time.
fn torque_table(dir: &std::path::Path, columns: &[&str]) -> PathBuf {
    let path = dir.join(format!("torque-{}.csv", columns.join("-")));
    let mut s = format!("t_s,{}\n", columns.join(","));
    for k in 0..=40 {
        let t = k as f64 * 0.05;
        let vals: Vec<String> =
            (0..columns.len()).map(|c| format!("{}", 1.5 * (3.0 * t + c as f64).sin() + 0.5)).collect();
        s += &format!("{t},{}\n", vals.join(","));
    }
    std::fs::write(&path, s).unwrap();
    path
}

#[test]
fn point_jacobians_equal_central_differences_and_velocity_is_j_qdot() {
    let mut rng = SplitMix64::new(7);
    for (name, body, point) in [
        ("shoulder.json", 3usize, [0.01, -0.08, 0.02]),
        ("planar_arm.json", 1, HAND),
        ("arm26.json", 2, [0.02, -0.1, 0.01]),
    ] {
        let p = load(name);
        let tree = &p.model.tree;
        let n = tree.dof();
        let bp = tree.body_point(body.min(tree.bodies.len() - 1), &nalgebra::Vector3::from(point));
        for _ in 0..5 {
            let q = random_vectors(&mut rng, n, 1.0);
            let qd = random_vectors(&mut rng, n, 2.0);
            let k = tree.point_kinematics(&q, &qd, &bp);
            let h = 1e-6;
            for c in 0..n {
                let (mut qp, mut qm) = (q.clone(), q.clone());
                qp[c] += h;
                qm[c] -= h;
                let fd = (tree.point_position(&tree.frames(&qp), &bp) - tree.point_position(&tree.frames(&qm), &bp))
                    / (2.0 * h);
                let col = k.jacobian.column(c);
                for r in 0..3 {
                    assert!((col[r] - fd[r]).abs() < 1e-8, "{name}: J[{r},{c}] = {} vs FD {}", col[r], fd[r]);
                }
            }
            // ẋ = J q̇, and the tangent of the position on dual frames is the same velocity.
            let v = &k.jacobian * DVec::from_column_slice(&qd);
            let dual: Vec<Dual> = q.iter().zip(&qd).map(|(a, b)| Dual::new(*a, *b)).collect();
            let xd = tree.point_position(&tree.frames(&dual), &bp);
            for r in 0..3 {
                assert!((k.velocity[r] - v[r]).abs() < 1e-12);
                assert!((xd[r].du - v[r]).abs() < 1e-12, "{name}: dual tangent {} vs J q̇ {}", xd[r].du, v[r]);
            }
        }
    }
}

/// `τ̇_ext` of the known loads (dual numbers) against a central difference of `τ_ext` along
/// `(t + h, q + h q̇, q̇ + h q̈)`.
fn check_rate(p: &Problem, rng: &mut SplitMix64) {
    let tree = &p.model.tree;
    let n = tree.dof();
    let mut w = LoadWorkspace::new(&p.loads, n);
    let value = |t: f64, q: &[f64], qd: &[f64], w: &mut LoadWorkspace| {
        p.loads.evaluate_into(tree, &tree.frames(q), t, qd, w);
        w.known.clone()
    };
    for _ in 0..4 {
        let t = 0.3 + rng.uniform();
        let q = random_vectors(rng, n, 1.0);
        let qd = random_vectors(rng, n, 2.0);
        let qdd = random_vectors(rng, n, 5.0);
        let dual: Vec<Dual> = q.iter().zip(&qd).map(|(a, b)| Dual::new(*a, *b)).collect();
        p.loads.known_rate_into(tree, &tree.frames(&dual), t, &qd, &qdd, &mut w);
        let rate = w.known_rate.clone();
        let h = 1e-6;
        let shift = |s: f64| -> (Vec<f64>, Vec<f64>) {
            (q.iter().zip(&qd).map(|(a, b)| a + s * b).collect(), qd.iter().zip(&qdd).map(|(a, b)| a + s * b).collect())
        };
        let (qp, qdp) = shift(h);
        let (qm, qdm) = shift(-h);
        let fd = (value(t + h, &qp, &qdp, &mut w) - value(t - h, &qm, &qdm, &mut w)) / (2.0 * h);
        let err = rel_err(rate.as_slice(), fd.as_slice(), 1.0);
        assert!(err < 1e-6, "{}: τ̇_ext {rate:?} vs FD {fd:?} (rel {err:.2e})", p.name);
    }
}

#[test]
fn load_rates_are_exact_time_derivatives_along_the_motion() {
    let dir = scratch_dir("rate");
    let table = torque_table(&dir, &["shoulder", "elbow"]);
    let mut rng = SplitMix64::new(3);
    let force_table = dir.join("force.csv");
    std::fs::write(&force_table, "t,fx_n,fy_n,fz_n\n0,1,2,0\n0.5,-3,1,0\n1,2,2,1\n1.5,0,-1,0\n2,1,1,1\n").unwrap();
    let planar = json!([
        {"kind": "joint_torque", "name": "drive", "table": table},
        {"kind": "body_force", "name": "push", "body": "forearm", "point": HAND, "table": force_table},
        {"kind": "spring_damper", "name": "band", "body": "forearm", "point": [0.2, 0.01, 0.0],
         "anchor": [0.1, 0.5, 0.0], "stiffness_n_m": [[40, 5, 0], [5, 20, 0], [0, 0, 10]],
         "damping_n_s_m": 2.0, "rest_length_m": 0.15},
        {"kind": "velocity_field", "name": "curl", "body": "forearm", "point": HAND,
         "b_n_s_m": [[0, 13], [-13, 0]]}
    ]);
    check_rate(&with_loads("planar_arm.json", planar, |_| {}).unwrap(), &mut rng);
    let shoulder = json!([
        {"kind": "gravity_assist", "name": "robot", "fraction": 0.7},
        {"kind": "spring_damper", "name": "band", "body": "hand", "point": [0, -0.05, 0],
         "anchor": [0.3, 0.2, 0.1], "stiffness_n_m": 30.0, "damping_n_s_m": [[3, 0, 0], [0, 1, 0], [0, 0, 2]]},
        {"kind": "velocity_field", "name": "viscous", "body": "humerus", "point": [0, -0.2, 0],
         "b_n_s_m": [[-2, 1, 0], [0, -3, 1], [0, 0, -1]]}
    ]);
    check_rate(&with_loads("shoulder.json", shoulder, |_| {}).unwrap(), &mut rng);
}

/// The largest differences of q (rad) and of V between two runs with the same options, and
/// the first run's largest V.
fn motion_difference(base: &Simulation, loaded: &Simulation) -> (f64, f64, f64) {
    assert_eq!(base.trace.steps.len(), loaded.trace.steps.len());
    let v_scale = base.trace.steps.iter().map(|r| r.v).fold(0.0, f64::max);
    let (mut dq, mut dv) = (0.0f64, 0.0f64);
    for (a, b) in base.trace.steps.iter().zip(&loaded.trace.steps) {
        dq = dq.max((&a.q - &b.q).amax());
        dv = dv.max((a.v - b.v).abs());
    }
    (dq, dv, v_scale)
}

/// q(t) of `loaded` equals the unloaded run's to 1e-6 rad and V(t) to the integration error
/// (the muscle states differ, so RK4's truncation errors differ: ≤ 1e-3 of max V at 1 ms,
/// shrinking with the step, see the convergence check below).
fn assert_same_motion(base: &Simulation, loaded: &Simulation, what: &str) {
    let (dq, dv, v_scale) = motion_difference(base, loaded);
    let dv = dv / v_scale;
    assert!(dq < 1e-6, "{what}: q differs by {dq:.3e} rad from the unloaded run");
    assert!(dv < 1e-3, "{what}: V differs by {dv:.3e} (relative to max V) from the unloaded run");
}

#[test]
fn every_known_load_kind_leaves_q_and_v_unchanged() {
    let dir = scratch_dir("known");
    let table = torque_table(&dir, &["shoulder", "elbow"]);
    let t_end = 1.5;
    let base = run(&load("planar_arm.json"), ResolverKind::Pinv, t_end);
    let planar: [(&str, Value); 5] = [
        (
            "constant joint_torque",
            json!([{"kind": "joint_torque", "name": "drive", "torque_nm": {"elbow": 1.2, "shoulder": -0.8}}]),
        ),
        ("table joint_torque", json!([{"kind": "joint_torque", "name": "drive", "table": table}])),
        (
            "body_force",
            json!([{"kind": "body_force", "name": "push", "body": "forearm", "point": HAND, "force_n": [3.0, -2.0, 0.0]}]),
        ),
        (
            "spring_damper",
            json!([{"kind": "spring_damper", "name": "band", "body": "forearm", "point": HAND,
          "anchor": [0.0, 0.6, 0.0], "stiffness_n_m": 25.0, "damping_n_s_m": 1.5, "rest_length_m": 0.1}]),
        ),
        ("velocity_field", curl(true)),
    ];
    for (what, loads) in planar.clone() {
        let p = with_loads("planar_arm.json", loads, |_| {}).unwrap();
        let sim = run(&p, ResolverKind::Pinv, t_end);
        assert_same_motion(&base, &sim, what);
        // The load did act: the muscles' torque differs from the unloaded run's.
        let tau = |s: &Simulation| {
            let r = &s.trace.steps[s.trace.steps.len() / 2];
            p.model.moment_arms(r.q.as_slice()).tr_mul(&r.phi)
        };
        assert!((tau(&sim) - tau(&base)).amax() > 1e-3, "{what}: the muscles did not take over any load");
    }
    // The V difference is integration error, not a modelling error: it shrinks at least 4×
    // when the step halves (RK4 on the muscle states; a missing term of Ψ̇ would not shrink).
    // (Below ~1e-7 the static optimisation's equality tolerance in the initial state sets a
    // floor; the constant drive's difference is well above it.)
    let mut last = None;
    for dt in [1e-3, 5e-4] {
        let run_dt = |p: &Problem| {
            let mut o = rk4_options(p);
            (o.resolver, o.t_end_s, o.dt_s) = (ResolverKind::Pinv, 0.5, dt);
            simulate(p, &o).unwrap()
        };
        let p = with_loads("planar_arm.json", planar[0].1.clone(), |_| {}).unwrap();
        let (_, dv, _) = motion_difference(&run_dt(&load("planar_arm.json")), &run_dt(&p));
        if let Some(prev) = last {
            assert!(dv < prev / 4.0, "V difference {prev:.3e} at 1 ms, {dv:.3e} at 0.5 ms: not integration error");
        }
        last = Some(dv);
    }
    // Gravity assist needs gravity: the paper's shoulder.
    let shoulder = load("shoulder.json");
    let base = run(&shoulder, ResolverKind::Pinv, t_end);
    let p = with_loads("shoulder.json", json!([{"kind": "gravity_assist", "name": "robot", "fraction": 0.5}]), |_| {})
        .unwrap();
    assert_same_motion(&base, &run(&p, ResolverKind::Pinv, t_end), "gravity_assist");
}

#[test]
fn at_rest_the_muscles_hold_gravity_minus_the_assist() {
    let base = load("shoulder.json");
    let o = rk4_options(&base);
    let unassisted = simulate(&base, &o).unwrap();
    let summary0 = summarise(&base, &unassisted);
    let mut total_force = Vec::new();
    for f in [0.0, 0.5, 1.0] {
        let p =
            with_loads("shoulder.json", json!([{"kind": "gravity_assist", "name": "robot", "fraction": f}]), |_| {})
                .unwrap();
        let sim = simulate(&p, &o).unwrap();
        let s = summarise(&p, &sim);
        // Identical tracking to the unassisted run.
        assert!((s.tracking.rms_error_deg - summary0.tracking.rms_error_deg).abs() < 1e-6, "f = {f}");
        assert!((s.tracking.final_error_deg - summary0.tracking.final_error_deg).abs() < 1e-6, "f = {f}");
        // At rest at the end: RᵀΦ = g(q) − f g(q).
        let last = &sim.last;
        assert!(last.qd.amax() < 1e-3, "f = {f}: not at rest, q̇ = {}", last.qd);
        let tau = p.model.moment_arms(last.q.as_slice()).tr_mul(&last.phi);
        let g = p.model.dynamics(last.q.as_slice(), &[0.0; 3]).gravity;
        let err = (&tau - &g * (1.0 - f)).amax();
        assert!(err < 0.02, "f = {f}: RᵀΦ = {tau} vs (1 − f) g = {} (error {err:.4} N·m)", &g * (1.0 - f));
        total_force.push(sim.initial.phi.sum());
        if f == 1.0 {
            // Nothing left to hold: the muscles start with the least forces the bounds allow
            // that balance each other (static optimisation for a zero torque).
            let zero = sinew::sim::static_optimisation(
                &p.model,
                sim.initial.q.as_slice(),
                Some(&[0.0; 3]),
                &p.limits,
                p.static_opt.cost,
                "test",
            )
            .unwrap();
            assert!((&sim.initial.phi - &zero).amax() < 1e-6, "f = 1: {} vs {zero}", sim.initial.phi);
        }
    }
    assert!(total_force[2] < total_force[1] && total_force[1] < total_force[0], "{total_force:?}");
}

#[test]
fn the_machines_work_equals_the_change_of_its_potential() {
    // Gravity assist: P = q̇ᵀ f g(q) = f dU/dt, so W = f (U(q_end) − U(q₀)).
    let f = 0.6;
    let p = with_loads("shoulder.json", json!([{"kind": "gravity_assist", "name": "robot", "fraction": f}]), |_| {})
        .unwrap();
    let sim = run(&p, ResolverKind::Pinv, 2.0);
    let s = summarise(&p, &sim);
    let (q0, q1) = (&sim.trace.steps[0].q, &sim.last.q);
    let expected = f * (p.model.tree.potential_energy(q1.as_slice()) - p.model.tree.potential_energy(q0.as_slice()));
    let work = s.loads[0].work_j;
    assert!(expected.abs() > 0.05, "the arm barely moved: {expected} J");
    assert!(
        (work - expected).abs() < 1e-4 * expected.abs().max(1.0),
        "gravity assist: W = {work} J vs f ΔU = {expected} J"
    );
    // An undamped spring: W = −ΔU_spring = ½k(ℓ₀ − L₀)² − ½k(ℓ₁ − L₀)².
    let (k, rest) = (40.0, 0.05);
    let anchor = nalgebra::Vector3::new(0.1, 0.55, 0.0);
    let p = with_loads(
        "planar_arm.json",
        json!([{"kind": "spring_damper", "name": "band", "body": "forearm", "point": HAND,
                "anchor": [anchor.x, anchor.y, anchor.z], "stiffness_n_m": k, "rest_length_m": rest}]),
        |_| {},
    )
    .unwrap();
    let sim = run(&p, ResolverKind::Pinv, 2.0);
    let s = summarise(&p, &sim);
    let tree = &p.model.tree;
    let bp = tree.body_point(1, &nalgebra::Vector3::from(HAND));
    let energy = |q: &DVec| {
        let l = (tree.point_position(&tree.frames(q.as_slice()), &bp) - anchor).norm();
        0.5 * k * (l - rest) * (l - rest)
    };
    let expected = energy(&sim.trace.steps[0].q) - energy(&sim.last.q);
    let work = s.loads[0].work_j;
    assert!(expected.abs() > 0.05, "{expected}");
    assert!((work - expected).abs() < 1e-4 * expected.abs().max(1.0), "spring: W = {work} J vs −ΔU = {expected} J");
    // The power column is Fᵀẋ_p with ẋ_p = J_p q̇ from the recorded state.
    let cols = p.loads.layout(2);
    let (_, power_at, Some(f_at)) = cols[0] else { panic!("a point load has point columns") };
    for r in sim.trace.steps.iter().step_by(97) {
        let kin = tree.point_kinematics(r.q.as_slice(), r.qd.as_slice(), &bp);
        let force = nalgebra::Vector3::new(r.loads[f_at], r.loads[f_at + 1], r.loads[f_at + 2]);
        let power = force.dot(&kin.velocity);
        assert!((power - r.loads[power_at]).abs() < 1e-9 * (1.0 + power.abs()), "{power} vs {}", r.loads[power_at]);
    }
}

#[test]
fn an_unknown_curl_field_pushes_the_hand_off_its_path_and_the_report_says_how_far() {
    let known = with_loads("planar_arm.json", curl(true), |_| {}).unwrap();
    let unknown = with_loads("planar_arm.json", curl(false), |_| {}).unwrap();
    let o = rk4_options(&unknown);
    // The shipped reach tracks well with the field known (QP, the problem's resolver).
    let s_known = summarise(&known, &simulate(&known, &o).unwrap());
    assert!(s_known.tracking.rms_error_deg <= 0.5, "known field: RMS {}°", s_known.tracking.rms_error_deg);
    let sim = simulate(&unknown, &o).unwrap();
    let paths = sinew::run::simulate::nominal_point_paths(&unknown, &o).unwrap();
    let s = sinew::report::summarise_with_paths(&unknown, &sim, paths);
    let dev = s.loads[0].max_deviation_m.expect("an unknown point load reports its deviation");
    // Independently: the hand from the recorded q of both runs.
    let tree = &unknown.model.tree;
    let bp = tree.body_point(1, &nalgebra::Vector3::from(HAND));
    let nominal = simulate(&load("planar_arm.json"), &o).unwrap();
    let hand = |q: &DVec| tree.point_position(&tree.frames(q.as_slice()), &bp);
    let worst = sim
        .trace
        .steps
        .iter()
        .zip(&nominal.trace.steps)
        .map(|(a, b)| (hand(&a.q) - hand(&b.q)).norm())
        .fold(0.0, f64::max);
    assert!((dev - worst).abs() < 1e-9, "reported {dev} m vs {worst} m");
    assert!(dev > 2e-3, "the curl field should push the hand off its path by millimetres, got {dev} m");
    assert!(s.tracking.rms_error_deg > s_known.tracking.rms_error_deg, "an unknown load degrades tracking");
    assert!(s.loads[0].peak_force_n.unwrap() > 0.5, "{:?}", s.loads[0]);
    // A known load has no deviation to report.
    assert!(s_known.loads[0].max_deviation_m.is_none());
}

fn err_of(name: &str, loads: Value) -> String {
    match with_loads(name, loads, |_| {}) {
        Err(e @ (SinewError::Invalid { .. } | SinewError::Parse { .. })) => e.to_string(),
        Err(e) => panic!("unexpected error kind: {e}"),
        Ok(_) => panic!("accepted a bad load"),
    }
}

#[test]
fn bad_loads_are_clear_errors_naming_the_field() {
    let dir = scratch_dir("bad");
    let only_elbow = torque_table(&dir, &["elbow"]);
    let cases: Vec<(Value, &str, &str)> = vec![
        (
            json!([{"kind": "body_force", "name": "a", "body": "hand", "force_n": [1, 0, 0]}]),
            "loads[0].body",
            "unknown body `hand`",
        ),
        (
            json!([{"kind": "spring_damper", "name": "a", "body": "forearm", "anchor": [0, 0, 0], "stiffness_n_m": -5.0}]),
            "loads[0].stiffness_n_m",
            "≥ 0",
        ),
        (
            json!([{"kind": "spring_damper", "name": "a", "body": "forearm", "anchor": [0, 0, 0],
                 "stiffness_n_m": [[1, 0, 0], [0, -2, 0], [0, 0, 1]]}]),
            "loads[0].stiffness_n_m",
            "positive semidefinite",
        ),
        (
            json!([{"kind": "velocity_field", "name": "a", "body": "forearm", "b_n_s_m": [[0, 13, 1], [-13, 0, 1]]}]),
            "loads[0].b_n_s_m",
            "2 × 2 or 3 × 3",
        ),
        (
            json!([{"kind": "joint_torque", "name": "a", "table": only_elbow}]),
            "loads[0].table",
            "no column for coordinate `shoulder`",
        ),
        (
            json!([{"kind": "gravity_assist", "name": "a", "fraction": 0.5}, {"kind": "gravity_assist", "name": "a", "fraction": 0.2}]),
            "loads[1].name",
            "unique",
        ),
        (json!([{"kind": "gravity_assist", "name": "a", "fraction": 1.5}]), "loads[0].fraction", "[0, 1]"),
        (
            json!([{"kind": "joint_torque", "name": "a", "torque_nm": {"wrist": 1.0}}]),
            "loads[0].torque_nm.wrist",
            "unknown coordinate",
        ),
        (json!([{"kind": "joint_torque", "name": "a"}]), "loads[0]", "exactly one of `torque_nm` and `table`"),
        (json!([{"kind": "magnet", "name": "a"}]), "loads[0]", "unknown variant"),
    ];
    for (loads, field, reason) in cases {
        let e = err_of("planar_arm.json", loads);
        assert!(e.contains("planar_arm.json"), "the error names the file: {e}");
        assert!(e.contains(&format!("`{field}")), "the error names `{field}`: {e}");
        assert!(e.contains(reason), "the error says `{reason}`: {e}");
    }
}

#[test]
fn the_shipped_curl_field_reach_and_assistance_study_load() {
    let p = load("planar_arm_curl.json");
    assert_eq!(p.loads.items.len(), 1);
    assert!(p.loads.items[0].known);
    let study = sinew::run::study::Study::from_file(problem_path("studies/assistance.json")).unwrap();
    assert!(study.variants.len() >= 3);
    // The fractions sweep 0 … 1 on the one `gravity_assist` load.
    let fractions: Vec<f64> = study
        .variants
        .iter()
        .filter_map(|v| match v.problem.loads.items.first().map(|l| &l.kind) {
            Some(sinew::model::loads::LoadKind::GravityAssist { fraction }) => Some(*fraction),
            _ => None,
        })
        .collect();
    assert_eq!(fractions.first(), Some(&0.0));
    assert_eq!(fractions.last(), Some(&1.0));
}
