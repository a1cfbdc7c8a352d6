//! Reliability of the library (issue 30): streamed OpenSim outputs (memory does not grow with
//! a run), one writer for every output (special files, symbolic links), memory estimated
//! before an in-memory run, structured static optimisation at hundreds of muscles, values
//! refused before they make results non-finite.

use crate::common::*;
use sinew::io::table::{format_table, TableKind};
use sinew::output::opensim::{OpenSimResults, ACTIVATION_FILE, FORCE_FILE, MOTION_FILE, TRACKING_ERROR_FILE};
use sinew::run::simulate::simulate;
use sinew::sim::{Observer, RunInfo};
use std::path::PathBuf;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-reliability-lib-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn opensim_results_stream_their_rows_and_write_the_same_tables() {
    let p = load("shoulder.json");
    let mut o = p.sim_options();
    o.t_end_s = 0.6;
    let run = simulate(&p, &o).unwrap();
    let steps = &run.trace.steps;
    let d = scratch("stream");
    let mut obs = OpenSimResults::new(&p.model, &d, &p.name);
    obs.start(&RunInfo {
        problem: p.name.clone(),
        resolver: o.resolver,
        records: steps.len(),
        joint_names: run.trace.joint_names.clone(),
        joint_motion_types: run.trace.joint_motion_types.clone(),
        muscle_names: run.trace.muscle_names.clone(),
        dt_s: o.dt_s,
        load_columns: Vec::new(),
        actuator_names: Vec::new(),
        actuator_optimal_force: Vec::new(),
        actuator_columns: Vec::new(),
    });
    obs.record(&steps[0]).unwrap();
    // Streaming: no allocation per record (the rows go to the files, not into memory).
    let before = allocations();
    for r in &steps[1..] {
        obs.record(r).unwrap();
    }
    let used = allocations() - before;
    assert!(used <= 3 * (steps.len() / 300 + 1), "{used} allocations for {} records", steps.len() - 1);
    assert_eq!(obs.len(), steps.len());
    let files = obs.commit().unwrap();
    assert_eq!(files.len(), 4);
    // Byte for byte what the in-memory table writer gives.
    let time: Vec<f64> = steps.iter().map(|r| r.t).collect();
    let q: Vec<Vec<f64>> = steps.iter().map(|r| r.q.iter().map(|x| x.to_degrees()).collect()).collect();
    let a: Vec<Vec<f64>> = steps.iter().map(|r| r.activation.iter().copied().collect()).collect();
    let f: Vec<Vec<f64>> = steps.iter().map(|r| r.phi.iter().copied().collect()).collect();
    // pErr.sto: desired minus actual, rad (OpenSim CMC's).
    let e: Vec<Vec<f64>> = steps.iter().map(|r| r.q_ref.iter().zip(r.q.iter()).map(|(d, q)| d - q).collect()).collect();
    let joints = &run.trace.joint_names;
    let muscles = &run.trace.muscle_names;
    for (file, kind, labels, rows, title) in [
        (MOTION_FILE, TableKind::Motion, joints, &q, "motion"),
        (ACTIVATION_FILE, TableKind::Storage, muscles, &a, "activation"),
        (FORCE_FILE, TableKind::Storage, muscles, &f, "force"),
        (TRACKING_ERROR_FILE, TableKind::Storage, joints, &e, "pErr"),
    ] {
        let want = format_table(&format!("{}_{title}", p.name), kind, labels, &time, rows);
        assert_eq!(std::fs::read_to_string(d.join(file)).unwrap(), want, "{file}");
    }
}

#[test]
fn a_streamed_table_with_fewer_rows_than_announced_gets_the_right_header() {
    let d = scratch("short");
    let labels = vec!["a".to_string(), "b".to_string()];
    let mut t =
        sinew::io::table::TableStream::create(&d.join("t.sto"), "t", TableKind::Storage, &labels, 1000).unwrap();
    t.push_row(0.0, [1.0, 2.0].into_iter()).unwrap();
    t.push_row(0.5, [3.0, 4.5].into_iter()).unwrap();
    t.commit().unwrap();
    let want = format_table("t", TableKind::Storage, &labels, &[0.0, 0.5], &[vec![1.0, 2.0], vec![3.0, 4.5]]);
    assert_eq!(std::fs::read_to_string(d.join("t.sto")).unwrap(), want);
    let names: Vec<String> =
        std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(names, vec!["t.sto".to_string()], "no temporary left");
}

#[test]
fn a_run_too_large_for_memory_is_refused_at_its_start_with_a_memory_error() {
    if sinew::sim::memory::available_bytes().is_none() {
        eprintln!("skipped: the available memory cannot be read on this system");
        return;
    }
    let p = load("shoulder.json");
    let mut o = p.sim_options();
    o.t_end_s = 1.0;
    // 1001 records of a terabyte each (what a caller says it copies them into).
    let mut rec = sinew::sim::TraceRecorder::with_extra_bytes_per_record(1 << 40);
    let clock = std::time::Instant::now();
    let e = sinew::run::simulate::simulate_with(&p, &o, &mut rec).unwrap_err();
    assert!(matches!(e, sinew::SinewError::OutOfMemory { .. }), "{e}");
    assert!(e.to_string().contains("1001 records need about"), "{e}");
    assert!(rec.trace.steps.is_empty(), "no record was kept");
    assert!(clock.elapsed().as_secs_f64() < 30.0, "refused before the loop ran");
}

