//! Aggregation: run records → the [`StudyReport`] (pure; no simulation, no files).
//!
//! Per variant and muscle the report gives the means over the seeds that completed, with
//! their spread (min–max), and the comparison with the baseline **over the seeds where both
//! the variant and the baseline completed** (`compared_seeds`): the variant's mean and spread
//! over those seeds, and `delta`, the mean of the per-seed changes. Muscles are matched by
//! name, never by position.

use super::types::{
    Execution, MuscleValues, RunChange, RunRecord, Spread, StudyHeader, StudyReport, TakeOver, VariantMuscle,
    VariantReport, TAKE_OVER_MAX, TAKE_OVER_MIN_FRAC,
};
use crate::error::FieldError;
/// Check a header read from a file: a reason naming the field when it cannot describe a study.
pub fn check_header(h: &StudyHeader) -> std::result::Result<(), FieldError> {
    let bad = |f: &str, r: String| Err(FieldError::new(f, r));
    if h.seeds.is_empty() {
        return bad("seeds", "is empty".into());
    }
    if let Some(k) = (0..h.seeds.len()).find(|&k| h.seeds[..k].contains(&h.seeds[k])) {
        return bad(&format!("seeds[{k}]"), format!("duplicate seed {}", h.seeds[k]));
    }
    if h.muscles.is_empty() {
        return bad("muscles", "is empty".into());
    }
    if let Some(k) = (0..h.muscles.len()).find(|&k| h.muscles[..k].contains(&h.muscles[k])) {
        return bad(&format!("muscles[{k}]"), format!("duplicate muscle `{}`", h.muscles[k]));
    }
    if h.variants.is_empty() {
        return bad("variants", "is empty".into());
    }
    if let Some(k) = (0..h.variants.len()).find(|&k| h.variants[..k].iter().any(|v| v.name == h.variants[k].name)) {
        return bad(&format!("variants[{k}].name"), format!("duplicate variant `{}`", h.variants[k].name));
    }
    for (k, v) in h.variants.iter().enumerate() {
        if let Some(m) = v.modified_muscles.iter().find(|m| !h.muscles.contains(m)) {
            return bad(&format!("variants[{k}].modified_muscles"), format!("`{m}` is not one of `muscles`"));
        }
    }
    if h.total_jobs != h.variants.len() * h.seeds.len() {
        return bad(
            "total_jobs",
            format!(
                "is {}, but {} variants × {} seeds = {}",
                h.total_jobs,
                h.variants.len(),
                h.seeds.len(),
                h.variants.len() * h.seeds.len()
            ),
        );
    }
    if !h.variants.iter().any(|v| v.name == h.baseline) {
        return bad("baseline", format!("`{}` names no variant", h.baseline));
    }
    Ok(())
}

/// Check a record read from a file against a checked header (fingerprint, job index, variant,
/// seed, muscles) and put its muscles in the header's order, matched by name. The error is
/// (field of the record, reason).
pub fn check_record(h: &StudyHeader, mut r: RunRecord) -> std::result::Result<RunRecord, FieldError> {
    let bad = |f: &str, reason: String| Err(FieldError::new(f, reason));
    if r.fingerprint != h.fingerprint {
        return bad("fingerprint", format!("record of a different study (fingerprint {})", r.fingerprint));
    }
    if r.index >= h.total_jobs {
        return bad("index", format!("job {} out of range (the study has {} jobs)", r.index, h.total_jobs));
    }
    let ns = h.seeds.len();
    let Some(v) = h.variants.get(r.index / ns.max(1)).map(|v| &v.name).filter(|_| ns > 0) else {
        return bad("index", format!("job {} does not fit the study's variants and seeds", r.index));
    };
    let s = h.seeds[r.index % ns];
    if r.variant != *v || r.seed != s {
        return bad(
            "variant",
            format!("job {} should be `{v}` seed {s}, found `{}` seed {}", r.index, r.variant, r.seed),
        );
    }
    if let super::types::RunOutcome::Done(d) = &mut r.outcome {
        let mut ordered = Vec::with_capacity(h.muscles.len());
        for name in &h.muscles {
            let found: Vec<usize> = (0..d.muscles.len()).filter(|&i| d.muscles[i].name == *name).collect();
            match found.as_slice() {
                [i] => ordered.push(d.muscles[*i].clone()),
                [] => return bad("muscles", format!("muscle `{name}` of the study is missing")),
                _ => return bad("muscles", format!("muscle `{name}` appears {} times", found.len())),
            }
        }
        if let Some(extra) = d.muscles.iter().find(|m| !h.muscles.contains(&m.name)) {
            return bad("muscles", format!("`{}` is not a muscle of the study", extra.name));
        }
        d.muscles = ordered;
    }
    Ok(r)
}

fn mean_values(name: &str, values: &[&MuscleValues]) -> MuscleValues {
    let n = values.len() as f64;
    let mean = |f: fn(&MuscleValues) -> f64| values.iter().map(|v| f(v)).sum::<f64>() / n;
    MuscleValues {
        name: name.to_string(),
        final_activation: mean(|v| v.final_activation),
        final_force_n: mean(|v| v.final_force_n),
        final_force_frac: mean(|v| v.final_force_frac),
        peak_activation: mean(|v| v.peak_activation),
        effort_share: mean(|v| v.effort_share),
        final_activation_share: mean(|v| v.final_activation_share),
    }
}

