//! The `sinew` binary as an OpenSim user meets it (issue 29): static optimisation that fails
//! says so (item 5), the limit warnings agree with the tables (item 4), OpenSim's walking
//! models set up whatever their size (item 2), their displays carry units (item 1), and the
//! comparison header is readable (item 10).

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::Command;

fn sinew(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-osim-users-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn data(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(rel).to_string_lossy().into_owned()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn a_static_opt_whose_every_frame_fails_exits_non_zero_after_writing_its_tables() {
    // gait10dof18musc's walk without ground reactions or reserves: no muscle holds the
    // pelvis up, so every frame fails.
    let dir = tmp_dir("so-all-fail");
    let out = sinew(&[
        "static-opt",
        &data("gait10dof18musc/subject01.osim"),
        "--motion",
        &data("gait10dof18musc/subject01_walk_IK.mot"),
        "--lowpass-hz",
        "6",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert_ne!(out.status.code(), Some(101), "a panic: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("failed at 151 of 151 frames") && err.contains("first frame 0") && err.contains("worst frame"),
        "{err}"
    );
    for f in ["static_optimization_activation.sto", "static_optimization_force.sto", "summary.json"] {
        assert!(dir.join(f).is_file(), "{f} is written");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["failed_frames"], 151);
}

#[test]
fn a_partial_failure_is_one_summary_line() {
    // arm26 with every muscle at 15 % of its strength: the frames of the flexed elbow fail,
    // the rest not.
    let dir = tmp_dir("so-partial");
    let mut src = source("arm26.json");
    for m in &mut src.file.muscles {
        m.f_max *= 0.15;
    }
    let problem = dir.join("arm26_weak.json");
    std::fs::write(&problem, serde_json::to_string(&src.file).unwrap()).unwrap();
    let out = sinew(&[
        "static-opt",
        problem.to_str().unwrap(),
        "--motion",
        &data("arm26_InverseKinematics.mot"),
        "--lowpass-hz",
        "6",
        "--no-plots",
        "--out",
        dir.join("so").to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("so/summary.json")).unwrap()).unwrap();
    let (failed, frames) = (s["failed_frames"].as_u64().unwrap(), s["frames"].as_u64().unwrap());
    assert!(failed > 0 && failed < frames, "a partial failure: {failed} of {frames}");
    let lines: Vec<&str> = err.lines().filter(|l| l.contains("fail")).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(
        lines[0].contains(&format!("failed at {failed} of {frames} frames")) && lines[0].contains("worst frame"),
        "{err}"
    );
}

#[test]
fn a_muscle_on_its_force_floor_draws_no_warning() {
    // The paper's default QP run: CORB sits on F_min; the LIMITS rows say 0.0 %.
    let dir = tmp_dir("fmin");
    let out = sinew(&[
        "simulate",
        problem_path("shoulder.json").to_str().unwrap(),
        "--resolver",
        "qp",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(!err.contains("F < F_min"), "{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["violations"]["steps_force_below_min"], 0);
}

#[test]
fn a_23_coordinate_gait_model_validates_and_inspects() {
    // gait2392: 23 coordinates, default kp = kd = 4 (the Lyapunov solve used to stop these).
    let model = data("gait2392/subject01_simbody_adjusted.osim");
    let out = sinew(&["validate", &model]);
    // Read and summarised; it cannot be simulated without residual actuators on the pelvis
    // (the actuation rank test, issue 31), which is the one error: no Lyapunov failure.
    let err = stderr(&out);
    assert!(!out.status.success());
    assert!(err.contains("under-actuated") && err.contains("pelvis_tx") && !err.contains("Lyapunov"), "{err}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("degrees of freedom: 23"), "{text}");
    // Translations shown in metres, rotations in degrees.
    assert!(text.contains(" m,") && text.contains(" deg"), "{text}");
    let zeros = vec!["0"; 23].join(",");
    let out = sinew(&["inspect", &model, "--q", &zeros, "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let types = v["motion_types"].as_array().unwrap();
    assert_eq!(types.iter().filter(|t| *t == "translational").count(), 3);
    assert!(!stderr(&out).contains("controller"));
}

#[test]
fn validate_shows_a_pelvis_height_in_metres() {
    let out = sinew(&["validate", &data("gait10dof18musc/subject01.osim")]);
    let text = String::from_utf8_lossy(&out.stdout);
    // The summary is printed before the under-actuation error (no muscle on the pelvis).
    assert!(stderr(&out).contains("under-actuated"), "{}", stderr(&out));
    assert!(text.contains("0.95 m") && !text.contains("54.431"), "{text}");
}

#[test]
fn the_comparison_header_rounds_the_target_as_the_start() {
    let dir = tmp_dir("cmp-header");
    let out = sinew(&[
        "compare",
        problem_path("shoulder.json").to_str().unwrap(),
        "--resolvers",
        "pinv",
        "--t-end",
        "0.05",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = String::from_utf8_lossy(&out.stdout);
    let header = text.lines().next().unwrap();
    let target = header.split("target ").nth(1).unwrap();
    for v in target.trim_start_matches('[').split(']').next().unwrap().split(',') {
        let decimals = v.trim().split('.').nth(1).map_or(0, |d| d.len());
        assert!(decimals <= 2, "{header}");
    }
}
