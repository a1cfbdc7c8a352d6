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
    assert_eq!(v["coordinates"], serde_json::json!(p.model.tree.coordinate_names()));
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

#[test]
fn simulate_writes_the_interface_files() {
    let dir = tmp_dir("simulate");
    let path = problem_path("shoulder.json");
    let out = sinew(&[
        "simulate",
        path.to_str().unwrap(),
        "--resolver",
        "pinv",
        "--seed",
        "3",
        "--t-end",
        "0.3",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["resolver"], "pinv");
    assert_eq!(s["seed"], 3);
    assert!((s["t_end"].as_f64().unwrap() - 0.3).abs() < 1e-9 && s["dt"].as_f64() == Some(0.001));
    for key in ["rms_error_deg", "final_error_deg", "settling_time_s"] {
        assert!(s["tracking"].get(key).is_some(), "tracking.{key}");
    }
    for key in ["v0", "v_end", "frac_vdot_positive"] {
        assert!(s["lyapunov"][key].is_number(), "lyapunov.{key}");
    }
    for key in ["evaluations", "mean_solve_us", "max_solve_us", "saturated"] {
        assert!(s["resolver_stats"][key].is_number(), "resolver_stats.{key}");
    }
    assert_eq!(s["resolver_stats"]["evaluations"], 4 * 300 + 1);
    let m = &s["muscles"][0];
    for key in
        ["name", "peak_rate", "rms_rate", "final_force_n", "final_activation", "effort_share", "final_activation_share"]
    {
        assert!(m.get(key).is_some(), "muscles[0].{key}");
    }
    assert!(s["wall_time_s"].is_number());
    let csv = std::fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert!(header.contains(&"t_s") && header.contains(&"force_SUPSP_n") && header.contains(&"Vdot_actual"));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 301);
    assert!(rows.iter().all(|r| r.split(',').count() == header.len()));
    for png in ["tracking.png", "lyapunov.png", "rates.png", "forces.png", "activations.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000, "{png}");
    }
}

#[test]
fn compare_writes_both_runs() {
    let dir = tmp_dir("compare");
    let path = problem_path("shoulder.json");
    let out =
        sinew(&["compare", path.to_str().unwrap(), "--seed", "0", "--t-end", "0.2", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("pinv") && table.contains("qp") && table.contains("SUPSP"), "{table}");
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).unwrap()).unwrap();
    assert_eq!(c["problem"], "shoulder");
    let runs = c["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 2);
    assert_eq!(runs[0]["resolver"], "pinv");
    assert_eq!(runs[1]["resolver"], "qp");
    for png in ["compare_activations.png", "compare_effort_share.png"] {
        assert!(std::fs::read(dir.join(png)).unwrap().starts_with(b"\x89PNG"), "{png}");
    }
    let bad = sinew(&["compare", path.to_str().unwrap(), "--resolvers", "pinv,lsq"]);
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown resolver `lsq`"));
}
