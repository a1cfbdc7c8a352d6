//! The `sinew` binary: outputs other tools read (interfaces.md) and clean failures.

mod common;
use common::*;
use std::path::PathBuf;
use std::process::Command;

fn sinew(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn inspect_json_has_the_interface_shape_and_library_values() {
    let path = problem_path("shoulder.json");
    let out = sinew(&["inspect", path.to_str().unwrap(), "--q", "0.1,-0.2,0.3", "--qd", "0.5,0.1,-0.4", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let p = load("shoulder.json");
    let (q, qd) = ([0.1, -0.2, 0.3], [0.5, 0.1, -0.4]);
    let d = p.model.dynamics(&q, &qd);
    let k = p.model.muscle_kinematics(&q, &qd);
    assert_eq!(v["q"], serde_json::json!(q));
    assert_eq!(v["qd"], serde_json::json!(qd));
    for i in 0..3 {
        for j in 0..3 {
            assert_eq!(v["mass_matrix"][i][j].as_f64().unwrap(), d.mass_matrix[(i, j)]);
        }
        assert_eq!(v["coriolis"][i].as_f64().unwrap(), d.coriolis[i]);
        assert_eq!(v["gravity"][i].as_f64().unwrap(), d.gravity[i]);
    }
    assert!((v["total_mass"].as_f64().unwrap() - 3.91836).abs() < 1e-9);
    let muscles = v["muscles"].as_array().unwrap();
    assert_eq!(muscles.len(), 8);
    for (i, m) in muscles.iter().enumerate() {
        assert_eq!(m["name"], p.model.muscles[i].name.as_str());
        assert_eq!(m["length"].as_f64().unwrap(), k.length[i]);
        let arms = m["moment_arms"].as_array().unwrap();
        assert_eq!(arms.len(), 3);
        for j in 0..3 {
            assert_eq!(arms[j].as_f64().unwrap(), k.moment_arms[(i, j)]);
        }
    }
}

#[test]
fn inspect_defaults_qd_to_zero_and_has_a_readable_form() {
    let path = problem_path("shoulder.json");
    let out = sinew(&["inspect", path.to_str().unwrap(), "--q", "0.87,0.47,-0.79", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["qd"], serde_json::json!([0.0, 0.0, 0.0]));
    assert!(v["coriolis"].as_array().unwrap().iter().all(|c| c.as_f64() == Some(0.0)));
    let out = sinew(&["inspect", path.to_str().unwrap(), "--q", "50,27,-45", "--deg"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("mass matrix") && text.contains("SUPSP"), "{text}");
}

#[test]
fn inspect_rejects_wrong_counts_and_nan() {
    let path = problem_path("shoulder.json");
    let p = path.to_str().unwrap();
    for (args, needle) in [
        (vec!["inspect", p, "--q", "0.1,0.2", "--json"], "--q: got 2 values"),
        (vec!["inspect", p, "--q", "0.1,NaN,0.2", "--json"], "not a finite number"),
        (vec!["inspect", p, "--q", "0.1,0.2,0.3", "--qd", "1", "--json"], "--qd: got 1 values"),
    ] {
        let out = sinew(&args);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{err}");
        assert!(out.stdout.is_empty(), "nothing on stdout on error");
    }
}

#[test]
fn validate_reports_summary_and_rejects_bad_files() {
    let path = problem_path("planar_arm.json");
    let out = sinew(&["validate", path.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(
        text.contains("degrees of freedom: 2")
            && text.contains("muscles: 6")
            && text.contains("total mass: 4.00000 kg"),
        "{text}"
    );

    let dir = tmp_dir("validate");
    let bad = dir.join("bad.json");
    let good = std::fs::read_to_string(problem_path("planar_arm.json")).unwrap();
    std::fs::write(&bad, good.replacen("\"mass\": 2.24", "\"mass\": -2.24", 1)).unwrap();
    let out = sinew(&["validate", bad.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.json") && err.contains("bodies[0].mass") && err.contains("positive"), "{err}");

    let out = sinew(&["validate", dir.join("missing.json").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.json: cannot read"));
}
