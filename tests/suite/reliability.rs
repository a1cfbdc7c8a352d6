//! Reliability of the library (issue 30): streamed OpenSim outputs (memory does not grow with
//! a run), one writer for every output (special files, symbolic links), memory estimated
//! before an in-memory run, structured static optimisation at hundreds of muscles, values
//! refused before they make results non-finite.

use crate::common::*;
use sinew::io::table::{format_table, TableKind};
use sinew::output::opensim::{OpenSimResults, ACTIVATION_FILE, FORCE_FILE, MOTION_FILE};
use sinew::run::simulate::simulate;
use sinew::sim::{Observer, RunInfo};
use std::path::PathBuf;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-reliability-lib-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn opensim_results_stream_their_rows_and_write_the_same_tables() {
    let p = load("shoulder.json");
    let mut o = p.sim_options();
    o.t_end_s = 0.6;
    let run = simulate(&p, &o).unwrap();
    let steps = &run.trace.steps;
    let d = scratch("stream");
    let mut obs = OpenSimResults::new(&p.model, &d, &p.name);
    obs.start(&RunInfo {
        problem: p.name.clone(),
        resolver: o.resolver,
        records: steps.len(),
        joint_names: run.trace.joint_names.clone(),
        muscle_names: run.trace.muscle_names.clone(),
        dt_s: o.dt_s,
        load_columns: Vec::new(),
    });
    obs.record(&steps[0]).unwrap();
    // Streaming: no allocation per record (the rows go to the files, not into memory).
    let before = allocations();
    for r in &steps[1..] {
        obs.record(r).unwrap();
    }
    let used = allocations() - before;
    assert!(used <= 3 * (steps.len() / 300 + 1), "{used} allocations for {} records", steps.len() - 1);
    assert_eq!(obs.len(), steps.len());
    let files = obs.commit().unwrap();
    assert_eq!(files.len(), 3);
    // Byte for byte what the in-memory table writer gives.
    let time: Vec<f64> = steps.iter().map(|r| r.t).collect();
    let q: Vec<Vec<f64>> = steps.iter().map(|r| r.q.iter().map(|x| x.to_degrees()).collect()).collect();
    let a: Vec<Vec<f64>> = steps.iter().map(|r| r.activation.iter().copied().collect()).collect();
    let f: Vec<Vec<f64>> = steps.iter().map(|r| r.phi.iter().copied().collect()).collect();
    let joints = &run.trace.joint_names;
    let muscles = &run.trace.muscle_names;
    for (file, kind, labels, rows, title) in [
        (MOTION_FILE, TableKind::Motion, joints, &q, "motion"),
        (ACTIVATION_FILE, TableKind::Storage, muscles, &a, "activation"),
        (FORCE_FILE, TableKind::Storage, muscles, &f, "force"),
    ] {
        let want = format_table(&format!("{}_{title}", p.name), kind, labels, &time, rows);
        assert_eq!(std::fs::read_to_string(d.join(file)).unwrap(), want, "{file}");
    }
}

#[test]
fn a_streamed_table_with_fewer_rows_than_announced_gets_the_right_header() {
    let d = scratch("short");
    let labels = vec!["a".to_string(), "b".to_string()];
    let mut t =
        sinew::io::table::TableStream::create(&d.join("t.sto"), "t", TableKind::Storage, &labels, 1000).unwrap();
    t.push_row(0.0, [1.0, 2.0].into_iter()).unwrap();
    t.push_row(0.5, [3.0, 4.5].into_iter()).unwrap();
    t.commit().unwrap();
    let want = format_table("t", TableKind::Storage, &labels, &[0.0, 0.5], &[vec![1.0, 2.0], vec![3.0, 4.5]]);
    assert_eq!(std::fs::read_to_string(d.join("t.sto")).unwrap(), want);
    let names: Vec<String> =
        std::fs::read_dir(&d).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert_eq!(names, vec!["t.sto".to_string()], "no temporary left");
}
