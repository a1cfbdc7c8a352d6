//! External loads through the command-line tool: the `load_<name>_…` columns, the per-load
//! summary and figure of `simulate`, the deviation report of an unknown load, and
//! `inspect --point` against the planar arm's hand-computed kinematics.

use crate::common::*;
use std::path::PathBuf;
use std::process::Command;

fn sinew(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-loads-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn simulate_writes_load_columns_summary_and_figure() {
    let out = tmp_dir("sim");
    let o = sinew(&[
        "simulate",
        problem_path("planar_arm_curl.json").to_str().unwrap(),
        "--t-end",
        "0.3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("curl") && stdout.contains("velocity_field"), "{stdout}");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for c in ["load_curl_shoulder_nm", "load_curl_elbow_nm", "load_curl_power_w", "load_curl_fx_n", "load_curl_z_m"] {
        assert!(header.contains(&c), "trajectory.csv lacks {c}");
    }
    let row: Vec<&str> = csv.lines().nth(200).unwrap().split(',').collect();
    assert_eq!(row.len(), header.len());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let load = &summary["loads"][0];
    assert_eq!(load["kind"], "velocity_field");
    // A curl field is skew: Fᵀẋ = ẋᵀBẋ = 0, it does no work.
    assert!(load["work_j"].as_f64().unwrap().abs() < 1e-9, "{load}");
    assert!(load["peak_force_n"].as_f64().unwrap() > 1.0, "{load}");
    assert!(out.join("loads.png").exists());
}

#[test]
fn an_unknown_load_reports_the_hands_deviation() {
    let dir = tmp_dir("unknown");
    let text = std::fs::read_to_string(problem_path("planar_arm_curl.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["loads"][0]["known"] = serde_json::json!(false);
    let file = dir.join("curl_unknown.json");
    std::fs::write(&file, v.to_string()).unwrap();
    let o =
        sinew(&["simulate", file.to_str().unwrap(), "--t-end", "0.6", "--no-plots", "--out", dir.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let dev = summary["loads"][0]["max_deviation_m"].as_f64().expect("max_deviation_m reported");
    assert!(dev > 1e-3, "deviation {dev} m");
    assert!(String::from_utf8_lossy(&o.stdout).contains(&format!("{:.3}", dev * 1e3)));
}

#[test]
fn inspect_point_gives_the_hands_position_velocity_and_jacobian() {
    // At q = 0 the planar arm lies along x: elbow at 0.33 m, hand 0.32 m further; both joints
    // turn about z, so ∂x/∂q_shoulder = z × (0.65, 0, 0) and ∂x/∂q_elbow = z × (0.32, 0, 0).
    let o = sinew(&[
        "inspect",
        problem_path("planar_arm.json").to_str().unwrap(),
        "--q",
        "0,0",
        "--qd",
        "1,-2",
        "--point",
        "forearm:0.32,0,0",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let p = &v["points"][0];
    let num = |x: &serde_json::Value| x.as_f64().unwrap();
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    let pos: Vec<f64> = p["position"].as_array().unwrap().iter().map(num).collect();
    assert!(close(pos[0], 0.65) && close(pos[1], 0.0) && close(pos[2], 0.0), "{pos:?}");
    let jac: Vec<Vec<f64>> =
        p["jacobian"].as_array().unwrap().iter().map(|r| r.as_array().unwrap().iter().map(num).collect()).collect();
    assert!(close(jac[1][0], 0.65) && close(jac[1][1], 0.32) && close(jac[0][0], 0.0), "{jac:?}");
    let vel: Vec<f64> = p["velocity"].as_array().unwrap().iter().map(num).collect();
    assert!(close(vel[1], 0.65 - 2.0 * 0.32), "{vel:?}");
    // A bad point is an error naming the argument and the reason.
    let o =
        sinew(&["inspect", problem_path("planar_arm.json").to_str().unwrap(), "--q", "0,0", "--point", "hand:0,0,0"]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--point") && e.contains("unknown body `hand`"), "{e}");
}
