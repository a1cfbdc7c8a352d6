//! Regression tests for the defects of the reliability sweep that live in the library
//! (problem validation, the loop, the closed loop): one test per defect, named after it.
//! The command-line ones (closed stdout, atomic figures, …) are in tests/cli.rs.

use crate::common::*;
use serde_json::{json, Value};
use sinew::run::simulate::simulate;
use sinew::run::simulate::simulate_with;
use sinew::sim::{Observer, SimOptions, StepRecord};
use sinew::Problem;
use std::path::Path;

fn shoulder_json() -> Value {
    serde_json::from_str(&std::fs::read_to_string(problem_path("shoulder.json")).unwrap()).unwrap()
}

fn rejected(v: &Value) -> String {
    Problem::from_json_str(&v.to_string(), Path::new("broken/shoulder.json")).expect_err("must be rejected").to_string()
}

fn assert_names(msg: &str, field: &str, reason: &str) {
    assert!(msg.starts_with("broken/shoulder.json"), "error must name the file: {msg}");
    assert!(msg.contains(field), "error must name the field `{field}`: {msg}");
    assert!(msg.contains(reason), "error must give the reason `{reason}`: {msg}");
}

/// Counts records without keeping them.
#[derive(Default)]
struct Count {
    records: usize,
    last_t: f64,
}

impl Observer for Count {
    fn record(&mut self, rec: &StepRecord) -> sinew::Result<()> {
        self.records += 1;
        self.last_t = rec.t;
        Ok(())
    }
}

#[test]
fn item_1_impossible_runs_are_refused_before_they_start() {
    for (t_end, dt) in [(1e6, 1e-3), (1e30, 1e-3), (5.0, 1e-300)] {
        let mut v = shoulder_json();
        v["simulation"] = json!({"t_end_s": t_end, "dt_s": dt});
        assert_names(&rejected(&v), "simulation.t_end_s", "exceeds the cap");
    }
    // The same through run options (the CLI's --t-end / --dt), with no step taken.
    let p = load("shoulder.json");
    for (t_end, dt) in [(1e6, 1e-3), (f64::INFINITY, 1e-3), (5.0, 1e-300)] {
        let o = SimOptions { t_end_s: t_end, dt_s: dt, ..p.sim_options() };
        let mut count = Count::default();
        let err = simulate_with(&p, &o, &mut count).unwrap_err().to_string();
        assert!(err.contains("simulation.t_end_s") || err.contains("simulation.dt_s"), "{err}");
        assert_eq!(count.records, 0, "nothing ran");
    }
}

#[test]
fn item_1_the_observed_loop_streams_records_without_keeping_them() {
    let p = load("shoulder.json");
    let o = SimOptions { t_end_s: 0.2, ..p.sim_options() };
    let mut count = Count::default();
    let run = simulate_with(&p, &o, &mut count).unwrap();
    assert_eq!(count.records, 201);
    assert!(run.trace.steps.is_empty(), "simulate_with keeps no trace");
    assert!((run.last.t - 0.2).abs() < 1e-12 && (count.last_t - 0.2).abs() < 1e-12);
    // The same run in memory gives the same final state and summary.
    let full = simulate(&p, &o).unwrap();
    assert_eq!(full.last.q, run.last.q);
    let mut builder = sinew::report::SummaryBuilder::new(&p, &o);
    let streamed = {
        let _ = simulate_with(&p, &o, &mut builder).unwrap();
        builder.finish(&p, &run)
    };
    let stored = sinew::report::summarise(&p, &full);
    assert_eq!(streamed.tracking, stored.tracking);
    assert_eq!(streamed.muscles.len(), stored.muscles.len());
    for (a, b) in streamed.muscles.iter().zip(&stored.muscles) {
        assert_eq!((a.effort_share, a.peak_rate, a.final_force_n), (b.effort_share, b.peak_rate, b.final_force_n));
    }
}

#[test]
fn item_5_names_used_in_paths_are_single_components() {
    for bad in ["../../escaped", "/tmp/abs", "a/b", "a\\b", "..", "."] {
        let mut v = shoulder_json();
        v["name"] = json!(bad);
        assert_names(&rejected(&v), "name", "single path component");
    }
}

#[test]
fn item_6_names_with_separators_quotes_or_nothing_are_rejected() {
    for (field, bad, reason) in [
        ("joints", "flex,ion", "contains"),
        ("joints", "", "must not be empty"),
        ("muscles", "DELT,1", "contains"),
        ("muscles", "DE\"LT", "contains"),
        ("muscles", "*", "stands for every muscle"),
        ("bodies", "hum;erus", "contains"),
    ] {
        let mut v = shoulder_json();
        v[field][0]["name"] = json!(bad);
        assert_names(&rejected(&v), &format!("{field}[0].name"), reason);
    }
}

#[test]
fn item_7_text_after_the_object_is_an_error() {
    let text = shoulder_json().to_string() + "\n<<<<<<< HEAD\n";
    let err = Problem::from_json_str(&text, Path::new("broken/shoulder.json")).unwrap_err().to_string();
    assert!(err.contains("broken/shoulder.json") && err.contains("after the JSON"), "{err}");
}

#[test]
fn item_7_unknown_fields_in_a_reference_start_are_errors() {
    let mut v = shoulder_json();
    v["initial_state"] = json!({"type": "reference_start", "spread_deg": 10});
    assert_names(&rejected(&v), "initial_state", "spread_deg");
}

