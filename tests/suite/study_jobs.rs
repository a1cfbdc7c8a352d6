//! Studies beyond one process, without a cluster: a job as data runs on a "worker" (no
//! `Study`) to the record the study's own run gives, byte for byte but the wall clock; a
//! worker whose files differ says so in a failed record; gathered records merge with the
//! checks of `study-merge` (missing, duplicated, foreign records named); reports read from
//! `runs/` one record at a time equal the in-memory ones byte for byte; seeds by count;
//! `--resume --retry-failed`; a cancelled study writes nothing half-done; a variant with two
//! loads of one name is refused.

use crate::common::*;
use sinew::io::study::{JobFile, Seeds};
use sinew::run::study::{
    canonical_record, failed_record, merge_records, run_job, run_study, run_study_job, run_study_stored, RunConfig,
    RunRecord, Study, StudyJob, StudyObserver,
};
use sinew::SinewError;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-jobs-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn write_study_on(dir: &Path, name: &str, base: &Path, body: &str) -> PathBuf {
    let text = format!(r#"{{"name": "{name}", "base": {:?}, {body}}}"#, base.to_str().unwrap());
    let p = dir.join(format!("{name}.json"));
    std::fs::write(&p, text).unwrap();
    p
}

const QUICK: &str = r#""seeds": [0, 1], "t_end_s": 0.05,
    "variants": [{"name": "baseline"}, {"name": "weak SUPSP", "capacity": {"SUPSP": 0.5}},
                 {"grid": {"muscle": "*", "parameter": "a_max", "values": [0.9]}},
                 {"name": "all at 5 %", "capacity": {"*": 0.05}}]"#;

/// A record's text without its `wall_time_s` line.
fn without_wall(text: &str) -> String {
    text.lines().filter(|l| !l.trim_start().starts_with("\"wall_time_s\"")).collect::<Vec<_>>().join("\n")
}

fn cfg(out: Option<&Path>) -> RunConfig {
    RunConfig { jobs: 2, out_dir: out.map(Path::to_path_buf), ..RunConfig::default() }
}

#[test]
fn a_job_as_data_runs_on_a_worker_to_the_studys_record_byte_for_byte() {
    let root = tmp_dir("worker");
    let study = Study::from_file(write_study_on(&root, "w", &problem_path("shoulder.json"), QUICK)).unwrap();
    let out = root.join("out");
    run_study(&study, &cfg(Some(&out))).unwrap();
    let mut failed = 0;
    for job in study.jobs() {
        // Through the file form and back, as a worker elsewhere gets it.
        let text = serde_json::to_string(&JobFile::from(study.study_job(&job).unwrap())).unwrap();
        let file: JobFile = serde_json::from_str(&text).unwrap();
        let data = StudyJob::try_from(file).unwrap();
        assert_eq!(
            (data.index, data.seed, data.variant.as_str()),
            (job.index, job.seed, study.variants[job.variant].name.as_str())
        );
        let (worker_text, worker) = canonical_record(run_study_job(&data));
        let (own_text, own) = canonical_record(run_job(&study, &job));
        assert_eq!(without_wall(&worker_text), without_wall(&own_text), "job {}", job.index);
        // And as the CLI's runs/ file holds it.
        let runs = out.join("runs").join(sinew::run::study::run_file_name(&job, &own.variant));
        assert_eq!(without_wall(&std::fs::read_to_string(runs).unwrap()), without_wall(&worker_text));
        failed += usize::from(!worker.ok());
    }
    // The 5 % variant cannot hold the posture: a failed record, from the worker as from the study.
    assert_eq!(failed, 2);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_worker_with_other_files_gives_a_failed_record_saying_so() {
    let root = tmp_dir("other-files");
    let base = root.join("shoulder.json");
    std::fs::copy(problem_path("shoulder.json"), &base).unwrap();
    let study = Study::from_file(write_study_on(&root, "o", &base, QUICK)).unwrap();
    let job = study.study_job(&study.job(1)).unwrap();
    assert!(run_study_job(&job).ok());
    // The base problem changes after the jobs were made (another machine's copy).
    let text = std::fs::read_to_string(&base).unwrap();
    std::fs::write(&base, text + "\n").unwrap();
    let r = run_study_job(&job);
    let why = r.reason().expect("a failed record");
    assert!(why.contains("is not the study's") && why.contains(&job.base_fingerprint), "{why}");
    assert_eq!((r.index, r.fingerprint.as_str()), (1, study.fingerprint.as_str()));
    // A missing base problem, too.
    std::fs::remove_file(&base).unwrap();
    assert!(run_study_job(&job).reason().unwrap().contains("cannot read the base problem"));
    // A damaged job file is refused naming the field.
    let mut f = JobFile::from(job.clone());
    f.base_fingerprint = "xyz".into();
    assert_eq!(StudyJob::try_from(f).unwrap_err().field, "base_fingerprint");
    let mut f = JobFile::from(job);
    f.base = PathBuf::from("relative/shoulder.json");
    assert_eq!(StudyJob::try_from(f).unwrap_err().field, "base");
    let _ = std::fs::remove_dir_all(&root);
}

/// (field, reason) of an `Invalid` error.
fn field_reason(e: SinewError) -> (String, String) {
    match e {
        SinewError::Invalid { field, reason, .. } => (field, reason),
        other => panic!("unexpected error {other}"),
    }
}

#[test]
fn gathered_records_merge_into_the_studys_report_and_bad_ones_are_named() {
    let root = tmp_dir("merge-records");
    let study = Study::from_file(write_study_on(&root, "m", &problem_path("shoulder.json"), QUICK)).unwrap();
    let full = run_study(&study, &cfg(None)).unwrap();
    let records: Vec<RunRecord> =
        study.jobs().iter().rev().map(|j| run_study_job(&study.study_job(j).unwrap())).collect();
    let src = Path::new("<records>");
    let merged = merge_records(study.header(), records.clone(), src, 0.0).unwrap().into_report().unwrap();
    assert_eq!(merged.without_wall_clock(), full.without_wall_clock());
    // Missing: named with variant and seed.
    let (f, why) = field_reason(merge_records(study.header(), records[1..].to_vec(), src, 0.0).err().unwrap());
    assert_eq!(f, "records");
    assert!(why.contains("1 of 8 jobs are missing") && why.contains("7 (`all at 5 %` seed 1)"), "{why}");
    // Duplicated.
    let mut twice = records.clone();
    twice.push(records[2].clone());
    let (f, why) = field_reason(merge_records(study.header(), twice, src, 0.0).err().unwrap());
    assert_eq!(f, "records[8]");
    assert!(why.contains("duplicated: also records[2]"), "{why}");
    // Foreign: another study's record.
    let mut foreign = records.clone();
    foreign[3].fingerprint = "0123456789abcdef".into();
    let (f, why) = field_reason(merge_records(study.header(), foreign, src, 0.0).err().unwrap());
    assert_eq!(f, "records[3].fingerprint");
    assert!(why.contains("different study"), "{why}");
    // Damaged: a record whose muscles are not the study's.
    let mut damaged = records.clone();
    assert!(!damaged[0].ok() && damaged[2].ok());
    if let sinew::run::study::RunOutcome::Done(d) = &mut damaged[2].outcome {
        d.muscles.pop();
    }
    let (f, _) = field_reason(merge_records(study.header(), damaged, src, 0.0).err().unwrap());
    assert_eq!(f, "records[2].muscles");
    // A failed record from a lost worker merges as a failed run.
    let mut lost = records.clone();
    lost[0] = failed_record(&study.study_job(&study.job(7)).unwrap(), "KilledWorker: the worker died");
    let r = merge_records(study.header(), lost, src, 0.0).unwrap().into_report().unwrap();
    let names: Vec<&str> = r.variants.iter().map(|v| v.name.as_str()).collect();
    let lost = r.variant("all at 5 %").unwrap_or_else(|| panic!("{names:?}"));
    assert!(r.run("baseline", 0).unwrap().ok() && lost.failures[1].contains("KilledWorker"), "{:?}", lost.failures);
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_report_read_from_runs_equals_the_report_in_memory_byte_for_byte() {
    let root = tmp_dir("stored");
    let study = Study::from_file(write_study_on(&root, "s", &problem_path("shoulder.json"), QUICK)).unwrap();
    let out = root.join("out");
    run_study_stored(&study, &cfg(Some(&out)), &()).unwrap();
    let (a, b) = (root.join("a"), root.join("b"));
    let stored = run_study_stored(&study, &RunConfig { resume: true, ..cfg(Some(&out)) }, &()).unwrap();
    assert_eq!(stored.summary.execution.reused, 8);
    sinew::output::study::write_report(&a, &stored, false).unwrap();
    let memory = stored.into_report().unwrap();
    sinew::output::study::write_report(&b, &memory, false).unwrap();
    for f in ["study.json", "study.csv"] {
        assert!(std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(), "{f} differs");
    }
    // study.json is the report's serde form.
    let text = std::fs::read_to_string(a.join("study.json")).unwrap();
    assert_eq!(text, serde_json::to_string_pretty(&memory).unwrap() + "\n");
    // Aggregated one record at a time, the means are exactly those of summing over the seeds.
    for v in memory.variants.iter().filter(|v| v.ok > 0) {
        let runs: Vec<&RunRecord> = memory.runs.iter().filter(|r| r.variant == v.name && r.ok()).collect();
        for (i, m) in v.muscles.iter().enumerate() {
            let of = |f: fn(&sinew::run::study::MuscleValues) -> f64| {
                runs.iter().map(|r| f(&r.results().unwrap().muscles[i])).sum::<f64>() / runs.len() as f64
            };
            assert_eq!(m.final_force_n.to_bits(), of(|x| x.final_force_n).to_bits(), "{} {}", v.name, m.name);
            assert_eq!(m.effort_share.to_bits(), of(|x| x.effort_share).to_bits());
            assert_eq!(m.share.mean.to_bits(), of(|x| x.final_activation_share).to_bits());
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn seeds_by_count_expand_in_order_and_bad_counts_name_the_field() {
    let root = tmp_dir("seeds");
    let base = problem_path("shoulder.json");
    let body = r#""seeds": {"count": 3, "first": 5}, "t_end_s": 0.05, "variants": [{"name": "baseline"}]"#;
    let study = Study::from_file(write_study_on(&root, "c", &base, body)).unwrap();
    assert_eq!(study.seeds, vec![5, 6, 7]);
    assert_eq!(study.header().seeds, vec![5, 6, 7]);
    assert_eq!(study.jobs().len(), 3);
    // A list stays a list in the definition (and so in the fingerprint).
    assert_eq!(serde_json::to_string(&Seeds::List(vec![0, 1])).unwrap(), "[0,1]");
    for (body, field) in [
        (r#""seeds": {"count": 0}"#, "seeds.count"),
        (r#""seeds": {"count": 2, "first": 18446744073709551615}"#, "seeds.first"),
        (r#""seeds": {"count": 20000000}"#, "seeds.count"),
        (r#""seeds": {"count": 2, "from": 1}"#, "seeds"),
        (r#""seeds": []"#, "seeds"),
    ] {
        let path = write_study_on(&root, "bad", &base, &format!(r#"{body}, "variants": [{{"name": "b"}}]"#));
        let err = Study::from_file(&path).unwrap_err();
        let msg = err.to_string();
        match err {
            SinewError::Invalid { field: f, .. } | SinewError::Parse { field: f, .. } => {
                assert!(f.starts_with(field), "{body}: field `{f}`: {msg}")
            }
            other => panic!("{other}"),
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn resume_with_retry_failed_runs_the_failed_jobs_again() {
    let root = tmp_dir("retry");
    let study = Study::from_file(write_study_on(&root, "r", &problem_path("shoulder.json"), QUICK)).unwrap();
    let out = root.join("out");
    let first = run_study(&study, &cfg(Some(&out))).unwrap();
    assert_eq!(first.failed_runs(), 2);
    let resume = RunConfig { resume: true, ..cfg(Some(&out)) };
    let again = run_study(&study, &resume).unwrap();
    assert_eq!((again.execution.reused, again.execution.simulated), (8, 0));
    let retry = run_study(&study, &RunConfig { retry_failed: true, ..resume }).unwrap();
    assert_eq!((retry.execution.reused, retry.execution.simulated), (6, 2));
    assert_eq!(retry.without_wall_clock(), first.without_wall_clock());
    let _ = std::fs::remove_dir_all(&root);
}

/// Cancels the study after `after` jobs finished.
struct CancelAfter(usize, AtomicUsize);

impl StudyObserver for CancelAfter {
    fn job_finished(&self, _: usize, _: usize, _: &RunRecord) {
        self.1.fetch_add(1, Ordering::SeqCst);
    }
    fn cancelled(&self) -> bool {
        self.1.load(Ordering::SeqCst) >= self.0
    }
}

#[test]
fn a_cancelled_study_keeps_its_finished_records_and_resume_completes_it() {
    let root = tmp_dir("cancel");
    let body = QUICK.replace("0.05", "0.3");
    let study = Study::from_file(write_study_on(&root, "x", &problem_path("shoulder.json"), &body)).unwrap();
    let out = root.join("out");
    let cancel = CancelAfter(3, AtomicUsize::new(0));
    let err = run_study_stored(&study, &RunConfig { jobs: 1, ..cfg(Some(&out)) }, &cancel).err().unwrap();
    assert!(err.to_string().contains("interrupted after 3 of 8 jobs"), "{err}");
    let kept = std::fs::read_dir(out.join("runs")).unwrap().count();
    assert_eq!(kept, 3, "only finished jobs are written");
    let resumed = run_study(&study, &RunConfig { resume: true, ..cfg(Some(&out)) }).unwrap();
    assert_eq!((resumed.execution.reused, resumed.execution.simulated), (3, 5));
    let full = run_study(&study, &cfg(None)).unwrap();
    assert_eq!(resumed.without_wall_clock(), full.without_wall_clock());
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_variant_with_two_loads_of_one_name_is_refused() {
    // Regression (issue 30, item 9): the last load silently won.
    let root = tmp_dir("loads");
    let body = r#""seeds": [0], "t_end_s": 0.05, "variants": [{"name": "baseline"},
        {"name": "twice", "loads": [{"kind": "gravity_assist", "name": "robot", "fraction": 0.2},
                                    {"kind": "gravity_assist", "name": "robot", "fraction": 0.5}]}]"#;
    let err = Study::from_file(write_study_on(&root, "l", &problem_path("shoulder.json"), body)).unwrap_err();
    let (f, why) = field_reason(err);
    assert_eq!(f, "variants[1].loads[1].name");
    assert!(why.contains("also the name of loads[0]"), "{why}");
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn along_a_motion_studies_report_the_mean_and_peak_shares_over_the_motion() {
    // Regression (issue 29, item 10): only the final frame's shares were reported.
    let root = tmp_dir("motion");
    let body = r#""seeds": [0, 1], "t_end_s": 0.3,
        "variants": [{"name": "baseline"}, {"name": "weak TRIlong", "capacity": {"TRIlong": 0.5}}]"#;
    let path = write_study_on(&root, "m", &problem_path("arm26.json"), body);
    let motion = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim/arm26_InverseKinematics.mot");
    let study = Study::from_file_with(&path, |b| sinew::io::problem::with_motion(&b, &motion, Some(6.0))).unwrap();
    let report = run_study(&study, &cfg(None)).unwrap();
    for run in &report.runs {
        let d = run.results().expect("the runs complete");
        let mut sum = 0.0;
        for m in &d.muscles {
            let (mean, peak) = (m.mean_activation_share.unwrap(), m.peak_activation_share.unwrap());
            assert!((0.0..=1.0).contains(&mean) && mean <= peak && peak <= 1.0, "{}: {mean} {peak}", m.name);
            assert!(peak >= m.final_activation_share - 1e-12, "{}: the final frame is one of the records", m.name);
            sum += mean;
        }
        assert!((sum - 1.0).abs() < 1e-9, "the mean shares of a run sum to 1: {sum}");
    }
    let v = report.variant("weak TRIlong").unwrap();
    let runs: Vec<&RunRecord> = report.runs.iter().filter(|r| r.variant == v.name).collect();
    for (i, m) in v.muscles.iter().enumerate() {
        let ms = m.motion_share.expect("per variant too");
        let means: Vec<f64> =
            runs.iter().map(|r| r.results().unwrap().muscles[i].mean_activation_share.unwrap()).collect();
        assert_eq!(ms.mean.n, 2);
        assert!((ms.mean.mean - (means[0] + means[1]) / 2.0).abs() < 1e-15);
        assert!(ms.peak.mean >= ms.mean.mean);
    }
    let text = sinew::output::study::table(&report);
    assert!(text.contains("along the motion: activation share"), "{text}");
    // A job of this study carries the motion, and a worker gives the same record.
    let job = study.study_job(&study.job(3)).unwrap();
    assert!(job.reference.is_some());
    let (a, _) = canonical_record(run_study_job(&job));
    let (b, _) = canonical_record(run_job(&study, &study.job(3)));
    assert_eq!(without_wall(&a), without_wall(&b));
    // A posture study has none of these.
    let posture = Study::from_file(write_study_on(&root, "p", &problem_path("arm26.json"), body)).unwrap();
    let report = run_study(&posture, &cfg(None)).unwrap();
    assert!(report.runs.iter().all(|r| r.results().unwrap().muscles.iter().all(|m| m.mean_activation_share.is_none())));
    assert!(!serde_json::to_string(&report).unwrap().contains("motion_share"));
    assert!(!sinew::output::study::table(&report).contains("along the motion"));
    let _ = std::fs::remove_dir_all(&root);
}

#[test]
fn a_study_of_more_than_1000_jobs_reports_per_variant_and_its_shards_merge_to_it() {
    let root = tmp_dir("large");
    let body = r#""seeds": {"count": 501, "first": 7}, "t_end_s": 0.002, "qp_backend": "active_set",
        "variants": [{"name": "baseline"}, {"name": "protect SUPSP", "weights": {"SUPSP": 10}}]"#;
    let study = Study::from_file(write_study_on(&root, "big", &problem_path("shoulder.json"), body)).unwrap();
    assert_eq!(study.total_jobs(), 1002);
    let full = root.join("full");
    let report = run_study_stored(&study, &cfg(Some(&full)), &()).unwrap();
    assert!(report.summary.complete && report.summary.variants.iter().all(|v| v.runs == 501));
    sinew::output::study::write_report(&full, &report, false).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(full.join("study.json")).unwrap()).unwrap();
    assert_eq!(json["runs_listed"], serde_json::Value::Bool(false));
    assert!(json.get("runs").is_none() && json.get("run_changes").is_none());
    assert_eq!(json["variants"][1]["compared_seeds"].as_array().unwrap().len(), 501);
    // Every run is in study.csv, one row per muscle.
    let csv = std::fs::read_to_string(full.join("study.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 1002 * 8);
    // Three shards into one folder, merged: the same files but the wall clock.
    let parts = root.join("parts");
    for k in 0..3 {
        run_study_stored(&study, &RunConfig { shard: Some((k, 3)), ..cfg(Some(&parts)) }, &()).unwrap();
    }
    let merged = sinew::run::study::merge_parts_stored(std::slice::from_ref(&parts)).unwrap();
    let out = root.join("merged");
    sinew::output::study::write_report(&out, &merged, false).unwrap();
    let strip = |p: &Path| without_wall(&std::fs::read_to_string(p).unwrap());
    assert!(strip(&out.join("study.json")) == strip(&full.join("study.json")), "study.json differs");
    assert!(std::fs::read(out.join("study.csv")).unwrap() == csv.as_bytes(), "study.csv differs");
    let _ = std::fs::remove_dir_all(&root);
}
