//! The aggregation of run records into a study report, with hand-built records (no
//! simulation): comparisons over the seeds where both the variant and the baseline completed,
//! seed spreads, muscles matched by name, header and record checks, the record's JSON form and
//! study.csv.

use sinew::output::study::csv;
use sinew::output::study::table;
use sinew::output::study::CSV_COLUMNS;
use sinew::qp::QpBackend;
use sinew::report::{Distribution, Tracking};
use sinew::resolver::ResolverKind;
use sinew::run::study::{
    aggregate, check_header, check_record, MuscleValues, RunOutcome, RunRecord, RunResults, StudyHeader, VariantInfo,
};

const FP: &str = "00000000000000ff";

fn header() -> StudyHeader {
    let variant = |name: &str| VariantInfo {
        name: name.into(),
        changes: vec![],
        modified_muscles: vec![],
        implicit: false,
        grid: None,
    };
    StudyHeader {
        study: "hand".into(),
        description: String::new(),
        fingerprint: FP.into(),
        problem: "p".into(),
        base: "p.json".into(),
        resolver: ResolverKind::Qp,
        qp_backend: QpBackend::ActiveSet,
        t_end_s: 1.0,
        dt_s: 0.001,
        seeds: vec![0, 1, 2],
        muscles: vec!["A".into(), "B".into()],
        baseline: "base".into(),
        variants: vec![variant("base"), variant("weak A")],
        total_jobs: 6,
    }
}

fn values(name: &str, share: f64, force: f64) -> MuscleValues {
    MuscleValues {
        name: name.into(),
        final_activation: share,
        final_force_n: force,
        final_force_frac: force / 100.0,
        peak_activation: share,
        effort_share: share,
        final_activation_share: share,
        mean_activation_share: None,
        peak_activation_share: None,
        mean_activation: None,
    }
}

/// A completed run with shares (A, 1 − A) and forces 100·share.
fn done(h: &StudyHeader, index: usize, share_a: f64) -> RunRecord {
    let ns = h.seeds.len();
    RunRecord {
        fingerprint: FP.into(),
        index,
        variant: h.variants[index / ns].name.clone(),
        seed: h.seeds[index % ns],
        outcome: RunOutcome::Done(RunResults {
            tracking_ok: true,
            tracking: Tracking {
                rms_error_deg: 1.0,
                final_error_deg: 0.1,
                settling_time_s: Some(0.5),
                final_error_per_joint_deg: vec![0.1],
                max_error_deg: 2.0,
                rms_error_m: None,
                final_error_m: None,
                max_error_m: None,
                rms_error_per_coordinate: Vec::new(),
                max_error_per_coordinate: Vec::new(),
                coordinates: Vec::new(),
            },
            distribution: Distribution {
                activation_share_entropy: 0.9,
                activation_share_gini: 0.1,
                effort_share_entropy: 0.9,
                force_distance_from_static_opt: None,
            },
            saturated_evaluations: 0,
            failed_evaluations: 0,
            muscles: vec![values("A", share_a, 100.0 * share_a), values("B", 1.0 - share_a, 100.0 * (1.0 - share_a))],
            loads: vec![],
            actuators: None,
            metabolics: None,
        }),
        wall_time_s: 0.25,
    }
}

fn failed(h: &StudyHeader, index: usize) -> RunRecord {
    RunRecord { outcome: RunOutcome::Failed { reason: "cannot be held".into() }, ..done(h, index, 0.5) }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-12
}