/// Build the report from the header and the records present (any order). Pure. Records are
/// placed by job index (out-of-range indices are ignored; of two with one index the later
/// wins) and muscles are looked up by name (a missing muscle counts as NaN), so that records
/// checked by [`check_record`] give exact results and anything else cannot panic.
pub fn aggregate(header: StudyHeader, records: Vec<RunRecord>, wall_time_s: f64) -> StudyReport {
    let ns = header.seeds.len();
    let slots = header.variants.len() * ns;
    let mut by_index: Vec<Option<RunRecord>> = vec![None; slots];
    for r in records {
        if r.index < slots {
            let i = r.index;
            by_index[i] = Some(r);
        }
    }
    let missing_jobs: Vec<usize> = (0..slots).filter(|&i| by_index[i].is_none()).collect();
    let b = header.variants.iter().position(|v| v.name == header.baseline);
    let nan = |name: &str| MuscleValues {
        name: name.to_string(),
        final_activation: f64::NAN,
        final_force_n: f64::NAN,
        final_force_frac: f64::NAN,
        peak_activation: f64::NAN,
        effort_share: f64::NAN,
        final_activation_share: f64::NAN,
    };
    // The values of every muscle, in header order, of a completed run.
    let values = |r: &RunRecord| -> Option<Vec<MuscleValues>> {
        r.results()?;
        Some(header.muscles.iter().map(|m| r.muscle(m).cloned().unwrap_or_else(|| nan(m))).collect())
    };
    let done_values: Vec<Option<Vec<MuscleValues>>> = by_index.iter().map(|r| r.as_ref().and_then(&values)).collect();
    let baseline_of = |k: usize| b.and_then(|b| done_values[b * ns + k].as_ref());
    let mut run_changes = Vec::new();
    let mut variants = Vec::new();
    for (vi, info) in header.variants.iter().enumerate() {
        let mine: Vec<(usize, &RunRecord)> =
            (0..ns).filter_map(|k| by_index[vi * ns + k].as_ref().map(|r| (k, r))).collect();
        let ok: Vec<(usize, &Vec<MuscleValues>)> =
            (0..ns).filter_map(|k| done_values[vi * ns + k].as_ref().map(|v| (k, v))).collect();
        let compared: Vec<(usize, &Vec<MuscleValues>, &Vec<MuscleValues>)> =
            ok.iter().filter_map(|&(k, v)| baseline_of(k).map(|bv| (k, v, bv))).collect();
        for &(k, v, bv) in &compared {
            let r = by_index[vi * ns + k].as_ref().expect("a completed run is present");
            run_changes.push(RunChange {
                index: r.index,
                variant: r.variant.clone(),
                seed: r.seed,
                muscles: v.iter().zip(bv).map(|(a, b)| a.minus(b)).collect(),
            });
        }
        let failures =
            mine.iter().filter_map(|(_, r)| r.reason().map(|why| format!("seed {}: {why}", r.seed))).collect();
        let muscles: Vec<VariantMuscle> = if ok.is_empty() {
            vec![]
        } else {
            header
                .muscles
                .iter()
                .enumerate()
                .map(|(i, name)| {
                    let all: Vec<&MuscleValues> = ok.iter().map(|(_, v)| &v[i]).collect();
                    let mean = mean_values(name, &all);
                    let shares: Vec<f64> = all.iter().map(|v| v.final_activation_share).collect();
                    let compared_shares: Vec<f64> =
                        compared.iter().map(|(_, v, _)| v[i].final_activation_share).collect();
                    let deltas: Vec<MuscleValues> = compared.iter().map(|(_, v, bv)| v[i].minus(&bv[i])).collect();
                    VariantMuscle {
                        name: name.clone(),
                        final_activation: mean.final_activation,
                        final_force_n: mean.final_force_n,
                        final_force_frac: mean.final_force_frac,
                        effort_share: mean.effort_share,
                        final_activation_share: mean.final_activation_share,
                        share: Spread::of(&shares).expect("at least one completed run"),
                        compared_share: Spread::of(&compared_shares),
                        delta: (!deltas.is_empty()).then(|| mean_values(name, &deltas.iter().collect::<Vec<_>>())),
                    }
                })
                .collect()
        };
        let is_baseline = Some(vi) == b;
        let takes_over = if is_baseline { vec![] } else { take_over(&muscles) };
        variants.push(VariantReport {
            name: info.name.clone(),
            changes: info.changes.clone(),
            is_baseline,
            grid: info.grid.clone(),
            runs: mine.len(),
            ok: ok.len(),
            failed: mine.len() - ok.len(),
            tracking_ok: mine.iter().filter(|(_, r)| r.results().is_some_and(|d| d.tracking_ok)).count(),
            failures,
            compared_seeds: compared.iter().map(|(k, _, _)| header.seeds[*k]).collect(),
            muscles,
            takes_over,
        });
    }
    let runs: Vec<RunRecord> = by_index.into_iter().flatten().collect();
    StudyReport {
        complete: missing_jobs.is_empty(),
        missing_jobs,
        study: header,
        variants,
        runs,
        run_changes,
        wall_time_s,
        execution: Execution::default(),
    }
}

fn take_over(muscles: &[VariantMuscle]) -> Vec<TakeOver> {
    let mut rises: Vec<(usize, f64)> = muscles
        .iter()
        .enumerate()
        .filter_map(|(i, m)| m.delta.as_ref().map(|d| (i, d.final_force_n)))
        .filter(|(_, d)| d.is_finite() && *d > 0.0)
        .collect();
    rises.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    let top = rises.first().map_or(0.0, |r| r.1);
    rises
        .into_iter()
        .take(TAKE_OVER_MAX)
        .filter(|(_, d)| *d >= TAKE_OVER_MIN_FRAC * top)
        .map(|(i, d)| TakeOver { muscle: muscles[i].name.clone(), delta_force_n: d })
        .collect()
}