#[test]
fn item_7_solver_settings_are_validated() {
    for (solver, field, reason) in [
        (json!({"max_iter": 0}), "resolver.qp.solver.max_iter", "at least 1"),
        (json!({"feas_tol": -1}), "resolver.qp.solver.feas_tol", "positive"),
        (json!({"opt_tol": 0}), "resolver.qp.solver.opt_tol", "positive"),
        (json!({"penalty": -3}), "resolver.qp.solver.penalty", "positive"),
    ] {
        let mut v = shoulder_json();
        v["resolver"]["qp"] = json!({"solver": solver});
        assert_names(&rejected(&v), field, reason);
    }
    let mut v = shoulder_json();
    v["resolver"]["pinv"] = json!({"residual_tol": -1e-3});
    assert_names(&rejected(&v), "resolver.pinv.residual_tol", "≥ 0");
}

#[test]
fn item_7_a_huge_axis_is_normalised_without_overflow() {
    let mut v = shoulder_json();
    let axis = v["joints"][0]["axis"].clone();
    let scaled: Vec<f64> = axis.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() * 1e200).collect();
    v["joints"][0]["axis"] = json!(scaled);
    let p = Problem::from_json_str(&v.to_string(), Path::new("x.json")).unwrap();
    let base = load("shoulder.json");
    assert!((p.model.tree.joints[0].axis - base.model.tree.joints[0].axis).norm() < 1e-15);
    let mut v = shoulder_json();
    v["joints"][0]["axis"] = json!([0.0, 0.0, 0.0]);
    assert_names(&rejected(&v), "joints[0].axis", "non-zero");
}

#[test]
fn item_8_a_run_that_stops_being_finite_is_an_error_naming_the_quantity_and_time() {
    let mut v = shoulder_json();
    v["controller"] = json!({"kp": 1e300, "kd": 1e300});
    let p = Problem::from_json_str(&v.to_string(), Path::new("x.json")).unwrap();
    let mut count = Count::default();
    let o = SimOptions { t_end_s: 1.0, ..p.sim_options() };
    let err = simulate_with(&p, &o, &mut count).expect_err("must fail").to_string();
    assert!(err.contains("t = ") && (err.contains("finite") || err.contains("singular")), "{err}");
    // A huge random spread is refused at validation.
    let mut v = shoulder_json();
    v["initial_state"] = json!({"type": "random_around_target", "spread_deg": 1e308});
    assert_names(&rejected(&v), "initial_state.spread_deg", "[0, 180]");
}

#[test]
fn item_9_an_error_in_muscle_defaults_names_muscle_defaults() {
    let mut v = shoulder_json();
    v["muscle_defaults"]["parallel_element"] = json!({"onset": 0, "width": 0.26});
    assert_names(&rejected(&v), "muscle_defaults.parallel_element.onset", "positive");
}

#[test]
fn item_12_starting_exactly_at_gimbal_lock_is_reported_as_singular() {
    for q2 in [90.0, -90.0] {
        let mut v = shoulder_json();
        v["initial_state"] = json!({"type": "fixed", "q_deg": [50.0, q2, -45.0]});
        let p = Problem::from_json_str(&v.to_string(), Path::new("x.json")).unwrap();
        let err = simulate(&p, &SimOptions { t_end_s: 0.1, ..p.sim_options() }).unwrap_err().to_string();
        assert!(err.contains("singular"), "q2 = {q2}: {err}");
    }
}

#[test]
fn recruitment_under_the_pinv_resolver_is_rejected() {
    let mut v = shoulder_json();
    v["resolver"]["kind"] = json!("pinv");
    v["resolver"]["recruitment"] = json!({"INFSP": 0.001});
    assert_names(&rejected(&v), "resolver.recruitment", "QP resolver");
    // Accepted under the QP, refused when a run asks for the pinv.
    v["resolver"]["kind"] = json!("qp");
    let p = Problem::from_json_str(&v.to_string(), Path::new("x.json")).unwrap();
    let o = SimOptions { resolver: sinew::ResolverKind::Pinv, t_end_s: 0.1, ..p.sim_options() };
    assert!(simulate(&p, &o).unwrap_err().to_string().contains("resolver.recruitment"));
}

#[test]
fn per_muscle_overrides_with_a_star_and_named_entries() {
    let mut v = shoulder_json();
    v["resolver"]["weights"] = json!({"*": 2.0, "SUPSP": 10.0});
    v["resolver"]["muscle_limits"] = json!({"*": {"a_max": 0.9}, "TMAJ": {"a_max": 0.5, "force_min_frac": 0.02}});
    let p = Problem::from_json_str(&v.to_string(), Path::new("x.json")).unwrap();
    let supsp = p.model.muscle_index("SUPSP").unwrap();
    let tmaj = p.model.muscle_index("TMAJ").unwrap();
    for i in 0..p.model.n_muscles() {
        assert_eq!(p.weights[i], if i == supsp { 10.0 } else { 2.0 });
        let l = &p.limits[i];
        if i == tmaj {
            assert_eq!((l.a_max, l.force_min_frac), (0.5, 0.02));
        } else {
            assert_eq!((l.a_max, l.force_min_frac), (0.9, p.resolver.limits.force_min_frac));
        }
    }
    let mut v = shoulder_json();
    v["resolver"]["muscle_limits"] = json!({"TMAJ": {"a_min": 0.5, "a_max": 0.4}});
    assert_names(&rejected(&v), "resolver.muscle_limits.TMAJ.a_max", "a_min < a_max");
    let mut v = shoulder_json();
    v["resolver"]["muscle_limits"] = json!({"NOPE": {"a_max": 0.4}});
    assert_names(&rejected(&v), "resolver.muscle_limits.NOPE", "unknown muscle");
}
