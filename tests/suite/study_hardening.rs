//! Studies survive bad input: runs that cannot start or that panic are failed runs; damaged
//! part and `runs/` files are errors naming the file and field (never a panic); the
//! fingerprint covers the files a problem reads; text after a JSON object is an error;
//! `--resume` says how many runs it reused; variant errors name the study field.

use crate::common::*;
use serde_json::Value;
use sinew::run::study::{merge_parts, run_study, RunConfig, Study};
use sinew::SinewError;
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-hardening-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A study file in `dir` on `base` (default: the bundled shoulder problem).
fn write_study_on(dir: &Path, name: &str, base: &Path, body: &str) -> PathBuf {
    let text = format!(r#"{{"name": "{name}", "base": {:?}, {body}}}"#, base.to_str().unwrap());
    let p = dir.join(format!("{name}.json"));
    std::fs::write(&p, text).unwrap();
    p
}

fn write_study(dir: &Path, name: &str, body: &str) -> PathBuf {
    write_study_on(dir, name, &problem_path("shoulder.json"), body)
}

const QUICK: &str = r#""seeds": [0, 1], "t_end_s": 0.05,
    "variants": [{"name": "baseline"}, {"name": "weak SUPSP", "capacity": {"SUPSP": 0.5}}]"#;

fn cfg(out: Option<&Path>, shard: Option<(usize, usize)>) -> RunConfig {
    RunConfig { jobs: 2, shard, out_dir: out.map(Path::to_path_buf), ..RunConfig::default() }
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn write_json(p: &Path, v: &Value) {
    std::fs::write(p, serde_json::to_string_pretty(v).unwrap()).unwrap();
}

/// A change to a JSON file.
type Edit = Box<dyn Fn(&mut Value)>;

/// (file, field) of an error.
fn file_field(e: SinewError) -> (PathBuf, String) {
    match e {
        SinewError::Invalid { path, field, .. } | SinewError::Parse { path, field, .. } => (path, field),
        other => panic!("unexpected error {other}"),
    }
}

#[test]
fn impossible_run_lengths_are_refused_when_the_study_is_loaded() {
    // The step cap is checked once, when the study is validated: every run would fail, so
    // the study file is the error (naming it and the field), before anything runs.
    let root = tmp_dir("steps");
    for (k, run) in [r#""t_end_s": 1e6"#, r#""t_end_s": 0.05, "dt_s": 1e-300"#].iter().enumerate() {
        let body = format!(
            r#""seeds": [0], {run}, "variants": [{{"name": "baseline"}}, {{"name": "w", "weights": {{"SUPSP": 2}}}}]"#
        );
        let path = write_study(&root, &format!("long{k}"), &body);
        let err = Study::from_file(&path).unwrap_err();
        let msg = err.to_string();
        let (file, field) = file_field(err);
        assert_eq!((file, field.as_str()), (path.clone(), "t_end_s"), "case {k}: {msg}");
        assert!(msg.contains("exceeds the cap"), "case {k}: {msg}");
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_panicking_job_is_a_failed_run_and_the_others_complete() {
    let root = tmp_dir("panic");
    let mut study = Study::from_file(write_study(&root, "panic", QUICK)).unwrap();
    // A problem no loader would build: no per-muscle limits (indexing them panics).
    study.variants[1].problem.limits.clear();
    let report = run_study(&study, &cfg(None, None)).unwrap();
    for seed in [0, 1] {
        assert!(report.run("baseline", seed).unwrap().ok());
        let r = report.run("weak SUPSP", seed).unwrap();
        assert!(r.reason().is_some_and(|why| why.contains("panicked")), "{:?}", r.reason());
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn damaged_part_files_are_rejected_naming_the_file_and_field() {
    let root = tmp_dir("parts");
    let study = Study::from_file(write_study(&root, "parts", QUICK)).unwrap();
    let good = root.join("good");
    for k in 0..2 {
        run_study(&study, &cfg(Some(&good), Some((k, 2)))).unwrap();
    }
    let merged = merge_parts(std::slice::from_ref(&good)).unwrap();
    let part0 = read_json(&good.join("study-part-0-of-2.json"));
    let edits: Vec<(&str, Edit)> = vec![
        ("header.seeds", Box::new(|v| v["header"]["seeds"] = Value::Array(vec![]))),
        ("header.total_jobs", Box::new(|v| v["header"]["variants"].as_array_mut().unwrap().truncate(1))),
        ("header.baseline", Box::new(|v| v["header"]["baseline"] = "nobody".into())),
        ("header.muscles", Box::new(|v| v["header"]["muscles"] = Value::Array(vec![]))),
        ("jobs[0].muscles", Box::new(|v| v["header"]["muscles"][0] = "XXX".into())),
        ("jobs[0].muscles", Box::new(|v| _ = v["jobs"][0]["muscles"].as_array_mut().unwrap().pop())),
        ("jobs[1]", Box::new(|v| v["jobs"][1].as_object_mut().unwrap().remove("tracking").map(|_| ()).unwrap())),
        ("shard", Box::new(|v| v["shard"] = serde_json::json!([0, 0]))),
    ];
    for (k, (field, edit)) in edits.iter().enumerate() {
        let dir = root.join(format!("bad{k}"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut v = part0.clone();
        edit(&mut v);
        let bad = dir.join("study-part-0-of-2.json");
        write_json(&bad, &v);
        std::fs::copy(good.join("study-part-1-of-2.json"), dir.join("study-part-1-of-2.json")).unwrap();
        let (f, fld) = file_field(merge_parts(&[dir]).unwrap_err());
        assert_eq!(f, bad, "case {k}");
        assert!(fld.starts_with(field), "case {k}: field `{fld}`, expected `{field}`");
    }
    // Text after the object (a merge conflict marker).
    let dir = root.join("trailing");
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(good.join("study-part-0-of-2.json")).unwrap();
    std::fs::write(dir.join("study-part-0-of-2.json"), format!("{text} <<<<<<< HEAD\n")).unwrap();
    std::fs::copy(good.join("study-part-1-of-2.json"), dir.join("study-part-1-of-2.json")).unwrap();
    let err = merge_parts(std::slice::from_ref(&dir)).unwrap_err();
    assert!(err.to_string().contains("study-part-0-of-2.json"), "{err}");
    assert!(matches!(err, SinewError::Parse { .. }), "{err}");
    // Muscles listed in another order are matched by name.
    let dir = root.join("reordered");
    std::fs::create_dir_all(&dir).unwrap();
    let mut v = part0.clone();
    for j in v["jobs"].as_array_mut().unwrap() {
        if let Some(m) = j["muscles"].as_array_mut() {
            m.reverse();
        }
    }
    write_json(&dir.join("study-part-0-of-2.json"), &v);
    std::fs::copy(good.join("study-part-1-of-2.json"), dir.join("study-part-1-of-2.json")).unwrap();
    assert_eq!(merge_parts(&[dir]).unwrap().without_wall_clock(), merged.without_wall_clock());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn damaged_runs_files_are_rejected_on_resume_and_resume_counts_what_it_reused() {
    let root = tmp_dir("runs");
    let study = Study::from_file(write_study(&root, "runs", QUICK)).unwrap();
    let out = root.join("out");
    let first = run_study(&study, &cfg(Some(&out), None)).unwrap();
    assert_eq!((first.execution.reused, first.execution.simulated), (0, 4));
    let again = run_study(&study, &RunConfig { resume: true, ..cfg(Some(&out), None) }).unwrap();
    assert_eq!((again.execution.reused, again.execution.simulated), (4, 0));
    assert_eq!(again.without_wall_clock(), first.without_wall_clock());
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("runs")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    let original = std::fs::read_to_string(&files[1]).unwrap();
    let edits: Vec<(&str, Edit)> = vec![
        ("muscles", Box::new(|v| _ = v["muscles"].as_array_mut().unwrap().pop())),
        ("variant", Box::new(|v| v["variant"] = "someone else".into())),
        ("index", Box::new(|v| v["index"] = 99.into())),
        ("tracking", Box::new(|v| v["tracking"] = Value::Null)),
    ];
    for (field, edit) in &edits {
        let mut v: Value = serde_json::from_str(&original).unwrap();
        edit(&mut v);
        write_json(&files[1], &v);
        let err = run_study(&study, &RunConfig { resume: true, ..cfg(Some(&out), None) }).unwrap_err();
        let msg = err.to_string();
        let (f, fld) = file_field(err);
        assert_eq!(f, files[1], "{msg}");
        assert!(fld.contains(field) || msg.contains(field), "field `{fld}` for `{field}`: {msg}");
    }
    std::fs::write(&files[1], format!("{original}\n}} <<<<<<< HEAD\n")).unwrap();
    let err = run_study(&study, &RunConfig { resume: true, ..cfg(Some(&out), None) }).unwrap_err();
    assert!(matches!(&err, SinewError::Parse { path, .. } if *path == files[1]), "{err}");
    std::fs::write(&files[1], &original).unwrap();
    assert!(run_study(&study, &RunConfig { resume: true, ..cfg(Some(&out), None) }).is_ok());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn the_fingerprint_covers_the_reference_table() {
    let root = tmp_dir("table");
    let mut problem: Value = read_json(&problem_path("shoulder.json"));
    problem["reference"] = serde_json::json!({"type": "table", "file": "traj.csv"});
    let base = root.join("arm.json");
    write_json(&base, &problem);
    let csv = root.join("traj.csv");
    std::fs::write(&csv, "t,q1_deg,q2_deg,q3_deg\n0,50,27,-45\n1,50,27,-45\n").unwrap();
    let path = write_study_on(&root, "tab", &base, QUICK);
    let s1 = Study::from_file(&path).unwrap();
    assert_eq!(s1.base.inputs, vec![base.clone(), csv.clone()]);
    let (out, shards) = (root.join("out"), root.join("shards"));
    run_study(&s1, &cfg(Some(&out), None)).unwrap();
    run_study(&s1, &cfg(Some(&shards), Some((0, 2)))).unwrap();
    // Edit the table: another study.
    std::fs::write(&csv, "t,q1_deg,q2_deg,q3_deg\n0,50,28,-45\n1,50,28,-45\n").unwrap();
    let s2 = Study::from_file(&path).unwrap();
    assert_ne!(s1.fingerprint, s2.fingerprint);
    let resumed = run_study(&s2, &RunConfig { resume: true, ..cfg(Some(&out), None) }).unwrap();
    assert_eq!((resumed.execution.reused, resumed.execution.simulated), (0, 4));
    run_study(&s2, &cfg(Some(&shards), Some((1, 2)))).unwrap();
    let err = merge_parts(&[shards]).unwrap_err().to_string();
    assert!(err.contains("different study"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn text_after_the_study_object_is_an_error_naming_the_file() {
    let root = tmp_dir("trailing");
    let path = write_study(&root, "trail", QUICK);
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("{text} <<<<<<< HEAD\n")).unwrap();
    let err = Study::from_file(&path).unwrap_err();
    assert!(matches!(&err, SinewError::Parse { path: p, .. } if *p == path), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn cli_resume_says_how_many_runs_were_reused() {
    let root = tmp_dir("cli");
    let path = write_study(&root, "cli", QUICK);
    let out = root.join("out");
    let sinew = |extra: &[&str]| {
        let mut args = vec!["study", path.to_str().unwrap(), "--out", out.to_str().unwrap(), "--no-plots"];
        args.extend_from_slice(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_sinew")).args(&args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    assert!(sinew(&[]).contains("0 runs reused from runs/, 4 simulated"));
    let again = sinew(&["--resume"]);
    assert!(again.contains("4 runs reused from runs/, 0 simulated"), "{again}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn variants_are_validated_by_the_problem_rules_and_errors_name_the_study_field() {
    let root = tmp_dir("variants");
    let err = |body: &str, name: &str| match Study::from_file(write_study(&root, name, body)).unwrap_err() {
        SinewError::Invalid { path, field, reason } | SinewError::Parse { path, field, reason } => {
            assert!(path.ends_with(format!("{name}.json")), "{path:?}");
            (field, reason)
        }
        e => panic!("{e}"),
    };
    // Recruitment with the pseudoinverse is rejected by the problem rules.
    let (f, r) = err(
        r#""resolver": "pinv", "variants": [{"name": "b"}, {"name": "t", "recruitment": {"INFSP": 0.001}}]"#,
        "pinv",
    );
    assert_eq!(f, "variants[1].recruitment.INFSP", "{r}");
    // A limit set through `*` and one set by name that contradict each other.
    let (f, r) = err(
        r#""variants": [{"name": "b"}, {"name": "l", "limits": {"*": {"force_min_frac": 0.5}, "SUPSP": {"force_max_frac": 0.4}}}]"#,
        "limits",
    );
    assert!(f.starts_with("variants[1].limits."), "{f}: {r}");
    assert!(r.contains("force_min_frac < force_max_frac"), "{r}");
    // Precedence: `*` < named.
    let study = Study::from_file(write_study(
        &root,
        "prec",
        r#""variants": [{"name": "b"}, {"name": "l", "limits": {"*": {"a_max": 0.8}, "SUPSP": {"a_max": 0.5}}}]"#,
    ))
    .unwrap();
    let p = &study.variant("l").unwrap().problem;
    let i = p.model.muscle_index("SUPSP").unwrap();
    for (k, l) in p.limits.iter().enumerate() {
        assert_eq!(l.a_max, if k == i { 0.5 } else { 0.8 });
    }
    assert_eq!(study.variant("l").unwrap().modified_muscles.len(), p.model.n_muscles());
    let _ = std::fs::remove_dir_all(&root);
}
