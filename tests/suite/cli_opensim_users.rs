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

/// Width and height of a PNG file (its IHDR chunk).
fn png_size(path: &Path) -> (u32, u32) {
    let b = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(b.starts_with(b"\x89PNG\r\n\x1a\n") && &b[12..16] == b"IHDR", "{}: not a PNG", path.display());
    let be = |k: usize| u32::from_be_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]]);
    (be(16), be(20))
}

#[test]
fn a_92_muscle_static_opt_figure_comes_in_pages_with_its_actuators() {
    // Item 8: gait2392's 92 muscles were one 1200 × 8094 px figure. Now the 46 right/left
    // pairs and the residuals' panel make four pages of at most twelve panels.
    let dir = tmp_dir("so-pages");
    let out = sinew(&[
        "static-opt",
        &data("gait2392/subject01_simbody_adjusted.osim"),
        "--motion",
        &data("gait2392/subject01_walk1_Kinematics.sto"),
        "--lowpass-hz",
        "6",
        "--t-start",
        "0.6",
        "--t-end",
        "0.7",
        "--external-loads",
        &data("gait2392/foot_floor_loads.xml"),
        "--actuators",
        &data("gait2392/gait2392_SO_weak_Residual_Actuators.xml"),
        "--metabolics",
        "none",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let page = |k: usize| {
        let suffix = if k == 1 { String::new() } else { format!("_{k}") };
        dir.join(format!("static_optimization_activation{suffix}.png"))
    };
    for k in 1..=4 {
        let (w, h) = png_size(&page(k));
        assert_eq!(w, 1200, "page {k}");
        assert!(h <= 2400, "page {k} is {h} px tall");
    }
    assert!(!page(5).exists(), "a fifth page");
}

#[test]
fn a_walks_run_draws_its_residuals_and_reserves() {
    // Item 8: the actuators were not drawn. A short window of gait10dof18musc's walk.
    let dir = tmp_dir("walk-actuators");
    let out = sinew(&[
        "simulate",
        &data("gait10dof18musc/subject01.osim"),
        "--motion",
        &data("gait10dof18musc/subject_adjusted_Kinematics_q.sto"),
        "--external-loads",
        &data("gait10dof18musc/subject01_walk_grf.xml"),
        "--actuators",
        &data("gait10dof18musc/gait10dof_Reserve_Actuators.xml"),
        "--t-start",
        "0.6",
        "--t-end",
        "0.7",
        "--metabolics",
        "none",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let (w, h) = png_size(&dir.join("actuators.png"));
    // Two panels side by side: the residual forces (N) and the moments (N·m).
    assert!(w == 1200 && h < 600, "{w} × {h}");
}