#[test]
fn a_variant_is_compared_with_the_baseline_over_the_seeds_both_completed() {
    let h = header();
    // Baseline: A share 0.2, 0.3, 0.4 on seeds 0, 1, 2. Variant: seed 0 fails, 0.5 and 0.8.
    let records =
        vec![done(&h, 0, 0.2), done(&h, 1, 0.3), done(&h, 2, 0.4), failed(&h, 3), done(&h, 4, 0.5), done(&h, 5, 0.8)];
    let r = aggregate(h.clone(), records, 1.0);
    assert!(r.complete && r.missing_jobs.is_empty());
    let base = r.variant("base").unwrap();
    assert_eq!(base.compared_seeds, vec![0, 1, 2]);
    let a = &base.muscles[0];
    assert!(close(a.share.mean, 0.3) && close(a.share.min, 0.2) && close(a.share.max, 0.4) && a.share.n == 3);
    assert!(close(a.delta.as_ref().unwrap().final_activation_share, 0.0));
    let weak = r.variant("weak A").unwrap();
    assert_eq!((weak.ok, weak.failed, weak.runs), (2, 1, 3));
    assert_eq!(weak.compared_seeds, vec![1, 2]);
    let a = &weak.muscles[0];
    // Means over the completed seeds (1, 2) ...
    assert!(close(a.final_activation_share, 0.65) && close(a.share.min, 0.5) && close(a.share.max, 0.8));
    // ... and the change over the seeds both completed: (0.5 − 0.3 + 0.8 − 0.4)/2 = 0.3, not 0.65 − 0.3.
    let d = a.delta.as_ref().unwrap();
    assert!(close(d.final_activation_share, 0.3), "{}", d.final_activation_share);
    assert!(close(d.final_force_n, 30.0));
    let c = a.compared_share.unwrap();
    assert!(close(c.mean, 0.65) && c.n == 2);
    assert_eq!(weak.takes_over.len(), 1);
    assert_eq!(weak.takes_over[0].muscle, "A");
    // Per-run changes exist for the completed pairs only.
    assert!(r.run_change("weak A", 0).is_none());
    assert!(close(r.run_change("weak A", 2).unwrap().muscles[0].final_activation_share, 0.4));
    assert!(close(r.run_change("base", 1).unwrap().muscles[1].final_force_n, 0.0));

    // When the baseline fails a seed, the variant is compared over the others, and the table
    // says so.
    let records =
        vec![done(&h, 0, 0.2), failed(&h, 1), done(&h, 2, 0.4), done(&h, 3, 0.3), done(&h, 4, 0.5), done(&h, 5, 0.8)];
    let r = aggregate(h.clone(), records, 1.0);
    let weak = r.variant("weak A").unwrap();
    assert_eq!(weak.compared_seeds, vec![0, 2]);
    let a = &weak.muscles[0];
    assert!(close(a.final_activation_share, (0.3 + 0.5 + 0.8) / 3.0));
    let c = a.compared_share.unwrap();
    assert!(close(c.mean, 0.55) && close(c.min, 0.3) && close(c.max, 0.8));
    assert!(close(a.delta.as_ref().unwrap().final_activation_share, 0.25));
    let t = table(&r);
    assert!(t.contains("55.0 [30.0–80.0] (+25.0)"), "{t}");
    assert!(t.contains("30.0 [20.0–40.0]"), "baseline over its two completed seeds: {t}");
    assert!(
        t.contains("compared over fewer seeds")
            && t.contains("weak A: seeds 0, 2 (the baseline over these seeds: A 30.0, B 70.0)"),
        "{t}"
    );
    assert!(t.contains("base seed 1: cannot be held"), "{t}");
}

#[test]
fn muscles_are_matched_by_name_not_position() {
    let h = header();
    let plain: Vec<RunRecord> = (0..6).map(|i| done(&h, i, 0.1 * (i + 1) as f64)).collect();
    let mut edited = plain.clone();
    if let RunOutcome::Done(d) = &mut edited[4].outcome {
        d.muscles.reverse();
    }
    assert_ne!(edited[4], plain[4]);
    // check_record puts them in the study's order ...
    let fixed = check_record(&h, edited[4].clone()).unwrap();
    assert_eq!(fixed, plain[4]);
    // ... and the aggregation looks muscles up by name anyway.
    let (a, b) = (aggregate(h.clone(), edited, 0.0), aggregate(h.clone(), plain, 0.0));
    assert!(a.variants == b.variants && a.run_changes == b.run_changes, "the order of muscles changed the results");
    assert!(a.variant("weak A").unwrap().muscles[0].name == "A");
}