#[test]
fn a_spring_on_its_anchor_has_a_defined_zero_force() {
    // A spring with a rest length from the shoulder axis to a point on that axis: its length
    // is zero at every posture (d/‖d‖ has no direction). Its force is zero there, so the run
    // is the run without it.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("planar_arm_curl.json")).unwrap()).unwrap();
    v["loads"] = serde_json::json!([]);
    let without = sinew::Problem::from_json_str(&v.to_string(), &problem_path("planar_arm_curl.json")).unwrap();
    v["loads"] = serde_json::json!([{
        "kind": "spring_damper", "name": "on_axis", "body": "upper_arm", "point": [0.0, 0.0, 0.0],
        "anchor": [0.0, 0.0, 0.0], "stiffness_n_m": 100.0, "rest_length_m": 0.1
    }]);
    let with = sinew::Problem::from_json_str(&v.to_string(), &problem_path("planar_arm_curl.json")).unwrap();
    let mut o = with.sim_options();
    o.t_end_s = 0.05;
    let a = simulate(&with, &o).expect("the spring at zero length is defined");
    let b = simulate(&without, &o).unwrap();
    assert_eq!(a.trace.steps.len(), b.trace.steps.len());
    for (x, y) in a.trace.steps.iter().zip(&b.trace.steps) {
        assert!(x.loads.iter().all(|f| f.is_finite()));
        assert_eq!(x.q, y.q, "a zero force changes nothing");
    }
}

#[test]
fn positive_settings_whose_reciprocal_or_square_overflows_are_refused() {
    let base: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("shoulder.json")).unwrap()).unwrap();
    type Patch = Box<dyn Fn(&mut serde_json::Value)>;
    let cases: Vec<(&str, Patch)> = vec![
        ("controller.lambda[0]", Box::new(|v| v["controller"]["lambda"] = 5e-324.into())),
        ("controller.kp[0]", Box::new(|v| v["controller"]["kp"] = 1e-200.into())),
        ("resolver.weights.DELT1", Box::new(|v| v["resolver"]["weights"] = serde_json::json!({"DELT1": 5e-324}))),
        ("muscles[0].f_max", Box::new(|v| v["muscles"][0]["f_max"] = 1e-320.into())),
        ("bodies[0].origin[0]", Box::new(|v| v["bodies"][0]["origin"][0] = 1e300.into())),
        ("bodies[0].mass", Box::new(|v| v["bodies"][0]["mass"] = 1e300.into())),
        ("bodies[0].mass", Box::new(|v| v["bodies"][0]["mass"] = 5e-324.into())),
        ("bodies[0].inertia.ixx", Box::new(|v| v["bodies"][0]["inertia"]["ixx"] = 1e300.into())),
        ("muscles[0].path[0].point[1]", Box::new(|v| v["muscles"][0]["path"][0]["point"][1] = (-1e300).into())),
    ];
    for (field, patch) in cases {
        let mut v = base.clone();
        patch(&mut v);
        match sinew::Problem::from_json_str(&v.to_string(), &problem_path("shoulder.json")) {
            Err(sinew::SinewError::Invalid { field: f, reason, .. }) => {
                assert_eq!(f, field, "{reason}");
                assert!(reason.len() < 300, "the value is printed short: {reason}");
            }
            other => panic!("{field}: expected a refusal, got {:?}", other.map(|_| ())),
        }
    }
    // A load force that would make its work overflow.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("planar_arm_curl.json")).unwrap()).unwrap();
    v["loads"] = serde_json::json!([{"kind": "body_force", "name": "push", "body": "forearm", "point": [0.3, 0.0, 0.0], "force_n": [1e300, 0.0, 0.0]}]);
    match sinew::Problem::from_json_str(&v.to_string(), &problem_path("planar_arm_curl.json")) {
        Err(sinew::SinewError::Invalid { field, .. }) => assert_eq!(field, "loads[0].force_n[0]"),
        other => panic!("expected a refusal, got {:?}", other.map(|_| ())),
    }
}

#[test]
fn duplicate_labels_are_found_in_a_table_of_a_hundred_thousand_columns() {
    let d = scratch("wide");
    let k = 100_000;
    let mut header = String::from("time");
    for i in 0..k {
        header.push_str(&format!("\tc{i}"));
    }
    header.push_str("\tc17");
    let row: String = std::iter::repeat_n("\t1", k + 1).collect();
    let text = format!("wide\nendheader\n{header}\n0{row}\n1{row}\n");
    let path = d.join("wide.sto");
    std::fs::write(&path, text).unwrap();
    let clock = std::time::Instant::now();
    let e = sinew::io::table::read_table(&path).unwrap_err().to_string();
    assert!(e.contains("`c17` appears twice"), "{e}");
    // (A quadratic check took 9.6 s here; a set takes milliseconds. Generous for slow machines.)
    assert!(clock.elapsed().as_secs_f64() < 5.0, "{:?}", clock.elapsed());
}

#[test]
fn error_messages_quote_bounded_pieces_of_their_input() {
    let d = scratch("cells");
    let huge = "x".repeat(1_000_000);
    std::fs::write(d.join("cell.csv"), format!("t,a\n0,1\n1,{huge}\n")).unwrap();
    let e = sinew::io::table::read_table(&d.join("cell.csv")).unwrap_err().to_string();
    assert!(e.len() < 500 && e.contains("(1000000 characters)"), "{} bytes: {}", e.len(), &e[..200.min(e.len())]);
}
