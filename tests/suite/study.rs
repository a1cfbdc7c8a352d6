//! What-if weighting studies: sharded runs merge into the full report, the QP's response to
//! weights and recruitment terms is monotone, capacity scaling acts on limits and activation,
//! bad study files are rejected naming the field, and failing variants are reported, not fatal.

use crate::common::*;
use sinew::math::DVec;
use sinew::math::SplitMix64;
use sinew::model::MuscleLimits;
use sinew::output::study::csv;
use sinew::output::study::table;
use sinew::qp::QpBackend;
use sinew::qp::QpSettings as SolverSettings;
use sinew::resolver::{QpResolver, QpSettings, ResolveStatus, Resolver};
use sinew::run::study::{merge_parts, run_study, RunConfig, Study};
use sinew::SinewError;
use std::path::{Path, PathBuf};
use std::process::Command;

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-study-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A study file in `dir` on the bundled shoulder problem.
fn write_study(dir: &Path, name: &str, body: &str) -> PathBuf {
    let base = problem_path("shoulder.json");
    let text = format!(r#"{{"name": "{name}", "base": {:?}, {body}}}"#, base.to_str().unwrap());
    let p = dir.join(format!("{name}.json"));
    std::fs::write(&p, text).unwrap();
    p
}

const SMALL: &str = r#""seeds": [0, 1], "t_end_s": 0.3,
    "variants": [
        {"name": "baseline"},
        {"name": "weak SUPSP", "capacity": {"SUPSP": 0.5}},
        {"grid": {"muscle": "SUPSP", "parameter": "weight", "values": [10]}}
    ]"#;

/// `run_study`, then (a full run into a folder) its report written as `sinew study` writes it.
fn run_and_write(study: &Study, cfg: &RunConfig) -> sinew::Result<sinew::run::study::StudyReport> {
    let report = run_study(study, cfg)?;
    if let (Some(dir), None) = (&cfg.out_dir, cfg.shard) {
        sinew::output::study::write_report(dir, &report, true)?;
    }
    Ok(report)
}

fn cfg(out: Option<&Path>, shard: Option<(usize, usize)>) -> RunConfig {
    RunConfig { jobs: 2, shard, out_dir: out.map(Path::to_path_buf), ..RunConfig::default() }
}

/// study.json without its wall-clock fields.
fn json_without_wall_clock(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v.as_object_mut().unwrap().remove("wall_time_s").expect("has wall_time_s");
    for r in v["runs"].as_array_mut().unwrap() {
        r.as_object_mut().unwrap().remove("wall_time_s").expect("runs have wall_time_s");
    }
    v
}

fn same_outputs(a: &Path, b: &Path) {
    assert_eq!(json_without_wall_clock(&a.join("study.json")), json_without_wall_clock(&b.join("study.json")));
    let (ca, cb) = (std::fs::read(a.join("study.csv")).unwrap(), std::fs::read(b.join("study.csv")).unwrap());
    assert_eq!(ca, cb, "study.csv differs");
    for png in ["study_shares.png", "study_sweep.png"] {
        let (x, y) = (std::fs::read(a.join(png)).unwrap(), std::fs::read(b.join(png)).unwrap());
        assert!(x.len() > 1000 && x == y, "{png} differs");
    }
}

#[test]
fn merged_sharded_run_gives_the_report_of_the_unsharded_run() {
    let root = tmp_dir("merge");
    let path = write_study(&root, "small", SMALL);
    let study = Study::from_file(&path).unwrap();
    assert_eq!(study.jobs().len(), 6);
    let full_dir = root.join("full");
    let full = run_and_write(&study, &cfg(Some(&full_dir), None)).unwrap();
    assert!(full.complete && full.runs.len() == 6 && full.failed_runs() == 0);

    // Two shards into one folder (as a Slurm array writing to results/).
    let shared = root.join("shared");
    for k in 0..2 {
        let part = run_and_write(&study, &cfg(Some(&shared), Some((k, 2)))).unwrap();
        assert!(!part.complete);
        let idx: Vec<usize> = part.runs.iter().map(|r| r.index).collect();
        assert_eq!(idx, (0..6).filter(|i| i % 2 == k).collect::<Vec<_>>(), "shard {k}/2 ran the wrong jobs");
        assert!(shared.join(format!("study-part-{k}-of-2.json")).is_file());
        assert!(!shared.join("study.json").exists(), "a shard must not write the full report");
    }
    let merged = merge_parts(std::slice::from_ref(&shared)).unwrap();
    assert_eq!(merged.without_wall_clock(), full.without_wall_clock());
    assert_eq!(csv(&merged), csv(&full));
    assert_eq!(table(&merged), table(&full));
    let merged_dir = root.join("merged");
    sinew::output::study::write_report(&merged_dir, &merged, true).unwrap();
    same_outputs(&full_dir, &merged_dir);

    // Three shards into three folders, one job each pair.
    let dirs: Vec<PathBuf> = (0..3).map(|k| root.join(format!("s{k}"))).collect();
    for (k, d) in dirs.iter().enumerate() {
        run_and_write(&study, &cfg(Some(d), Some((k, 3)))).unwrap();
    }
    let merged3 = merge_parts(&dirs).unwrap();
    assert_eq!(merged3.without_wall_clock(), full.without_wall_clock());

    // Missing shard, duplicated shard, a shard of another study: errors.
    let err = merge_parts(&dirs[..2]).unwrap_err().to_string();
    assert!(err.contains("missing") && err.contains("[2, 5]") && err.contains("shard(s) 2/3"), "{err}");
    let err = merge_parts(&[shared.clone(), shared.join("study-part-1-of-2.json")]).unwrap_err().to_string();
    assert!(err.contains("duplicated"), "{err}");
    let other = Study::from_file(write_study(&root, "small", &SMALL.replace("0.3", "0.2"))).unwrap();
    assert_ne!(other.fingerprint, study.fingerprint);
    let other_dir = root.join("other");
    run_and_write(&other, &cfg(Some(&other_dir), Some((1, 2)))).unwrap();
    let err =
        merge_parts(&[shared.join("study-part-0-of-2.json"), other_dir.join("study-part-1-of-2.json")]).unwrap_err();
    assert!(err.to_string().contains("different study"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn cli_study_shards_and_merge_reproduce_the_full_run() {
    let root = tmp_dir("cli");
    let path = write_study(&root, "small_cli", SMALL);
    let sinew = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().unwrap();
    let p = path.to_str().unwrap();
    let (full, res, merged) = (root.join("full"), root.join("results"), root.join("merged"));
    let out = sinew(&["study", p, "--out", full.to_str().unwrap(), "--jobs", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let full_stdout = String::from_utf8(out.stdout).unwrap();
    for k in 0..2 {
        let shard = format!("{k}/2");
        let out = sinew(&["study", p, "--shard", &shard, "--out", res.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let out = sinew(&["study-merge", res.to_str().unwrap(), "--out", merged.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let merged_stdout = String::from_utf8(out.stdout).unwrap();
    let table_of = |s: &str| s.split("\n\n").take(2).collect::<Vec<_>>().join("\n\n");
    assert!(full_stdout.contains("weak SUPSP") && full_stdout.contains("takes over"), "{full_stdout}");
    assert_eq!(table_of(&full_stdout), table_of(&merged_stdout));
    same_outputs(&full, &merged);
    assert!(full.join("study_shares.png").is_file());
    // Bad input: non-zero exit, the field named.
    let out = sinew(&["study", p, "--shard", "2/2"]);
    assert!(!out.status.success() && String::from_utf8_lossy(&out.stderr).contains("--shard"));
    let bad = write_study(&root, "bad", r#""variants": [{"name": "x", "weights": {"SUPSPX": 2}}]"#);
    let out = sinew(&["study", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("variants[0].weights.SUPSPX") && err.contains("bad.json"), "{err}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn raising_a_weight_never_raises_the_rate_and_recruitment_never_lowers_it() {
    // Optimality of u (with w) and u' (with w' > w) over the same feasible set gives
    // ½(w' − w)u'² ≤ ½(w' − w)u²; with c' > c, (c' − c)u ≤ (c' − c)u'.
    let weights = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0];
    let recruit = [0.0, 1e-3, 1e-2, 0.05, 0.2];
    for name in ["shoulder.json", "planar_arm.json"] {
        let p = load(name);
        let m = p.model.n_muscles();
        let mut rng = SplitMix64::new(21);
        let (mut pairs, mut strict_w, mut strict_c, mut saturated) = (0, 0, 0, 0);
        for trial in 0..150 {
            let ev = random_evaluation(&p, &mut rng);
            // Half the states with tight limits so that bounds bind.
            let limits = if trial % 2 == 0 {
                p.limits.clone()
            } else {
                vec![
                    MuscleLimits {
                        a_max: 0.3 + 0.7 * rng.uniform(),
                        force_max_frac: 0.6,
                        lengthening_max_per_l_opt: 2.0,
                        ..MuscleLimits::default()
                    };
                    m
                ]
            };
            let base_w = DVec::from_fn(m, |_, _| 0.5 + rng.uniform());
            let base_c = DVec::from_fn(m, |_, _| if rng.uniform() < 0.3 { 0.01 * rng.uniform() } else { 0.0 });
            let bf2 = ev.b_s.iter().map(|x| x * x).sum::<f64>().max(1e-12);
            // A fixed elastic penalty, so that the infeasible case is one problem too.
            let settings = QpSettings {
                backend: QpBackend::ActiveSet,
                solver: SolverSettings { penalty: Some(1e6 * 20.0 / bf2), ..Default::default() },
            };
            let solve = |w: &DVec, c: &DVec| {
                let ip = inner(&p, &ev, w, c, &limits, 0.002);
                QpResolver::new(settings.clone()).resolve(&ip)
            };
            let i = trial % m;
            let comparable = |a: &ResolveStatus, b: &ResolveStatus| {
                a == b && matches!(a, ResolveStatus::Solved | ResolveStatus::Saturated)
            };
            let mut prev: Option<sinew::resolver::Resolution> = None;
            for &w in &weights {
                let mut wv = base_w.clone();
                wv[i] = w;
                let r = solve(&wv, &base_c);
                if let Some(q) = &prev {
                    if comparable(&q.status, &r.status) {
                        let slack = 1e-9 * q.u.amax().max(r.u.amax()).max(1e-12);
                        assert!(
                            r.u[i].abs() <= q.u[i].abs() + slack,
                            "{name} trial {trial}: weight of muscle {i} raised to {w}: |u| {} → {}",
                            q.u[i].abs(),
                            r.u[i].abs()
                        );
                        pairs += 1;
                        strict_w += (r.u[i].abs() < q.u[i].abs() - 1e3 * slack) as usize;
                        saturated += (r.status == ResolveStatus::Saturated) as usize;
                    }
                }
                prev = Some(r);
            }
            let mut prev: Option<sinew::resolver::Resolution> = None;
            for &c in &recruit {
                let mut cv = base_c.clone();
                cv[i] = c;
                let r = solve(&base_w, &cv);
                if let Some(q) = &prev {
                    if comparable(&q.status, &r.status) {
                        let slack = 1e-9 * q.u.amax().max(r.u.amax()).max(1e-12);
                        assert!(
                            r.u[i] >= q.u[i] - slack,
                            "{name} trial {trial}: recruitment of muscle {i} raised to {c}: u {} → {}",
                            q.u[i],
                            r.u[i]
                        );
                        pairs += 1;
                        strict_c += (r.u[i] > q.u[i] + 1e3 * slack) as usize;
                    }
                }
                prev = Some(r);
            }
        }
        // The property was exercised, with real changes, in both the feasible and the
        // infeasible (elastic) case.
        eprintln!(
            "{name}: {pairs} pairs, {strict_w} strict weight, {strict_c} strict recruitment, {saturated} saturated"
        );
        assert!(pairs > 1000, "{name}: only {pairs} comparable pairs");
        assert!(strict_w > 200 && strict_c > 200, "{name}: {strict_w} weight and {strict_c} recruitment changes");
        assert!(saturated > 20, "{name}: only {saturated} saturated pairs");
    }
}

#[test]
fn capacity_scaling_halves_the_force_limits_and_doubles_the_activation() {
    let root = tmp_dir("capacity");
    let path = write_study(
        &root,
        "cap",
        r#""variants": [
            {"name": "weak SUPSP", "capacity": {"SUPSP": 0.5}},
            {"name": "limited", "limits": {"SUPSP": {"a_max": 0.5, "force_max_frac": 0.4}}}
        ]"#,
    );
    let study = Study::from_file(&path).unwrap();
    // No variant is unmodified: an implicit baseline is added first.
    assert_eq!(study.variants[0].name, "baseline");
    assert!(study.variants[0].implicit && study.baseline == 0);
    let base = &study.base;
    let weak = &study.variant("weak SUPSP").unwrap().problem;
    let i = base.model.muscle_index("SUPSP").unwrap();
    let mut rng = SplitMix64::new(5);
    for (k, (b, w)) in base.model.muscles.iter().zip(&weak.model.muscles).enumerate() {
        let (hb, hw) = (&b.hill, &w.hill);
        let (lb, lw) = (&base.limits[k], &weak.limits[k]);
        let s = if k == i { 0.5 } else { 1.0 };
        assert_eq!(hw.f_max, s * hb.f_max);
        assert!((lw.force_max(hw) - s * lb.force_max(hb)).abs() <= 1e-12 * hb.f_max, "{}: force_max", b.name);
        assert!((lw.force_min(hw) - s * lb.force_min(hb)).abs() <= 1e-12 * hb.f_max, "{}: force_min", b.name);
        // The normalised tendon: stiffness scales with F_max.
        let k = |h: &sinew::model::HillMuscle| h.authors().unwrap().stiffness(h);
        assert!((k(hw) - s * k(hb)).abs() <= 1e-12 * k(hb));
        for _ in 0..50 {
            let phi = hb.f_max * (0.01 + 0.4 * rng.uniform());
            let l_ce = hb.l_opt * (0.7 + 0.6 * rng.uniform());
            let u = hb.v_max * (0.6 * rng.uniform() - 0.3);
            let (ab, aw) = (hb.activation(phi, l_ce, u), hw.activation(phi, l_ce, u));
            assert!((aw - ab / s).abs() <= 1e-12 * aw.abs(), "{}: activation {ab} → {aw}", b.name);
        }
    }
    assert_eq!(weak.weights, base.weights);
    // Per-muscle limits land in problem.limits for that muscle only.
    let lim = &study.variant("limited").unwrap().problem;
    for k in 0..base.model.n_muscles() {
        let (a_max, f_max) = if k == i { (0.5, 0.4) } else { (1.0, 1.0) };
        assert_eq!((lim.limits[k].a_max, lim.limits[k].force_max_frac), (a_max, f_max));
    }
    assert_eq!(study.variants[2].changes, vec!["SUPSP a_max 0.5", "SUPSP force_max_frac 0.4"]);
    assert_eq!(study.variants[1].modified_muscles, vec![i]);
    let _ = std::fs::remove_dir_all(&root);
}

fn invalid_field(r: sinew::Result<Study>) -> (String, String) {
    match r {
        Err(SinewError::Invalid { field, reason, .. }) | Err(SinewError::Parse { field, reason, .. }) => {
            (field, reason)
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("accepted"),
    }
}

#[test]
fn bad_study_files_are_rejected_naming_the_field() {
    let root = tmp_dir("errors");
    let cases: [(&str, &str, &str); 10] = [
        (r#"{"name": "a", "capacity": {"SUPSPX": 0.5}}"#, "variants[1].capacity.SUPSPX", "unknown muscle `SUPSPX`"),
        (r#"{"name": "a", "weights": {"DELT": 2}}"#, "variants[1].weights.DELT", "unknown muscle `DELT`"),
        (r#"{"name": "a", "recruitment": {"infsp": 0.1}}"#, "variants[1].recruitment.infsp", "unknown muscle"),
        (r#"{"name": "a", "limits": {"TMINOR": {"a_max": 0.5}}}"#, "variants[1].limits.TMINOR", "unknown muscle"),
        (
            r#"{"grid": {"muscle": "SUPS", "parameter": "weight", "values": [1, 2]}}"#,
            "variants[1].grid.muscle",
            "unknown muscle `SUPS`",
        ),
        (r#"{"name": "a", "capacity": {"SUPSP": 1.5}}"#, "variants[1].capacity.SUPSP", "(0, 1]"),
        (r#"{"name": "a", "weights": {"SUPSP": 0}}"#, "variants[1].weights.SUPSP", "positive"),
        (
            r#"{"grid": {"muscle": "SUPSP", "parameter": "capacity", "values": [0.5, 0]}}"#,
            "variants[1].grid.values[1]",
            "(0, 1]",
        ),
        (r#"{"name": "a", "limits": {"SUPSP": {"a_max": 0.0}}}"#, "variants[1].limits.SUPSP.a_max", "a_min < a_max"),
        (r#"{"name": "a", "capacty": {"SUPSP": 0.5}}"#, "variants[1]", "unknown field `capacty`"),
    ];
    for (k, (variant, field, reason)) in cases.iter().enumerate() {
        let body = format!(r#""variants": [{{"name": "baseline"}}, {variant}]"#);
        let path = write_study(&root, &format!("bad{k}"), &body);
        let err = Study::from_file(&path).unwrap_err();
        assert!(err.to_string().contains(path.to_str().unwrap()), "error does not name the file: {err}");
        let (f, r) = invalid_field(Err(err));
        assert!(f.starts_with(field), "case {k}: field `{f}`, expected `{field}`");
        assert!(r.contains(reason), "case {k}: reason `{r}` lacks `{reason}`");
    }
    let path = write_study(&root, "nobase", r#""baseline": "none", "variants": [{"name": "a"}]"#);
    assert_eq!(invalid_field(Study::from_file(&path)).0, "baseline");
    let path = root.join("nofile.json");
    std::fs::write(&path, r#"{"name": "x", "base": "missing.json", "variants": [{"name": "a"}]}"#).unwrap();
    let (f, r) = invalid_field(Study::from_file(&path));
    assert!(f == "base" && r.contains("missing.json"), "{f}: {r}");
    let path = write_study(&root, "dup", r#""variants": [{"name": "a"}, {"name": "a"}]"#);
    assert!(invalid_field(Study::from_file(&path)).1.contains("duplicate variant name"));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_failing_variant_is_reported_failed_while_the_others_complete() {
    let root = tmp_dir("failing");
    let path = write_study(
        &root,
        "failing",
        r#""seeds": [0], "t_end_s": 0.3,
        "variants": [
            {"name": "baseline"},
            {"name": "all at 5 %", "capacity": {"*": 0.05}},
            {"grid": {"muscle": "SUPSP", "parameter": "weight", "values": [5, 20]}}
        ]"#,
    );
    let study = Study::from_file(&path).unwrap();
    let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(names, ["baseline", "all at 5 %", "SUPSP weight=5", "SUPSP weight=20"]);
    let out = root.join("out");
    let report = run_and_write(&study, &cfg(Some(&out), None)).unwrap();
    let failed = report.run("all at 5 %", 0).unwrap();
    assert!(!failed.ok() && failed.results().is_none_or(|d| d.muscles.is_empty()));
    let reason = failed.reason().unwrap();
    assert!(reason.contains("cannot be held"), "{reason}");
    for v in ["baseline", "SUPSP weight=5", "SUPSP weight=20"] {
        let r = report.run(v, 0).unwrap();
        assert!(r.ok() && r.results().is_some_and(|d| d.muscles.len() == 8), "{v}");
        assert!(report.run_change(v, 0).is_some_and(|c| c.muscles.len() == 8));
    }
    assert_eq!(report.failed_runs(), 1);
    let agg = report.variant("all at 5 %").unwrap();
    assert_eq!((agg.ok, agg.failed), (0, 1));
    assert!(agg.failures[0].contains("cannot be held"));
    // Baseline deltas are zero; protecting SUPSP lowers its share.
    let b = report.variant("baseline").unwrap();
    assert!(b.muscles.iter().all(|m| m.delta.as_ref().unwrap().final_force_n == 0.0));
    // Everything was written, the failed job too.
    let runs: Vec<String> =
        std::fs::read_dir(out.join("runs")).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(runs.len(), 4);
    assert!(runs.contains(&"0001-all-at-5-seed-0.json".to_string()), "{runs:?}");
    for f in ["study.json", "study.csv", "study_shares.png", "study_sweep.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let text = table(&report);
    assert!(text.contains("FAILED") && text.contains("cannot be held"), "{text}");
    let csv_text = std::fs::read_to_string(out.join("study.csv")).unwrap();
    assert_eq!(csv_text.lines().count(), 1 + 4 * 8);
    assert_eq!(csv_text.lines().filter(|l| l.contains(",failed,")).count(), 8);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn resume_reuses_finished_jobs_of_the_same_study_only() {
    let root = tmp_dir("resume");
    let path = write_study(&root, "resume", SMALL);
    let study = Study::from_file(&path).unwrap();
    let out = root.join("out");
    let first = run_and_write(&study, &cfg(Some(&out), None)).unwrap();
    let runs = out.join("runs");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&runs).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    assert_eq!(files.len(), 6);
    // Lose one job; give another a foreign fingerprint.
    std::fs::remove_file(&files[1]).unwrap();
    let text = std::fs::read_to_string(&files[4]).unwrap().replace(&study.fingerprint, "0000000000000000");
    std::fs::write(&files[4], text).unwrap();
    let resumed = run_and_write(&study, &RunConfig { resume: true, ..cfg(Some(&out), None) }).unwrap();
    assert_eq!(resumed.without_wall_clock(), first.without_wall_clock());
    for (a, b) in first.runs.iter().zip(&resumed.runs) {
        let reused = a.wall_time_s == b.wall_time_s;
        assert_eq!(reused, a.index != 1 && a.index != 4, "job {}: reused = {reused}", a.index);
    }
    assert!(std::fs::read_to_string(&files[4]).unwrap().contains(&study.fingerprint));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn the_bundled_study_loads() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("problems/studies/rotator_cuff.json");
    let study = Study::from_file(&path).unwrap();
    let names: Vec<&str> = study.variants.iter().map(|v| v.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "SUPSP capacity=1",
            "SUPSP capacity=0.7",
            "SUPSP capacity=0.4",
            "SUPSP capacity=0.1",
            "protect SUPSP",
            "target INFSP"
        ]
    );
    assert_eq!(study.baseline, 0);
    assert_eq!(study.jobs().len(), 18);
    assert_eq!(study.base.resolver.qp.backend, QpBackend::ActiveSet);
    assert_eq!(study.options.t_end_s, 5.0);
}

#[test]
fn a_study_with_reserves_reports_the_actuators_shares_beside_the_muscles_and_shards_agree() {
    // Issue 32 item 4: `--reserves` (any `--actuators` file) on a study; the report's actuator
    // table: the muscles' share of the generalized forces and each reserve's share and peak.
    let root = tmp_dir("actuators");
    let path = write_study(&root, "reserves", SMALL);
    let sinew = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().unwrap();
    let p = path.to_str().unwrap();
    let (full, res, merged) = (root.join("full"), root.join("results"), root.join("merged"));
    let out = sinew(&["study", p, "--reserves", "2", "--out", full.to_str().unwrap(), "--jobs", "2", "--no-plots"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let full_stdout = String::from_utf8(out.stdout).unwrap();
    let block =
        |s: &str| s.split("\nactuators:").nth(1).map(|b| b.split("\n\n").take(2).collect::<Vec<_>>().join("\n\n"));
    let table = block(&full_stdout).unwrap_or_else(|| panic!("no actuator table: {full_stdout}"));
    for name in ["muscles", "flexion_reserve", "internal_rotation_reserve", "adduction_reserve", "weak SUPSP"] {
        assert!(table.contains(name), "{name} missing: {table}");
    }
    for k in 0..2 {
        let shard = format!("{k}/2");
        let out = sinew(&["study", p, "--reserves", "2", "--shard", &shard, "--out", res.to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    }
    let out = sinew(&["study-merge", res.to_str().unwrap(), "--out", merged.to_str().unwrap(), "--no-plots"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(Some(table), block(&String::from_utf8(out.stdout).unwrap()));
    // A study without actuators has no such table.
    let plain = sinew(&["study", p, "--out", root.join("plain").to_str().unwrap(), "--no-plots"]);
    assert!(!String::from_utf8(plain.stdout).unwrap().contains("\nactuators:"));
    let _ = std::fs::remove_dir_all(&root);
}