#[test]
fn records_and_headers_that_do_not_fit_the_study_are_rejected_naming_the_field() {
    let h = header();
    assert!(check_header(&h).is_ok());
    let field = |e: Result<(), sinew::error::FieldError>| e.unwrap_err().field;
    assert_eq!(field(check_header(&StudyHeader { seeds: vec![], ..h.clone() })), "seeds");
    assert_eq!(field(check_header(&StudyHeader { muscles: vec![], ..h.clone() })), "muscles");
    assert_eq!(field(check_header(&StudyHeader { baseline: "none".into(), ..h.clone() })), "baseline");
    let mut cut = h.clone();
    cut.variants.truncate(1);
    assert_eq!(field(check_header(&cut)), "total_jobs");

    let rec_field = |r: RunRecord| check_record(&h, r).unwrap_err().field;
    let mut fewer = done(&h, 1, 0.3);
    if let RunOutcome::Done(d) = &mut fewer.outcome {
        d.muscles.pop();
    }
    assert_eq!(rec_field(fewer), "muscles");
    let mut extra = done(&h, 1, 0.3);
    if let RunOutcome::Done(d) = &mut extra.outcome {
        d.muscles.push(values("C", 0.0, 0.0));
    }
    assert_eq!(rec_field(extra), "muscles");
    assert_eq!(rec_field(RunRecord { index: 6, ..done(&h, 1, 0.3) }), "index");
    assert_eq!(rec_field(RunRecord { seed: 7, ..done(&h, 1, 0.3) }), "variant");
    assert_eq!(rec_field(RunRecord { fingerprint: "x".into(), ..done(&h, 1, 0.3) }), "fingerprint");
    // Even unchecked input does not make the aggregation panic.
    let r = aggregate(
        StudyHeader { seeds: vec![], baseline: "none".into(), ..h.clone() },
        vec![RunRecord { index: 9, ..done(&h, 1, 0.1) }],
        0.0,
    );
    assert!(r.runs.is_empty());
}

#[test]
fn a_record_reads_back_as_written_and_its_json_form_is_checked() {
    let h = header();
    for r in [done(&h, 2, 0.123_456_789_012_345_67), failed(&h, 3)] {
        let text = serde_json::to_string_pretty(&r).unwrap();
        let back: RunRecord = serde_json::from_str(&text).unwrap();
        assert_eq!(back, r);
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(v["ok"], serde_json::Value::Bool(r.ok()));
    }
    let text = serde_json::to_string(&done(&h, 2, 0.5)).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v.as_object_mut().unwrap().remove("tracking");
    let err = serde_json::from_value::<RunRecord>(v).unwrap_err().to_string();
    assert!(err.contains("`tracking` is missing"), "{err}");
    let mut v: serde_json::Value = serde_json::from_str(&serde_json::to_string(&failed(&h, 3)).unwrap()).unwrap();
    v["reason"] = serde_json::Value::Null;
    assert!(serde_json::from_value::<RunRecord>(v).is_err());
}

#[test]
fn study_csv_has_one_row_per_run_and_muscle_with_changes_in_the_same_units() {
    let h = header();
    let records =
        vec![done(&h, 0, 0.2), done(&h, 1, 0.3), done(&h, 2, 0.4), failed(&h, 3), done(&h, 4, 0.5), done(&h, 5, 0.8)];
    let text = csv(&aggregate(h, records, 1.0));
    let mut rd = csv::Reader::from_reader(text.as_bytes());
    let head: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    assert_eq!(head, CSV_COLUMNS);
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 6 * 2);
    let col = |name: &str| CSV_COLUMNS.iter().position(|c| *c == name).unwrap();
    let failed_rows: Vec<&csv::StringRecord> = rows.iter().filter(|r| &r[col("status")] == "failed").collect();
    assert_eq!(failed_rows.len(), 2);
    assert!(failed_rows.iter().all(|r| r[col("final_force_n")].is_empty() && &r[col("reason")] == "cannot be held"));
    // Seed 2 of the variant, muscle A: share 0.8, change +0.4 = 80 % and +40 points.
    let r = rows.iter().find(|r| &r[col("index")] == "5" && &r[col("muscle")] == "A").unwrap();
    let num = |c: &str| r[col(c)].parse::<f64>().unwrap();
    assert!(close(num("final_activation_share"), 0.8) && close(num("final_activation_share_pct"), 80.0));
    assert!(close(num("delta_final_activation_share"), 0.4) && close(num("delta_final_activation_share_pp"), 40.0));
}
