//! The `sinew` binary: outputs other tools read (interfaces.md) and clean failures.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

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
        // The evaluation count below is RK4's (4 per step and the final one).
        "--integrator",
        "rk4",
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

// ---------------------------------------------------------------------------------------------
// Standard output closed or full, --quiet, progress, atomic figures.

/// Run the binary with stdout = a pipe whose read end is closed before the binary writes.
fn sinew_with_closed_stdout(args: &[&str]) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    drop(child.stdout.take());
    child.wait_with_output().expect("binary ends")
}

/// Whether this system has a `/dev/full` that fails every write (a character device: in some
/// containers and sandboxes it is missing or a plain file, which takes the writes).
fn have_dev_full() -> bool {
    use std::os::unix::fs::FileTypeExt;
    let ok = std::fs::metadata("/dev/full").is_ok_and(|m| m.file_type().is_char_device());
    if !ok {
        eprintln!("skipped: /dev/full is not a character device on this system, so no full stdout can be made");
    }
    ok
}

/// Run the binary with stdout = /dev/full (every write fails with ENOSPC); callers check
/// [`have_dev_full`] first.
fn sinew_with_full_stdout(args: &[&str]) -> std::process::Output {
    let full = std::fs::OpenOptions::new().write(true).open("/dev/full").expect("/dev/full");
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).stdout(full).output().expect("binary runs")
}

fn assert_no_panic(out: &std::process::Output, what: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert_ne!(out.status.code(), Some(101), "{what}: exit status of a panic; stderr: {err}");
}

/// Decode a PNG completely (every chunk's CRC and the image data).
fn decode_png(path: &Path) -> (u32, u32) {
    let file = std::fs::File::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    reader.finish().unwrap_or_else(|e| panic!("{}: trailing data: {e}", path.display()));
    (info.width, info.height)
}

fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect()
}

const RUN_PNGS: [&str; 5] = ["tracking.png", "lyapunov.png", "rates.png", "forces.png", "activations.png"];

