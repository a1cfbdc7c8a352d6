//! Shards and merge: the part file `study-part-K-of-N.json` ([`PartFile`], written and read
//! as the same type) and [`merge_parts`], which checks every part and joins them into the
//! report one full run gives.

use super::aggregate::{aggregate, check_header, check_record};
use super::types::{RunRecord, StudyHeader, StudyReport};
use crate::error::{Result, SinewError};
use crate::io::parse_json;
use crate::io::read_text;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The `format` of part files.
pub const PART_FORMAT: &str = "sinew-study-part";

/// A part file: the records of one shard's jobs with the study's header.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartFile {
    /// Always [`PART_FORMAT`].
    pub format: String,
    /// `(K, N)`: shard K (0-based) of N.
    pub shard: (usize, usize),
    /// Wall time of the shard (s) — a wall-clock field.
    pub wall_time_s: f64,
    /// The study.
    pub header: StudyHeader,
    /// The shard's jobs, in job order.
    pub jobs: Vec<RunRecord>,
}

/// Parse `K/N` (0-based `K < N`), as in `--shard $SLURM_ARRAY_TASK_ID/4`.
pub fn parse_shard(s: &str) -> std::result::Result<(usize, usize), String> {
    let bad = || format!("expected K/N with 0 ≤ K < N (0-based, e.g. `--shard $SLURM_ARRAY_TASK_ID/4`), got `{s}`");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k >= n {
        return Err(bad());
    }
    Ok((k, n))
}

/// File name of shard `k` of `n`.
pub fn part_file_name(k: usize, n: usize) -> String {
    format!("study-part-{k}-of-{n}.json")
}

/// Read and check one part file: an error names the file and the field.
pub fn read_part(path: &Path) -> Result<PartFile> {
    let inv = |field: String, reason: String| SinewError::Invalid { path: path.to_path_buf(), field, reason };
    let part: PartFile = parse_json(&read_text(path)?, path)?;
    if part.format != PART_FORMAT {
        return Err(inv("format".into(), format!("expected `{PART_FORMAT}`, got `{}`", part.format)));
    }
    let (k, n) = part.shard;
    if n == 0 || k >= n {
        return Err(inv("shard".into(), format!("need [K, N] with 0 ≤ K < N, got [{k}, {n}]")));
    }
    check_header(&part.header).map_err(|e| e.within("header").in_file(path))?;
    let mut jobs = Vec::with_capacity(part.jobs.len());
    for (i, j) in part.jobs.iter().enumerate() {
        let j = check_record(&part.header, j.clone()).map_err(|e| e.within(&format!("jobs[{i}]")).in_file(path))?;
        if j.index % n != k {
            return Err(inv(format!("jobs[{i}].index"), format!("job {} does not belong to shard {k}/{n}", j.index)));
        }
        jobs.push(j);
    }
    Ok(PartFile { jobs, ..part })
}

/// The part files named by `inputs` (folders are searched for `study-part-K-of-N.json`).
fn part_files(inputs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for p in inputs {
        if p.is_dir() {
            let rd =
                std::fs::read_dir(p).map_err(|source| SinewError::Io { path: p.clone(), action: "read", source })?;
            let mut found: Vec<PathBuf> = rd
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|f| {
                    f.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("study-part-") && n.ends_with(".json") && n.contains("-of-"))
                })
                .collect();
            found.sort();
            if found.is_empty() {
                return Err(SinewError::Invalid {
                    path: p.clone(),
                    field: ".".into(),
                    reason: "no partial results (study-part-K-of-N.json) in this folder".into(),
                });
            }
            files.extend(found);
        } else {
            files.push(p.clone());
        }
    }
    if files.is_empty() {
        return Err(SinewError::Invalid {
            path: PathBuf::from("<arguments>"),
            field: "parts".into(),
            reason: "name at least one folder or partial result".into(),
        });
    }
    Ok(files)
}

/// Merge the partial results found in `inputs` (folders holding `study-part-K-of-N.json`
/// files, or such files) into the report of the full study. Errors when a part is damaged
/// (named by file and field), when the parts come from different studies (headers or
/// fingerprints differ) or when jobs are missing or duplicated. Muscles are matched by name.
pub fn merge_parts(inputs: &[PathBuf]) -> Result<StudyReport> {
    let files = part_files(inputs)?;
    let mut header: Option<(StudyHeader, PathBuf)> = None;
    let mut seen: BTreeMap<usize, PathBuf> = BTreeMap::new();
    let mut records = Vec::new();
    let mut wall: f64 = 0.0;
    let mut shard_counts = Vec::new();
    for f in &files {
        let part = read_part(f)?;
        let inv = |field: &str, reason: String| SinewError::Invalid { path: f.clone(), field: field.into(), reason };
        if let Some((h, hf)) = &header {
            if *h != part.header {
                return Err(inv(
                    "header.fingerprint",
                    format!(
                        "part of a different study (`{}`, fingerprint {}) than {} (`{}`, fingerprint {})",
                        part.header.study,
                        part.header.fingerprint,
                        hf.display(),
                        h.study,
                        h.fingerprint
                    ),
                ));
            }
        } else {
            header = Some((part.header.clone(), f.clone()));
        }
        shard_counts.push(part.shard.1);
        wall = wall.max(part.wall_time_s);
        for (k, j) in part.jobs.into_iter().enumerate() {
            if let Some(other) = seen.get(&j.index) {
                return Err(inv(
                    &format!("jobs[{k}]"),
                    format!(
                        "job {} (`{}` seed {}) is duplicated: also in {}",
                        j.index,
                        j.variant,
                        j.seed,
                        other.display()
                    ),
                ));
            }
            seen.insert(j.index, f.clone());
            records.push(j);
        }
    }
    let Some((header, _)) = header else {
        return Err(SinewError::Invalid {
            path: PathBuf::from("<arguments>"),
            field: "parts".into(),
            reason: "no partial results".into(),
        });
    };
    let missing: Vec<usize> = (0..header.total_jobs).filter(|i| !seen.contains_key(i)).collect();
    if !missing.is_empty() {
        let n = shard_counts[0];
        let shards: BTreeSet<usize> = missing.iter().map(|i| i % n).collect();
        let shards: Vec<String> = shards.iter().map(|k| format!("{k}/{n}")).collect();
        return Err(SinewError::Invalid {
            path: files[0].clone(),
            field: "jobs".into(),
            reason: format!(
                "{} of {} jobs are missing (indices {:?}): run shard(s) {} (0-based K/N) and merge again",
                missing.len(),
                header.total_jobs,
                missing,
                shards.join(", ")
            ),
        });
    }
    Ok(aggregate(header, records, wall))
}
