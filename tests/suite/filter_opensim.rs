//! Motions filtered as OpenSim 4.6 filters them (issue 38): `Storage::pad(len/2)`, the
//! resampling of uneven times at the smallest step, the third-order Butterworth forward and
//! backward with OpenSim's start, and the quintic spline through the padded table, against
//! OpenSim's own results on Arm26's and gait10dof18musc's inverse-kinematics motions
//! (`tests/data/opensim/oracle/`, written by `tools/crosscheck/opensim_gait_filter.py`).

use sinew::io::motion::{coordinate_columns, motion_in_window, CoordinateColumn};
use sinew::io::table::read_table;
use sinew::math::filter::Lowpass;
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(name)
}

/// The largest difference per column over that column's peak magnitude.
fn worst_relative(a: &[Vec<f64>], b: &[Vec<f64>]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| {
            let peak = y.iter().fold(0.0_f64, |m, v| m.max(v.abs())).max(1e-12);
            x.iter().zip(y).fold(0.0_f64, |m, (p, q)| m.max((p - q).abs())) / peak
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_filtered_table_is_opensims_to_round_off() {
    for (motion, stem) in [
        ("arm26_InverseKinematics.mot", "arm26_InverseKinematics"),
        ("gait10dof18musc/subject01_walk_IK.mot", "subject01_walk_IK"),
    ] {
        let raw = read_table(&data(motion)).unwrap();
        let f = Lowpass::new(6.0).filter_table(&raw.time, &raw.columns);
        let resampled = read_table(&data(&format!("oracle/{stem}_resampled_padded.sto"))).unwrap();
        assert_eq!(f.time.len(), resampled.time.len(), "{stem}: rows of the padded, resampled grid");
        let dt_err = f.time.iter().zip(&resampled.time).fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(dt_err < 1e-14, "{stem}: grid off by {dt_err} s");
        let win = read_table(&data(&format!("oracle/{stem}_filtered.sto"))).unwrap();
        let first = f.time.iter().position(|t| (t - win.time[0]).abs() < 1e-12).expect("window start on the grid");
        let mine: Vec<Vec<f64>> = f.columns.iter().map(|c| c[first..first + win.time.len()].to_vec()).collect();
        let e = worst_relative(&mine, &win.columns);
        eprintln!("{stem}: filtered coordinates vs OpenSim, worst {e:.2e} of a column's peak");
        assert!(e < 1e-12, "{stem}: {e}");
    }
}

/// The model's coordinates as motion columns (each with its motion type).
fn columns_of(model: &str) -> Vec<CoordinateColumn> {
    coordinate_columns(&sinew::io::problem::ProblemSource::read(&data(model)).unwrap().validate().unwrap().model)
}

#[test]
fn the_motion_gives_opensims_frames_and_q_qdot_qddot() {
    // ID's frames (the resampled grid from the last time at or before the window's start)
    // and q, q̇, q̈ from the quintic spline through the padded, filtered table in radians.
    for (model, motion, stem, window) in [
        ("arm26.osim", "arm26_InverseKinematics.mot", "arm26_InverseKinematics", (None, None)),
        (
            "gait10dof18musc/subject01.osim",
            "gait10dof18musc/subject01_walk_IK.mot",
            "subject01_walk_IK",
            (Some(0.5), Some(1.9)),
        ),
    ] {
        let raw = read_table(&data(motion)).unwrap();
        let m = motion_in_window(&raw, &columns_of(model), Some(Lowpass::new(6.0)), window).unwrap();
        let q = read_table(&data(&format!("oracle/{stem}_q.sto"))).unwrap();
        let u = read_table(&data(&format!("oracle/{stem}_u.sto"))).unwrap();
        let udot = read_table(&data(&format!("oracle/{stem}_udot.sto"))).unwrap();
        assert_eq!(m.time.len(), q.time.len(), "{stem}: frames");
        let dt = m.time.iter().zip(&q.time).fold(0.0_f64, |a, (x, y)| a.max((x - y).abs()));
        assert!(dt < 1e-14, "{stem}: frame times off by {dt}");
        let n = m.coordinates.len();
        let mut mine =
            [vec![vec![0.0; q.time.len()]; n], vec![vec![0.0; q.time.len()]; n], vec![vec![0.0; q.time.len()]; n]];
        let mut s = sinew::control::ReferenceSample {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            qddd: vec![0.0; n],
        };
        for (k, t) in m.time.iter().enumerate() {
            m.sample_at(*t, &mut s);
            for j in 0..n {
                mine[0][j][k] = s.q[j];
                mine[1][j][k] = s.qd[j];
                mine[2][j][k] = s.qdd[j];
            }
        }
        let col = |t: &sinew::io::table::Table| -> Vec<Vec<f64>> {
            m.coordinates.iter().map(|c| t.columns[t.labels.iter().position(|l| l == c).unwrap()].clone()).collect()
        };
        let (eq, eu, ea) = (
            worst_relative(&mine[0], &col(&q)),
            worst_relative(&mine[1], &col(&u)),
            worst_relative(&mine[2], &col(&udot)),
        );
        eprintln!("{stem}: q {eq:.1e}, q̇ {eu:.1e}, q̈ {ea:.1e} of each coordinate's peak");
        // OpenSim's GCV spline keeps a smoothing parameter of 1e-15 (relative), sinew's is the
        // exact interpolant: q̈ agrees to 1e-10 of its peak.
        assert!(eq < 1e-12 && eu < 1e-11 && ea < 1e-10, "{stem}: {eq} {eu} {ea}");
    }
}

#[test]
fn printed_times_that_jitter_are_taken_as_they_are() {
    // 600 Hz printed to 4 decimals (0.0016 or 0.0017 s steps, as OpenSim's GRF files): the
    // spline passes through each sample at its own time; the filter resamples at the smallest
    // step (OpenSim's Storage::lowpassIIR) and keeps a slow signal.
    let time: Vec<f64> = (0..601).map(|k| (k as f64 / 600.0 * 1e4).round() / 1e4).collect();
    let y: Vec<f64> = time.iter().map(|t| (2.0 * std::f64::consts::PI * t).sin()).collect();
    let text = std::iter::once("time,a".to_string())
        .chain(time.iter().zip(&y).map(|(t, v)| format!("{t},{v}")))
        .collect::<Vec<_>>()
        .join("\n");
    let table = sinew::io::table::parse_table(&text, std::path::Path::new("jitter.csv")).unwrap();
    let cols = [CoordinateColumn { name: "a".into(), motion: sinew::model::MotionType::Rotational }];
    let m = motion_in_window(&table, &cols, None, (None, None)).unwrap();
    let mut s = sinew::control::ReferenceSample { q: vec![0.0], qd: vec![0.0], qdd: vec![0.0], qddd: vec![0.0] };
    for k in [0, 1, 2, 3, 300, 599, 600] {
        m.sample_at(time[k], &mut s);
        assert!((s.q[0] - y[k]).abs() < 1e-12, "sample {k}");
    }
    let f = motion_in_window(&table, &cols, Some(Lowpass::new(6.0)), (None, None)).unwrap();
    let dt = f.time.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    assert!((dt - 0.0016).abs() < 1e-12, "resampled at the smallest step: {dt}");
    for (t, q) in f.time.iter().zip(&f.q[0]) {
        assert!((q - (2.0 * std::f64::consts::PI * t).sin()).abs() < 2e-3, "{t}: {q}");
    }
}

#[test]
fn columns_filtered_together_equal_each_filtered_alone_bit_for_bit() {
    // Uneven times (a 1 kHz table with one short step, as an RRA result): the filter resamples
    // ~5.4 s of padded table at the 1e-4 s step, 54,000 rows × 9 columns, which the filter
    // splits between threads and runs four columns side by side. Each column's result must
    // not depend on its company.
    let mut time: Vec<f64> = (0..2700).map(|k| k as f64 * 1e-3).collect();
    time.insert(1001, 1.0001);
    let columns: Vec<Vec<f64>> = (0..9)
        .map(|c| time.iter().map(|t| (c as f64 + 1.0) * (3.0 * t + 0.2 * c as f64).sin() + 0.1 * t * t).collect())
        .collect();
    let f = Lowpass::new(6.0);
    let together = f.filter_table(&time, &columns);
    assert!(together.time.len() > 50_000, "{} rows", together.time.len());
    for (c, col) in columns.iter().enumerate() {
        let alone = f.filter_table(&time, std::slice::from_ref(col));
        assert_eq!(alone.time, together.time);
        assert!(
            alone.columns[0].iter().zip(&together.columns[c]).all(|(a, b)| a.to_bits() == b.to_bits()),
            "column {c} differs when filtered with the others"
        );
    }
    // And a smooth column keeps its shape away from the ends.
    let k = together.time.iter().position(|t| *t >= 1.5).unwrap();
    let expect = 1.0 * (3.0f64 * 1.5).sin() + 0.1 * 1.5 * 1.5;
    assert!((together.columns[0][k] - expect).abs() < 1e-3, "{} vs {expect}", together.columns[0][k]);
}