#[test]
fn simulate_with_a_closed_stdout_writes_every_file_and_exits_quietly() {
    let dir = tmp_dir("closed-simulate");
    let path = problem_path("shoulder.json");
    let out = sinew_with_closed_stdout(&[
        "simulate",
        path.to_str().unwrap(),
        "--resolver",
        "pinv",
        "--t-end",
        "0.1",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_no_panic(&out, "simulate | true");
    assert_eq!(out.status.code(), Some(141), "128 + SIGPIPE; stderr: {}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stderr.is_empty(), "a closed pipe is not an error: {}", String::from_utf8_lossy(&out.stderr));
    for f in ["trajectory.csv", "summary.json"].iter().chain(RUN_PNGS.iter()) {
        assert!(dir.join(f).is_file(), "{f} written before printing");
    }
    for png in RUN_PNGS {
        decode_png(&dir.join(png));
    }
}

#[test]
fn compare_with_a_closed_stdout_writes_its_files() {
    let dir = tmp_dir("closed-compare");
    let path = problem_path("shoulder.json");
    let out = sinew_with_closed_stdout(&[
        "compare",
        path.to_str().unwrap(),
        "--t-end",
        "0.05",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_no_panic(&out, "compare | true");
    assert_eq!(out.status.code(), Some(141));
    for f in ["compare.json", "compare_activations.png", "compare_effort_share.png"] {
        assert!(dir.join(f).is_file(), "{f} written before printing");
    }
}

#[test]
fn study_merge_with_a_closed_stdout_writes_the_report() {
    let dir = tmp_dir("closed-merge");
    let study = dir.join("tiny.json");
    let base = problem_path("shoulder.json");
    std::fs::write(
        &study,
        format!(
            r#"{{"name": "tiny", "base": {:?}, "seeds": [0], "t_end_s": 0.05, "variants": [{{"name": "baseline"}}]}}"#,
            base.to_str().unwrap()
        ),
    )
    .unwrap();
    let parts = dir.join("parts");
    let out = sinew(&["study", study.to_str().unwrap(), "--shard", "0/1", "--out", parts.to_str().unwrap(), "--quiet"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let merged = dir.join("merged");
    let out = sinew_with_closed_stdout(&["study-merge", parts.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert_no_panic(&out, "study-merge | true");
    assert_eq!(out.status.code(), Some(141));
    for f in ["study.json", "study.csv"] {
        assert!(merged.join(f).is_file(), "{f} written before printing");
    }
}

#[test]
fn a_full_stdout_is_a_one_line_error_not_a_panic() {
    if !have_dev_full() {
        return;
    }
    let path = problem_path("planar_arm.json");
    let out = sinew_with_full_stdout(&["validate", path.to_str().unwrap()]);
    assert_no_panic(&out, "validate > /dev/full");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.starts_with("error: cannot write to standard output") && err.contains("No space left"), "{err}");

    let dir = tmp_dir("full-simulate");
    let path = problem_path("shoulder.json");
    let out = sinew_with_full_stdout(&[
        "simulate",
        path.to_str().unwrap(),
        "--resolver",
        "pinv",
        "--t-end",
        "0.05",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_no_panic(&out, "simulate > /dev/full");
    assert_eq!(out.status.code(), Some(1));
    for f in ["trajectory.csv", "summary.json"].iter().chain(RUN_PNGS.iter()) {
        assert!(dir.join(f).is_file(), "{f} written before printing");
    }
}

#[test]
fn quiet_prints_nothing_and_still_writes_the_files() {
    let dir = tmp_dir("quiet");
    let shoulder = problem_path("shoulder.json");
    let s = shoulder.to_str().unwrap();
    let sim_dir = dir.join("sim");
    let cmp_dir = dir.join("cmp");
    for (args, file) in [
        (
            vec!["simulate", s, "--t-end", "0.05", "--quiet", "--out", sim_dir.to_str().unwrap()],
            Some(sim_dir.join("summary.json")),
        ),
        (
            vec!["compare", s, "--t-end", "0.05", "-q", "--out", cmp_dir.to_str().unwrap()],
            Some(cmp_dir.join("compare.json")),
        ),
        (vec!["validate", s, "--quiet"], None),
        (vec!["--quiet", "inspect", s, "--q", "0.1,0.2,0.3", "--json"], None),
    ] {
        let out = sinew(&args);
        assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(out.stdout.is_empty(), "{args:?} printed {}", String::from_utf8_lossy(&out.stdout));
        assert!(out.stderr.is_empty(), "{args:?} printed {}", String::from_utf8_lossy(&out.stderr));
        if let Some(f) = file {
            assert!(f.is_file(), "{args:?}: {} not written", f.display());
        }
    }
    // Errors are still reported.
    let out = sinew(&["validate", dir.join("missing.json").to_str().unwrap(), "--quiet"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("missing.json"));
}

#[test]
fn no_progress_bar_when_stderr_is_not_a_terminal() {
    let dir = tmp_dir("no-bar");
    let path = problem_path("shoulder.json");
    // Long enough for a bar to be drawn if it were shown.
    let out = sinew(&[
        "simulate",
        path.to_str().unwrap(),
        "--resolver",
        "pinv",
        "--t-end",
        "1.5",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains('\r') && !err.contains('\u{1b}'), "progress drawn on a pipe: {err:?}");
    assert!(err.lines().all(|l| l.starts_with("warning: ")), "only warnings on stderr: {err:?}");
}

#[test]
fn concurrent_runs_into_one_folder_leave_whole_figures_and_no_temporary_files() {
    let dir = tmp_dir("concurrent");
    let path = problem_path("shoulder.json");
    for round in 0..2 {
        let spawn = |seed: &str| {
            Command::new(env!("CARGO_BIN_EXE_sinew"))
                .args(["simulate", path.to_str().unwrap(), "--resolver", "pinv", "--seed", seed, "--t-end", "0.2"])
                .args(["--quiet", "--out", dir.to_str().unwrap()])
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        };
        let (a, b) = (spawn("1"), spawn("2"));
        for c in [a, b] {
            let out = c.wait_with_output().unwrap();
            assert!(out.status.success(), "round {round}: {}", String::from_utf8_lossy(&out.stderr));
        }
        for png in RUN_PNGS {
            let (w, h) = decode_png(&dir.join(png));
            assert!(w > 100 && h > 100, "{png}");
        }
        assert!(temp_files(&dir).is_empty(), "round {round}: left {:?}", temp_files(&dir));
    }
}

// ---------------------------------------------------------------------------------------------
// Errors users met.

#[test]
fn a_missing_file_names_the_os_error_once() {
    let dir = tmp_dir("missing");
    let out = sinew(&["validate", dir.join("nope.json").to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(err.contains("nope.json: cannot read"), "{err}");
}

#[test]
fn a_reference_table_without_a_header_is_rejected() {
    let dir = tmp_dir("csv-header");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("planar_arm.json")).unwrap()).unwrap();
    v["reference"] = serde_json::json!({"type": "table", "file": "reach.csv"});
    let problem = dir.join("reach.json");
    std::fs::write(&problem, v.to_string()).unwrap();
    std::fs::write(dir.join("reach.csv"), "0, 45, 70\n1, 75, 100\n2, 75, 100\n").unwrap();
    let out = sinew(&["validate", problem.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("reach.csv") && err.contains("header line is required") && err.contains("_deg"), "{err}");
    // With the header the same table loads, in degrees.
    std::fs::write(dir.join("reach.csv"), "t, shoulder_deg, elbow_deg\n0, 45, 70\n1, 75, 100\n2, 75, 100\n").unwrap();
    let out = sinew(&["validate", problem.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("reference target: [75.0, 100.0] deg"));
}

// ---------------------------------------------------------------------------------------------
// Large chains, defaults, limit warnings.

/// A planar chain of `n` revolute joints about z, one body each, two constant-arm muscles
/// (agonist, antagonist) per joint, stepping 5° per joint from rest at 0.
fn chain_problem(n: usize) -> serde_json::Value {
    let joints: Vec<_> = (0..n)
        .map(|j| serde_json::json!({"name": format!("j{j}"), "origin": [if j == 0 { 0.0 } else { 0.05 }, 0, 0], "axis": [0, 0, 1]}))
        .collect();
    let bodies: Vec<_> = (0..n)
        .map(|j| {
            serde_json::json!({"name": format!("link{j}"), "joint": format!("j{j}"), "origin": [0, 0, 0], "mass": 0.2,
                "com": [0.025, 0, 0], "inertia": {"ixx": 1e-4, "iyy": 1e-4, "izz": 1e-4}})
        })
        .collect();
    let muscles: Vec<_> = (0..2 * n)
        .map(|k| {
            let (j, sign) = (k / 2, if k % 2 == 0 { 1.0 } else { -1.0 });
            let mut arms = vec![0.0; n];
            arms[j] = 0.01 * sign;
            serde_json::json!({"name": format!("m{j}_{}", if sign > 0.0 { "flex" } else { "ext" }), "f_max": 200,
                "l_opt": 0.1, "l_slack": 0.05, "constant_moment_arms": {"length_at_zero": 0.15, "moment_arms": arms}})
        })
        .collect();
    serde_json::json!({
        "name": format!("chain{n}"),
        "gravity": [0.0, 0.0, 0.0],
        "joints": joints,
        "bodies": bodies,
        "muscles": muscles,
        "controller": {"kp": 4.0, "kd": 4.0, "lambda": 1000.0, "gamma": 20000.0},
        "reference": {"type": "step", "target_deg": vec![5.0; n]},
        "initial_state": {"type": "fixed", "q_deg": vec![0.0; n]},
        "resolver": {"kind": "pinv"},
        "simulation": {"t_end_s": 0.01, "dt_s": 0.001}
    })
}

#[test]
fn a_forty_joint_chain_validates_and_simulates() {
    let dir = tmp_dir("chain40");
    let problem = dir.join("chain40.json");
    std::fs::write(&problem, serde_json::to_string_pretty(&chain_problem(40)).unwrap()).unwrap();
    let out = sinew(&["validate", problem.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("degrees of freedom: 40"));
    let run = dir.join("run");
    let out = sinew(&[
        "simulate",
        problem.to_str().unwrap(),
        "--t-end",
        "0.01",
        "--no-plots",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["muscles"].as_array().unwrap().len(), 80);
    assert!(s["lyapunov"]["v0"].as_f64().unwrap().is_finite());
}

#[test]
fn the_planar_arm_runs_the_qp_by_default() {
    let dir = tmp_dir("planar-default");
    let path = problem_path("planar_arm.json");
    let out =
        sinew(&["simulate", path.to_str().unwrap(), "--t-end", "0.05", "--no-plots", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["resolver"], "qp");
}

#[test]
fn a_run_that_breaks_a_limit_warns_once_per_muscle() {
    // The pseudoinverse drives the planar arm's brachialis far beyond F_max (the QP does not).
    let dir = tmp_dir("limit-warnings");
    let path = problem_path("planar_arm.json");
    let args = ["simulate", path.to_str().unwrap(), "--resolver", "pinv", "--no-plots", "--out", dir.to_str().unwrap()];
    let out = sinew(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    let warnings: Vec<&str> = err.lines().filter(|l| l.starts_with("warning: ")).collect();
    assert!(!warnings.is_empty(), "no warning on stderr: {err}");
    for w in &warnings {
        for part in w.splitn(3, ": ").nth(2).unwrap().split("; ") {
            let known = ["a > a_max (", "F > F_max (", "F < F_min ("].iter().any(|l| part.starts_with(l));
            assert!(known && part.ends_with("% of the run"), "{w}");
        }
    }
    let brachialis: Vec<&&str> = warnings.iter().filter(|w| w.starts_with("warning: brachialis: ")).collect();
    assert_eq!(brachialis.len(), 1, "{warnings:?}");
    assert!(
        brachialis[0].contains("a > a_max (1.00)") && brachialis[0].contains("F > F_max (700.0 N)"),
        "{}",
        brachialis[0]
    );
    let mut muscles: Vec<&str> = warnings.iter().map(|w| w.split(": ").nth(1).unwrap()).collect();
    let n = muscles.len();
    muscles.sort();
    muscles.dedup();
    assert_eq!(muscles.len(), n, "one line per muscle: {warnings:?}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("warning: "), "warnings go to stderr");
    // The QP keeps the brachialis within its limits.
    let out = sinew(&["simulate", path.to_str().unwrap(), "--no-plots", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success());
    assert!(
        !String::from_utf8_lossy(&out.stderr).contains("brachialis: a > a_max"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // --quiet silences them.
    let out = sinew(&[&args[..], &["--quiet"]].concat());
    assert!(out.status.success() && out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Pixels of exactly the colour `rgb` in a PNG (8-bit RGB).
fn count_pixels(path: &Path, rgb: [u8; 3]) -> usize {
    let file = std::fs::File::open(path).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(file)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf[..info.buffer_size()].chunks(3).filter(|p| *p == rgb).count()
}

#[test]
fn the_activation_figure_draws_the_a_max_lines() {
    // Every shoulder muscle has a_max = 1: one grey dashed line per panel, which the force
    // figure (same layout, no limits) does not have.
    let dir = tmp_dir("a-max-line");
    let path = problem_path("shoulder.json");
    let out = sinew(&["simulate", path.to_str().unwrap(), "--t-end", "0.2", "--quiet", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let grey = [90, 90, 90];
    let (with, without) =
        (count_pixels(&dir.join("activations.png"), grey), count_pixels(&dir.join("forces.png"), grey));
    assert!(with > without + 500, "limit-line pixels: activations.png {with}, forces.png {without}");
}

#[test]
fn a_failed_run_leaves_no_temporary_or_partial_files() {
    let dir = tmp_dir("failed-run");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("shoulder.json")).unwrap()).unwrap();
    for m in v["muscles"].as_array_mut().unwrap() {
        let f = m["f_max"].as_f64().unwrap();
        m["f_max"] = serde_json::json!(f * 0.01);
    }
    let problem = dir.join("weak.json");
    std::fs::write(&problem, v.to_string()).unwrap();
    let out_dir = dir.join("out");
    let out = sinew(&["simulate", problem.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
    assert!(!out.status.success());
    assert_no_panic(&out, "failed run");
    assert!(out.stdout.is_empty(), "nothing printed for a failed run");
    if out_dir.exists() {
        let left: Vec<_> = std::fs::read_dir(&out_dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}

#[test]
fn a_run_that_stops_being_finite_fails_and_keeps_its_trajectory_up_to_then() {
    let dir = tmp_dir("non-finite");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("shoulder.json")).unwrap()).unwrap();
    // Gains far too stiff for the 1 ms step: the run diverges after its first step.
    v["controller"] = serde_json::json!({"kp": 1e6, "kd": 2e3});
    let problem = dir.join("stiff.json");
    std::fs::write(&problem, v.to_string()).unwrap();
    let out_dir = dir.join("out");
    let out = sinew(&["simulate", problem.to_str().unwrap(), "--out", out_dir.to_str().unwrap(), "--no-plots"]);
    assert!(!out.status.success());
    assert_no_panic(&out, "non-finite run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("t = ") && err.contains("trajectory.csv"), "{err}");
    let csv = std::fs::read_to_string(out_dir.join("trajectory.csv")).expect("the trajectory is kept");
    assert!(csv.lines().count() >= 2 && csv.starts_with("t_s,"), "header and at least one row");
    assert!(!out_dir.join("summary.json").exists(), "no summary for a failed run");
}

#[test]
fn simulate_with_opensims_activation_cost_draws_the_activations_against_static_optimisation() {
    // arm26 imported from OpenSim (its static optimisation: OpenSim's Σa²) along its IK motion:
    // the run's activations beside static optimisation's at the same records.
    let dir = tmp_dir("vs-static-opt");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim");
    let out = sinew(&[
        "simulate",
        data.join("arm26.osim").to_str().unwrap(),
        "--motion",
        data.join("arm26_InverseKinematics.mot").to_str().unwrap(),
        "--t-end",
        "0.3",
        "--resolver",
        "effort",
        "--metabolics",
        "none",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let bytes = std::fs::read(dir.join("activations_vs_static_opt.png")).unwrap();
    assert!(bytes.starts_with(b"\x89PNG") && bytes.len() > 10_000);
    // The shoulder's own cost (Σ(F/F_max)²) has no activations of static optimisation to draw.
    let dir = tmp_dir("no-vs-static-opt");
    let p = problem_path("shoulder.json");
    let out = sinew(&["simulate", p.to_str().unwrap(), "--t-end", "0.05", "-q", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success());
    assert!(dir.join("activations.png").exists() && !dir.join("activations_vs_static_opt.png").exists());
}

#[test]
fn compare_along_a_motion_lists_what_the_closed_loop_chose_in_every_run() {
    let dir = tmp_dir("compare-closed-loop");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim");
    let out = sinew(&[
        "compare",
        data.join("arm26.osim").to_str().unwrap(),
        "--motion",
        data.join("arm26_InverseKinematics.mot").to_str().unwrap(),
        "--t-end",
        "0.2",
        "--resolvers",
        "pinv,qp",
        "--no-plots",
        "-q",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let c: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("compare.json")).unwrap()).unwrap();
    let runs = c["runs"].as_array().unwrap();
    assert!(runs.len() >= 2);
    for r in runs.iter().filter(|r| r["resolver"] != "static_opt") {
        let choices = r["closed_loop"]["choices"].as_array().expect("closed_loop.choices");
        assert!(choices.iter().any(|x| x["setting"] == "reference.lowpass_hz" && x["value"] == 6.0), "{choices:?}");
    }
}
