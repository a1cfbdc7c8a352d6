//! Reliability of the command line (issue 30): outputs onto special files and symbolic links,
//! temporaries removed on a signal and swept when their process died, the wall-time split of
//! summary.json, non-finite results refused, bounded error lines.

use crate::common::problem_path;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn sinew(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-reliability-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn osim() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26.osim")
}

fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(sinew::io::atomic::TEMP_MARKER))
        .collect()
}

fn mkfifo(p: &Path) {
    let st = Command::new("mkfifo").arg(p).status().expect("mkfifo runs");
    assert!(st.success());
}

#[test]
fn an_output_symlink_stays_a_link_and_its_target_is_written() {
    let d = scratch("symlink");
    std::fs::write(d.join("real.json"), "old").unwrap();
    std::os::unix::fs::symlink("real.json", d.join("link.json")).unwrap();
    let out = sinew(&["import", osim().to_str().unwrap(), "--out", d.join("link.json").to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::symlink_metadata(d.join("link.json")).unwrap().file_type().is_symlink(), "the link is kept");
    let text = std::fs::read_to_string(d.join("real.json")).unwrap();
    assert!(text.contains("\"name\": \"arm26\""), "the link's target holds the problem");
    // A link to a device: the device is written through, the link and the device stay.
    std::os::unix::fs::symlink("/dev/null", d.join("null.json")).unwrap();
    let out = sinew(&["import", osim().to_str().unwrap(), "--out", d.join("null.json").to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::symlink_metadata(d.join("null.json")).unwrap().file_type().is_symlink());
    assert!(std::fs::metadata("/dev/null").unwrap().file_type().is_char_device());
    assert!(temporaries(&d).is_empty(), "{:?}", temporaries(&d));
}

#[test]
fn an_output_fifo_is_written_through_and_stays_a_fifo() {
    let d = scratch("fifo");
    let fifo = d.join("problem.json");
    mkfifo(&fifo);
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = fifo.clone();
    std::thread::spawn(move || {
        let _ = tx.send(std::fs::read_to_string(&reader));
    });
    let out = sinew(&["import", osim().to_str().unwrap(), "--out", fifo.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let got = rx.recv_timeout(Duration::from_secs(20)).expect("the reader got the problem through the FIFO").unwrap();
    assert!(got.contains("\"name\": \"arm26\""));
    assert!(std::fs::symlink_metadata(&fifo).unwrap().file_type().is_fifo(), "the FIFO is not replaced");
    // The streamed trajectory goes through a FIFO too.
    let run = d.join("run");
    std::fs::create_dir_all(&run).unwrap();
    let traj = run.join("trajectory.csv");
    mkfifo(&traj);
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = traj.clone();
    std::thread::spawn(move || {
        let _ = tx.send(std::fs::read_to_string(&reader));
    });
    let p = problem_path("planar_arm.json");
    let out = sinew(&[
        "simulate",
        p.to_str().unwrap(),
        "--t-end",
        "0.02",
        "--no-plots",
        "-q",
        "--out",
        run.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = rx.recv_timeout(Duration::from_secs(20)).unwrap().unwrap();
    assert!(csv.starts_with("t_s,") && csv.lines().count() == 22, "header and 21 rows");
    assert!(std::fs::symlink_metadata(&traj).unwrap().file_type().is_fifo());
    assert!(temporaries(&run).is_empty(), "{:?}", temporaries(&run));
}

/// Start a long run, wait until its temporaries exist, send `signal`, and check that it ends
/// by the signal and leaves no temporary.
fn interrupt_leaves_no_temporary(signal: &str) {
    let d = scratch(&format!("signal-{signal}"));
    let p = problem_path("shoulder.json");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sinew"))
        .args(["simulate", p.to_str().unwrap(), "--t-end", "5000", "--no-plots", "-q", "--out", d.to_str().unwrap()])
        .spawn()
        .unwrap();
    let start = Instant::now();
    while temporaries(&d).len() < 6 && start.elapsed() < Duration::from_secs(30) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(temporaries(&d).len(), 6, "the run writes trajectory.csv, four OpenSim files and metabolics.sto");
    let st = Command::new("kill").args([&format!("-{signal}"), &child.id().to_string()]).status().unwrap();
    assert!(st.success());
    let status = child.wait().unwrap();
    use std::os::unix::process::ExitStatusExt;
    assert!(status.signal().is_some(), "ended by the signal: {status:?}");
    assert!(temporaries(&d).is_empty(), "{signal}: {:?}", temporaries(&d));
}

#[test]
fn sigint_and_sigterm_remove_the_temporaries_of_a_run() {
    interrupt_leaves_no_temporary("INT");
    interrupt_leaves_no_temporary("TERM");
}

#[test]
fn a_run_sweeps_the_temporaries_of_dead_processes_from_its_folder() {
    let d = scratch("sweep");
    // A process id that is no longer alive: a child that has exited and been waited for.
    let mut dead = Command::new("true").spawn().unwrap();
    let dead_pid = dead.id();
    dead.wait().unwrap();
    let stale = d.join(format!(".trajectory.csv.tmp{dead_pid}-0"));
    std::fs::write(&stale, "t_s,q\n0,1\n").unwrap();
    // A temporary of a live process (this test) is not touched, nor is a file that merely
    // looks like one.
    let live = d.join(format!(".force.sto.tmp{}-7", std::process::id()));
    std::fs::write(&live, "x").unwrap();
    let other = d.join("notes.tmp1-1");
    std::fs::write(&other, "x").unwrap();
    let p = problem_path("planar_arm.json");
    let out =
        sinew(&["simulate", p.to_str().unwrap(), "--t-end", "0.01", "--no-plots", "-q", "--out", d.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(!stale.exists(), "the dead process's temporary is swept");
    assert!(live.exists() && other.exists());
}

fn wall_split(summary: &Path) -> serde_json::Map<String, serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(summary).unwrap()).unwrap();
    v["wall_split_s"].as_object().unwrap_or_else(|| panic!("{}: no wall_split_s", summary.display())).clone()
}

fn check_split(split: &serde_json::Map<String, serde_json::Value>) {
    let get = |k: &str| split[k].as_f64().unwrap_or_else(|| panic!("{k} missing"));
    let parts: f64 = ["setup", "compute", "recording", "writing", "figures", "flush_wait"].iter().map(|k| get(k)).sum();
    for k in ["setup", "compute", "recording", "writing", "figures", "flush_wait", "total"] {
        assert!(get(k) >= 0.0, "{k} = {}", get(k));
    }
    assert!(get("compute") > 0.0);
    assert!(parts <= get("total") + 1e-9 && parts >= 0.9 * get("total"), "{split:?}");
}

#[test]
fn summaries_split_the_wall_time_of_the_command() {
    let d = scratch("split");
    let p = problem_path("planar_arm.json");
    let out =
        sinew(&["simulate", p.to_str().unwrap(), "--t-end", "0.05", "-q", "--out", d.join("sim").to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let split = wall_split(&d.join("sim/summary.json"));
    check_split(&split);
    assert!(split["figures"].as_f64().unwrap() > 0.0, "the figures were drawn");
    let arm = problem_path("arm26.json");
    let mot = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26_InverseKinematics.mot");
    let so = d.join("so");
    let out = sinew(&[
        "static-opt",
        arm.to_str().unwrap(),
        "--motion",
        mot.to_str().unwrap(),
        "-q",
        "--out",
        so.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    check_split(&wall_split(&so.join("summary.json")));
    for dir in [d.join("sim"), so] {
        assert!(temporaries(&dir).is_empty(), "every deferred flush ended: {:?}", temporaries(&dir));
    }
}

#[test]
fn inspect_refuses_a_state_whose_results_are_not_finite() {
    let p = problem_path("shoulder.json");
    let out = sinew(&["inspect", p.to_str().unwrap(), "--q", "0.3,0.2,-0.1", "--qd", "1e200,0,0", "--json"]);
    assert!(!out.status.success(), "exit ≠ 0");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("not finite") && err.contains("c(q, q̇)"), "{err}");
    assert!(out.stdout.is_empty(), "no NaN printed");
}

#[test]
fn failed_resolver_evaluations_are_reported() {
    // One interior-point iteration is never enough: every QP solve of clarabel fails.
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("planar_arm.json")).unwrap()).unwrap();
    v["resolver"]["qp"] = serde_json::json!({"backend": "clarabel", "solver": {"max_iter": 1}});
    let d = scratch("failed-evals");
    let path = d.join("p.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let out = sinew(&[
        "simulate",
        path.to_str().unwrap(),
        "--resolver",
        "qp",
        "--t-end",
        "0.01",
        "--no-plots",
        "--out",
        d.join("o").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("resolver evaluations failed"), "rc {:?}: {err}", out.status);
}

#[test]
fn a_motion_shorter_than_a_step_is_blamed_on_the_motion_and_degrees_read_as_radians_are_flagged() {
    let d = scratch("motion");
    let arm = problem_path("arm26.json");
    std::fs::write(d.join("short.csv"), "t,r_shoulder_elev,r_elbow_flex\n0,0.1,0.2\n0.0005,0.1,0.2\n").unwrap();
    let out = sinew(&[
        "simulate",
        arm.to_str().unwrap(),
        "--motion",
        d.join("short.csv").to_str().unwrap(),
        "-q",
        "--out",
        d.join("a").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("short.csv: field `time`: the motion lasts 0.0005 s"), "{err}");
    assert!(!err.contains("field `simulation.dt_s`"), "{err}");
    let mut rows = String::from("t,r_shoulder_elev,r_elbow_flex\n");
    for i in 0..=100 {
        rows.push_str(&format!("{},{},{}\n", i as f64 * 0.01, 10.0 + 0.2 * i as f64, 30.0 + 0.6 * i as f64));
    }
    std::fs::write(d.join("deg.csv"), rows).unwrap();
    let mot = d.join("deg.csv");
    let out = sinew(&[
        "static-opt",
        arm.to_str().unwrap(),
        "--motion",
        mot.to_str().unwrap(),
        "--no-plots",
        "--out",
        d.join("b").to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("reach more than a full turn") && err.contains("inDegrees=yes"), "{err}");
}

/// The shoulder's problem with its muscles copied to `m` (each copy `F_max / copies`).
fn grown_shoulder(m: usize, dir: &Path) -> PathBuf {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("shoulder.json")).unwrap()).unwrap();
    let base = v["muscles"].as_array().unwrap().clone();
    let k = base.len();
    let muscles: Vec<serde_json::Value> = (0..m)
        .map(|j| {
            let mut mu = base[j % k].clone();
            mu["name"] = format!("{}_{}", base[j % k]["name"].as_str().unwrap(), j / k).into();
            mu["f_max"] = (mu["f_max"].as_f64().unwrap() * k as f64 / m as f64).into();
            mu
        })
        .collect();
    v["muscles"] = muscles.into();
    let path = dir.join(format!("shoulder_{m}.json"));
    std::fs::write(&path, v.to_string()).unwrap();
    path
}

#[test]
fn problems_of_hundreds_and_twenty_thousand_muscles_run_without_dense_matrices() {
    let d = scratch("many");
    for m in [300, 20_000] {
        let p = grown_shoulder(m, &d);
        let out = sinew(&[
            "simulate",
            p.to_str().unwrap(),
            "--resolver",
            "qp",
            "--t-end",
            "0.003",
            "--no-plots",
            "-q",
            "--out",
            d.join(format!("o{m}")).to_str().unwrap(),
        ]);
        assert!(out.status.success(), "m = {m}: {:?} {}", out.status, String::from_utf8_lossy(&out.stderr));
        let out = sinew(&["inspect", p.to_str().unwrap(), "--q", "0.87,0.47,-0.79", "--json"]);
        assert!(out.status.success(), "m = {m}: {}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["static_opt"]["status"], "solved", "m = {m}");
    }
}
