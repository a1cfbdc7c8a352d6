//! Bad problem files are rejected with an error that names the file, the field and the
//! reason. One test per rejection; each starts from the valid shoulder file and breaks one
//! thing.

use crate::common::*;
use serde_json::{json, Value};
use sinew::{Problem, SinewError};
use std::path::Path;

fn shoulder_json() -> Value {
    serde_json::from_str(&std::fs::read_to_string(problem_path("shoulder.json")).unwrap()).unwrap()
}

fn check(v: &Value, field: &str, reason: &str) {
    let path = Path::new("broken/shoulder.json");
    let err = Problem::from_json_str(&v.to_string(), path).expect_err("must be rejected");
    let msg = err.to_string();
    assert!(msg.starts_with("broken/shoulder.json"), "error must name the file: {msg}");
    assert!(msg.contains(field), "error must name the field `{field}`: {msg}");
    assert!(msg.contains(reason), "error must give the reason `{reason}`: {msg}");
}

#[test]
fn the_unbroken_file_is_accepted() {
    Problem::from_json_str(&shoulder_json().to_string(), Path::new("x.json")).unwrap();
}

#[test]
fn malformed_json() {
    let err = Problem::from_json_str("{\"name\": \"x\",, }", Path::new("bad.json")).unwrap_err();
    assert!(matches!(err, SinewError::Parse { .. }));
    let msg = err.to_string();
    assert!(msg.starts_with("bad.json") && msg.contains("line 1"), "{msg}");
}

#[test]
fn unknown_field_is_an_error() {
    let mut v = shoulder_json();
    v["muscles"][2]["fmax"] = json!(10.0);
    check(&v, "muscles[2]", "unknown field `fmax`");
}

#[test]
fn unknown_top_level_field_is_an_error() {
    let mut v = shoulder_json();
    v["gravty"] = json!([0, -9.81, 0]);
    check(&v, "gravty", "unknown field");
}

#[test]
fn unknown_body_in_a_muscle_path() {
    let mut v = shoulder_json();
    v["muscles"][1]["path"][1]["body"] = json!("humorus");
    check(&v, "muscles[1].path[1].body", "unknown body `humorus`");
}

#[test]
fn unknown_joint_for_a_body() {
    let mut v = shoulder_json();
    v["bodies"][0]["joint"] = json!("elbow");
    check(&v, "bodies[0].joint", "unknown joint `elbow`");
}

#[test]
fn unknown_muscle_in_weights() {
    let mut v = shoulder_json();
    v["resolver"]["weights"] = json!({"SUPRA": 2.0});
    check(&v, "resolver.weights.SUPRA", "unknown muscle `SUPRA`");
}

#[test]
fn wrong_vector_length() {
    let mut v = shoulder_json();
    v["reference"]["target_deg"] = json!([50.0, 27.0]);
    check(&v, "reference.target_deg", "has 2 values, the model has 3 joints");
    let mut v = shoulder_json();
    v["joints"][0]["axis"] = json!([0, 0]);
    check(&v, "joints[0].axis", "invalid length 2");
}

#[test]
fn non_finite_numbers() {
    // JSON has no NaN literal; an overflowing number is the way a non-finite value arrives.
    let text = shoulder_json().to_string().replacen("1218.9", "1e999", 1);
    let err = Problem::from_json_str(&text, Path::new("nan.json")).unwrap_err().to_string();
    assert!(err.starts_with("nan.json") && err.contains("muscles[0].f_max") && err.contains("out of range"), "{err}");
    let mut v = shoulder_json();
    v["reference"]["target_deg"] = json!([50.0, null, -45.0]);
    // (serde reads a tagged section as a whole, so the path stops at the section.)
    check(&v, "reference", "invalid type: null, expected f64");
}

#[test]
fn non_positive_mass() {
    let mut v = shoulder_json();
    v["bodies"][1]["mass"] = json!(-1.1);
    check(&v, "bodies[1].mass", "must be positive");
}

#[test]
fn non_positive_lengths() {
    for field in ["l_opt", "l_slack", "f_max"] {
        let mut v = shoulder_json();
        v["muscles"][3][field] = json!(0.0);
        check(&v, &format!("muscles[3].{field}"), "must be positive");
    }
}

#[test]
fn inertia_not_positive_definite() {
    let mut v = shoulder_json();
    v["bodies"][0]["inertia"]["ixy"] = json!(0.05);
    check(&v, "bodies[0].inertia", "positive definite");
}

#[test]
fn zero_length_muscle() {
    let mut v = shoulder_json();
    // Put the humerus attachment of DELT1 exactly on its ground point: H + offset = ground.
    let h = [-0.017555, -0.007, 0.170];
    let g = [-0.007675, 0.01793, 0.105465];
    v["muscles"][0]["path"][1]["point"] = json!([g[0] - h[0], g[1] - h[1], g[2] - h[2]]);
    check(&v, "muscles[0].path[1]", "zero-length");
}

#[test]
fn muscle_needs_exactly_one_geometry() {
    let mut v = shoulder_json();
    v["muscles"][0]["constant_moment_arms"] = json!({"length_at_zero": 0.1, "moment_arms": [0.0, 0.0, 0.0]});
    check(&v, "muscles[0]", "exactly one of `path` and `constant_moment_arms`");
}

#[test]
fn non_positive_gains() {
    let mut v = shoulder_json();
    v["controller"]["kp"] = json!([4.0, 0.0, 4.0]);
    check(&v, "controller.kp[1]", "gains must be positive");
    let mut v = shoulder_json();
    v["controller"]["gamma"] = json!(-1.0);
    check(&v, "controller.gamma[0]", "gains must be positive");
}

#[test]
fn duplicate_names() {
    let mut v = shoulder_json();
    v["muscles"][1]["name"] = json!("DELT1");
    check(&v, "muscles[1].name", "duplicate muscle name `DELT1`");
}

#[test]
fn bad_simulation_settings() {
    let mut v = shoulder_json();
    v["simulation"]["dt_s"] = json!(0.0);
    check(&v, "simulation.dt_s", "must be positive");
}
