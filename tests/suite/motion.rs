//! Motions in, OpenSim results out, static optimisation along a motion (issue 13): the
//! `.mot`/`.sto` reader and writer, the zero-phase filter, the quintic interpolant, the
//! motion reference's tracking and `sinew static-opt` on OpenSim's Arm26 IK motion.

use crate::common::*;
use sinew::io::motion::{coordinate_columns, motion_from_table, read_motion, CoordinateColumn};
use sinew::io::problem::ProblemSource;
use sinew::io::table::{format_table, parse_table, read_table, write_table, TableKind};
use sinew::math::filter::Lowpass;
use sinew::math::QuinticSpline;
use sinew::model::MotionType;
use sinew::run::simulate::simulate;
use sinew::static_opt::along::{static_opt_along, MotionStaticOptSettings};
use sinew::{Problem, ResolverKind, SinewError};
use std::path::{Path, PathBuf};
use std::process::Command;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/opensim").join(name)
}

fn ik_motion() -> PathBuf {
    data("arm26_InverseKinematics.mot")
}

/// problems/arm26.json on its inverse-kinematics motion, low-passed at 6 Hz.
fn arm26_on_ik() -> Problem {
    source("arm26.json").with_motion(&ik_motion(), Some(6.0)).validate().unwrap()
}

fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sinew-motion-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn sinew(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sinew")).args(args).output().expect("binary runs")
}

fn coords(names: &[(&str, bool)]) -> Vec<CoordinateColumn> {
    let motion = |t: bool| if t { MotionType::Translational } else { MotionType::Rotational };
    names.iter().map(|(n, t)| CoordinateColumn { name: n.to_string(), motion: motion(*t) }).collect()
}

fn err_text(e: SinewError) -> String {
    e.to_string()
}

// ---------------------------------------------------------------------------------------------
// Reader and writer.

#[test]
fn reads_opensims_arm26_ik_motion_by_name_in_degrees() {
    let t = read_table(&ik_motion()).unwrap();
    assert_eq!(t.labels, vec!["r_shoulder_elev", "r_elbow_flex"]);
    assert_eq!(t.time.len(), 121);
    assert_eq!(t.in_degrees(), Some(true));
    let arm = load("arm26.json");
    let m = read_motion(&ik_motion(), &arm.model, None).unwrap();
    assert_eq!(m.coordinates, arm.model.tree.coordinate_names());
    // Last frame: elbow 90.17066638°, shoulder −0.03549721° (the file's numbers, in rad).
    let last = m.last();
    assert!((last[1] - 90.17066638f64.to_radians()).abs() < 1e-12);
    assert!((last[0] + 0.03549721f64.to_radians()).abs() < 1e-12);
    assert!(m.ignored.is_empty());
}

#[test]
fn the_reader_gives_back_exactly_what_the_writer_wrote() {
    let mut rng = sinew::math::SplitMix64::new(7);
    let labels: Vec<String> =
        ["TRIlong", "BIC long", "/jointset/r_elbow/r_elbow_flex/value"].map(String::from).to_vec();
    let time: Vec<f64> = (0..50).map(|k| k as f64 / 120.0 + 0.25).collect();
    let rows: Vec<Vec<f64>> = (0..50)
        .map(|k| {
            let scale = [1e-12, 1.0, 1e17][k % 3];
            (0..3).map(|_| scale * (2.0 * rng.uniform() - 1.0)).collect()
        })
        .collect();
    let dir = tmp_dir("roundtrip");
    for kind in [TableKind::Motion, TableKind::Storage] {
        let p = dir.join("t.sto");
        write_table(&p, "test", kind, &labels, &time, &rows).unwrap();
        let t = read_table(&p).unwrap();
        assert_eq!(t.labels, labels);
        assert_eq!(t.time, time, "times bit for bit");
        for (k, row) in rows.iter().enumerate() {
            for (c, v) in row.iter().enumerate() {
                assert_eq!(t.columns[c][k].to_bits(), v.to_bits(), "row {k} column {c}");
            }
        }
        assert_eq!(t.in_degrees(), Some(kind == TableKind::Motion));
        assert_eq!(t.header_value("nRows"), Some("50"));
        assert_eq!(t.header_value("nColumns"), Some("4"));
    }
}

#[test]
fn opensim4_state_paths_match_and_extra_columns_are_listed() {
    let text = "states\nversion=1\ninDegrees=no\nendheader\n\
        time\t/jointset/r_shoulder/r_shoulder_elev/value\t/jointset/r_shoulder/r_shoulder_elev/speed\t/jointset/r_elbow/r_elbow_flex/value\n\
        0\t0.1\t0\t0.5\n0.01\t0.2\t10\t0.6\n0.02\t0.3\t10\t0.7\n";
    let t = parse_table(text, Path::new("states.sto")).unwrap();
    let m = motion_from_table(&t, &coords(&[("r_shoulder_elev", false), ("r_elbow_flex", false)]), None).unwrap();
    assert_eq!(m.q[0], vec![0.1, 0.2, 0.3], "radians (inDegrees=no) kept as they are");
    assert_eq!(m.q[1], vec![0.5, 0.6, 0.7]);
    assert_eq!(m.ignored, vec!["/jointset/r_shoulder/r_shoulder_elev/speed"]);
    assert!(m.note().unwrap().contains("/jointset/r_shoulder/r_shoulder_elev/speed"));
}

#[test]
fn opensim3_space_separated_without_in_degrees_is_radians_and_translations_stay_metres() {
    // OpenSim 3: nRows/nColumns, spaces; no inDegrees means radians.
    let text = "Coordinates\nversion=1\nnRows=3\nnColumns=3\nendheader\ntime   lift   hinge\n0.0  0.10  1.0\n0.5  0.20  1.5\n1.0  0.30  2.0\n";
    let t = parse_table(text, Path::new("old.mot")).unwrap();
    assert_eq!(t.in_degrees(), None);
    let c = coords(&[("lift", true), ("hinge", false)]);
    let m = motion_from_table(&t, &c, None).unwrap();
    assert_eq!(m.q[1], vec![1.0, 1.5, 2.0]);
    // inDegrees=yes converts rotations only: the prismatic coordinate stays in metres.
    let deg = text.replace("endheader", "inDegrees=yes\nendheader");
    let m = motion_from_table(&parse_table(&deg, Path::new("old.mot")).unwrap(), &c, None).unwrap();
    assert_eq!(m.q[0], vec![0.10, 0.20, 0.30]);
    assert!((m.q[1][2] - 2f64.to_radians()).abs() < 1e-15);
    // The bundled prismatic tree: its `lift` coordinate is a translation.
    let tree =
        Problem::from_file(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/tree_prismatic.json")).unwrap();
    let cols = coordinate_columns(&tree.model);
    assert!(cols.iter().find(|c| c.name == "lift").unwrap().motion == MotionType::Translational);
    assert!(cols.iter().filter(|c| c.name != "lift").all(|c| c.motion != MotionType::Translational));
}

#[test]
fn rows_split_alike_padded_quoted_or_space_separated() {
    // The data rows go through one csv reader (line by line when a row holds a quote):
    // padding, a trailing tab, quotes and runs of spaces give the same table.
    let plain = parse_table("m\nendheader\ntime\ta\tb\n0\t1\t2\n0.5\t3\t4\n1\t5\t6\n", Path::new("p.mot")).unwrap();
    let variants = [
        "m\nendheader\ntime\ta\tb\n  0\t1\t2\t\n0.5\t3\t4  \n1\t5\t6\n",
        "t,a,b\n0,\"1\",2\n0.5,3,4\n1,5,\"6\"\n",
        "m\nendheader\ntime   a  b\n0 1    2\n 0.5  3 4\n1 5 6\n",
        "m\r\nendheader\r\ntime\ta\tb\r\n0\t1\t2\r\n0.5\t3\t4\r\n1\t5\t6\r\n",
    ];
    for text in variants {
        let t = parse_table(text, Path::new("v.mot")).unwrap();
        assert_eq!((&t.time, &t.columns), (&plain.time, &plain.columns), "{text:?}");
    }
    // A bad row is still named by its line.
    let e = err_text(parse_table("t,a\n0,1\n1,\"x\"\n", Path::new("q.csv")).unwrap_err());
    assert!(e.contains("q.csv") && e.contains("row 2 (line 3)") && e.contains("`x`"), "{e}");
}

#[test]
fn an_rra_result_with_uneven_times_and_a_repeated_last_row_reads_low_passed() {
    // gait10dof18musc's RRA kinematics (CMC's desired kinematics): the integrator's own steps
    // (1 ms, and 19 µs … 1 ms around its events) and the last state written twice. Low-passed,
    // it is resampled as OpenSim's filter does; without the filter the error says so.
    let g = data("gait10dof18musc/subject_adjusted_Kinematics_q.sto");
    let t = read_table(&g).unwrap();
    assert_eq!((t.time.len(), t.repeated_rows), (2536, 1));
    let osim = data("gait10dof18musc/subject01.osim");
    let p = ProblemSource::read(&osim).unwrap().with_motion(&g, Some(6.0)).validate().unwrap();
    let m = p.reference.motion().unwrap();
    let n = p.model.dof();
    let mut s =
        sinew::control::ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
    m.sample_into(1.0, &mut s);
    assert!(s.q.iter().chain(&s.qd).chain(&s.qdd).all(|x| x.is_finite()));
    // pelvis_ty near 1 m, knee flexion in radians (about −5° … −65° in the file).
    assert!((s.q[2] - 1.0).abs() < 0.1 && s.q.iter().all(|x| x.abs() < 1.5), "{:?}", s.q);
    let e = err_text(ProblemSource::read(&osim).unwrap().with_motion(&g, None).validate().unwrap_err());
    assert!(e.contains("uniformly spaced") && e.contains("--lowpass-hz"), "{e}");
}

#[test]
fn bad_motions_are_errors_naming_the_file_and_the_place() {
    let c = coords(&[("r_shoulder_elev", false), ("r_elbow_flex", false)]);
    let head = "m\ninDegrees=yes\nendheader\n";
    // A missing coordinate, named.
    let t = parse_table(&format!("{head}time\tr_shoulder_elev\n0\t1\n1\t2\n"), Path::new("a.mot")).unwrap();
    let e = err_text(motion_from_table(&t, &c, None).unwrap_err());
    assert!(e.contains("a.mot") && e.contains("r_elbow_flex") && e.contains("no column"), "{e}");
    // Time not increasing: the row is named.
    let e = err_text(parse_table(&format!("{head}time\ta\n0\t1\n0.1\t2\n0.1\t3\n"), Path::new("b.mot")).unwrap_err());
    assert!(e.contains("b.mot") && e.contains("row 3") && e.contains("increase"), "{e}");
    // A row that repeats the one before it to print precision (OpenSim's RRA writes its last
    // state twice: gait10dof18musc's subject_adjusted_Kinematics_q.sto, 1e-10° apart) is left
    // out and counted; nRows counts it. 1e-6 apart it is an error.
    let t = parse_table(
        "m\nnRows=4\nendheader\ntime\ta\n0\t1\n0.1\t2\n0.2\t-15.8144892103\n0.2\t-15.8144892102\n",
        Path::new("r.mot"),
    )
    .unwrap();
    let e = err_text(
        parse_table(&format!("{head}time\ta\n0\t1\n0.1\t2\n0.1\t2.000001\n"), Path::new("s.mot")).unwrap_err(),
    );
    assert!(e.contains("s.mot") && e.contains("row 3") && e.contains("increase"), "{e}");
    let t = sinew::io::table::Table { columns: vec![t.columns[0].iter().map(|x| x.round()).collect()], ..t };
    assert_eq!((t.time, t.columns, t.repeated_rows), (vec![0.0, 0.1, 0.2], vec![vec![1.0, 2.0, -16.0]], 1));
    // A field that is not a number, and a short row.
    let e = err_text(parse_table(&format!("{head}time\ta\n0\t1\n0.1\tx\n"), Path::new("c.mot")).unwrap_err());
    assert!(e.contains("c.mot") && e.contains("row 2") && e.contains("column a") && e.contains("`x`"), "{e}");
    let e = err_text(parse_table(&format!("{head}time\ta\tb\n0\t1\t2\n0.1\t2\n"), Path::new("d.mot")).unwrap_err());
    assert!(e.contains("d.mot") && e.contains("row 2") && e.contains("has 2 values"), "{e}");
    // nRows that disagrees with the table.
    let e = err_text(parse_table("m\nnRows=5\nendheader\ntime\ta\n0\t1\n1\t2\n", Path::new("e.mot")).unwrap_err());
    assert!(e.contains("e.mot") && e.contains("nRows") && e.contains("5"), "{e}");
    // A missing file.
    let e = err_text(read_table(Path::new("/nonexistent/f.mot")).unwrap_err());
    assert!(e.contains("/nonexistent/f.mot") && e.contains("cannot read"), "{e}");
    // Uneven times cannot be filtered or splined.
    let t = parse_table(
        &format!("{head}time\tr_shoulder_elev\tr_elbow_flex\n0\t1\t1\n0.1\t2\t2\n0.5\t3\t3\n"),
        Path::new("f.mot"),
    )
    .unwrap();
    let e = err_text(motion_from_table(&t, &c, None).unwrap_err());
    assert!(e.contains("f.mot") && e.contains("row 2") && e.contains("uniformly"), "{e}");
    // A cut-off above the Nyquist frequency.
    let t = parse_table(
        &format!("{head}time\tr_shoulder_elev\tr_elbow_flex\n0\t1\t1\n0.1\t2\t2\n0.2\t3\t3\n"),
        Path::new("g.mot"),
    )
    .unwrap();
    let e = err_text(motion_from_table(&t, &c, Some(Lowpass::new(6.0))).unwrap_err());
    assert!(e.contains("g.mot") && e.contains("lowpass_hz") && e.contains("half the sampling rate"), "{e}");
}

#[test]
fn the_csv_table_reference_goes_through_the_same_reader() {
    let t = parse_table("t, shoulder_deg, elbow_deg\n0, 45, 70\n1, 75, 100\n", Path::new("r.csv")).unwrap();
    assert!(t.header.is_empty());
    assert_eq!(t.labels, vec!["shoulder_deg", "elbow_deg"]);
    assert_eq!(t.columns[1], vec![70.0, 100.0]);
    // A CSV motion: `<coordinate>_deg` columns in degrees, by name (any order).
    let t = parse_table("time,elbow_deg,shoulder\n0,90,0.5\n1,80,0.25\n", Path::new("m.csv")).unwrap();
    let m = motion_from_table(&t, &coords(&[("shoulder", false), ("elbow", false)]), None).unwrap();
    assert_eq!(m.q[0], vec![0.5, 0.25]);
    assert!((m.q[1][0] - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
}

// ---------------------------------------------------------------------------------------------
// Filter and interpolant.

/// Amplitude of the steady response of the zero-phase filter to a sine of `f` Hz, measured
/// over the middle half of a 20 s signal at 120 Hz.
fn sine_gain(filter: &Lowpass, f: f64) -> f64 {
    let dt = 1.0 / 120.0;
    let n = 2400;
    let x: Vec<f64> = (0..n).map(|k| (2.0 * std::f64::consts::PI * f * k as f64 * dt).sin()).collect();
    let y = filter.filtfilt(&x, dt);
    // Least-squares amplitude against sin and cos over the middle.
    let (mut ss, mut sc, mut yy_s, mut yy_c) = (0.0, 0.0, 0.0, 0.0);
    for k in n / 4..3 * n / 4 {
        let w = 2.0 * std::f64::consts::PI * f * k as f64 * dt;
        ss += w.sin() * w.sin();
        sc += w.cos() * w.cos();
        yy_s += y[k] * w.sin();
        yy_c += y[k] * w.cos();
    }
    let (a, b) = (yy_s / ss, yy_c / sc);
    assert!(b.abs() < 1e-3 * a.abs().max(1e-6), "zero phase: quadrature part {b} vs {a}");
    a.hypot(b)
}

#[test]
fn the_zero_phase_butterworth_halves_a_sine_at_its_cut_off_and_has_no_phase_lag() {
    for order in [2, 3, 4] {
        let f = Lowpass { cutoff_hz: 6.0, order };
        // Forward and backward: |H|² = 1/(1 + (Ω/Ω_c)^{2N})² with the pre-warped frequency.
        let warp = |hz: f64| (std::f64::consts::PI * hz / 120.0).tan() / (std::f64::consts::PI * 6.0 / 120.0).tan();
        for hz in [1.0, 3.0, 6.0, 12.0, 20.0] {
            let expected = 1.0 / (1.0 + warp(hz).powi(2 * order as i32));
            let g = sine_gain(&f, hz);
            assert!((g - expected).abs() < 2e-3, "order {order}, {hz} Hz: gain {g}, expected {expected}");
        }
    }
}

#[test]
fn the_filter_keeps_constants_and_ramps_and_smooths_noise() {
    let f = Lowpass::new(6.0);
    let dt = 1.0 / 120.0;
    let c = f.filtfilt(&[1.25; 50], dt);
    assert!(c.iter().all(|v| (v - 1.25).abs() < 1e-12));
    // Odd-reflection padding and unit DC gain keep a ramp a ramp. OpenSim's start of each
    // pass (its first three outputs are its inputs, issue 38) leaves a start-up transient that
    // dies out over the padding: a few millionths of the rise at the ends, 1e-8 in the middle.
    let ramp: Vec<f64> = (0..121).map(|k| 0.3 + 2.0 * k as f64 * dt).collect();
    let r = f.filtfilt(&ramp, dt);
    let rise = ramp[120] - ramp[0];
    for (k, (a, b)) in r.iter().zip(&ramp).enumerate() {
        assert!((a - b).abs() < 1e-5 * rise, "sample {k}: {a} vs {b}");
        if (40..=75).contains(&k) {
            assert!((a - b).abs() < 1e-8, "sample {k}: {a} vs {b}");
        }
    }
    // White noise at 120 Hz loses most of its variance above 6 Hz (passband ≈ 6/60 of it).
    let mut rng = sinew::math::SplitMix64::new(3);
    let noise: Vec<f64> = (0..4000).map(|_| rng.uniform() - 0.5).collect();
    let y = f.filtfilt(&noise, dt);
    let var = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64;
    let ratio = var(&y[500..3500]) / var(&noise[500..3500]);
    assert!(ratio > 0.05 && ratio < 0.15, "variance ratio {ratio}");
}

#[test]
fn the_motion_interpolant_is_smooth_to_the_jerk_and_its_derivatives_are_consistent() {
    let arm = load("arm26.json");
    let m = read_motion(&ik_motion(), &arm.model, Some(Lowpass::new(6.0))).unwrap();
    let n = 2;
    let s = |t: f64| {
        let mut out = sinew::control::ReferenceSample {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            qddd: vec![0.0; n],
        };
        m.sample_into(t, &mut out);
        out
    };
    let h = 1e-5;
    for t in [0.05, 0.2, 0.4171, 0.5, 0.77, 0.95] {
        let (a, b, c) = (s(t - h), s(t), s(t + h));
        for j in 0..n {
            let d1 = (c.q[j] - a.q[j]) / (2.0 * h);
            let d2 = (c.qd[j] - a.qd[j]) / (2.0 * h);
            let d3 = (c.qdd[j] - a.qdd[j]) / (2.0 * h);
            assert!((d1 - b.qd[j]).abs() < 1e-6 * (1.0 + b.qd[j].abs()), "q̇ at {t}: {d1} vs {}", b.qd[j]);
            assert!((d2 - b.qdd[j]).abs() < 1e-5 * (1.0 + b.qdd[j].abs()), "q̈ at {t}: {d2} vs {}", b.qdd[j]);
            assert!((d3 - b.qddd[j]).abs() < 1e-3 * (1.0 + b.qddd[j].abs()), "jerk at {t}: {d3} vs {}", b.qddd[j]);
        }
    }
    // The jerk is continuous across the samples (a cubic spline's would jump).
    let dt = m.duration() / (m.time.len() - 1) as f64;
    let mut worst: f64 = 0.0;
    let mut scale: f64 = 0.0;
    for k in 1..m.time.len() - 1 {
        let t = k as f64 * dt;
        let (l, r) = (s(t - 1e-9), s(t + 1e-9));
        worst = worst.max((l.qddd[1] - r.qddd[1]).abs());
        scale = scale.max(l.qddd[1].abs());
    }
    assert!(worst < 1e-4 * scale, "jerk jump {worst} (scale {scale})");
    // It passes through the filtered samples (on the uniform grid the file's 8-decimal
    // times stand for).
    for k in [0, 17, 60, 120] {
        assert!((s(k as f64 * dt).q[1] - m.q[1][k]).abs() < 1e-10, "sample {k}");
    }
}

#[test]
fn the_quintic_spline_converges_to_a_smooth_function_with_its_derivatives() {
    // sin(2πt) sampled at 120 Hz: interior value, velocity, acceleration and jerk close to
    // the exact ones (quintic splines are O(h⁶) in value).
    let h = 1.0 / 120.0;
    let w = 2.0 * std::f64::consts::PI;
    let y: Vec<f64> = (0..241).map(|k| (w * k as f64 * h).sin()).collect();
    let s = QuinticSpline::new(0.0, h, &y);
    for t in [0.5013, 1.0, 1.377] {
        let [v, d1, d2, d3] = s.eval(t);
        assert!((v - (w * t).sin()).abs() < 1e-9, "value {v}");
        assert!((d1 - w * (w * t).cos()).abs() < 1e-6 * w, "velocity {d1}");
        assert!((d2 + w * w * (w * t).sin()).abs() < 1e-4 * w * w, "acceleration {d2}");
        assert!((d3 + w * w * w * (w * t).cos()).abs() < 1e-3 * w * w * w, "jerk {d3}");
    }
}

// ---------------------------------------------------------------------------------------------
// Static optimisation along the motion and tracking.

#[test]
fn static_opt_on_arm26_meets_the_torque_at_every_frame_within_the_activation_bounds() {
    let p = arm26_on_ik();
    let m = p.reference.motion().unwrap();
    let so = static_opt_along(&p.model, m, &MotionStaticOptSettings::default());
    assert_eq!(so.time.len(), 121);
    assert!(so.failures.is_empty(), "{:?}", so.failures);
    let n = p.model.dof();
    for k in 0..so.time.len() {
        // Σᵢ rᵢⱼ Fᵢ = τⱼ, with R from a fresh evaluation and τ = M q̈ + c + g from M, c, g
        // computed separately (composite rigid body + two Newton–Euler passes).
        let mut r = sinew::control::ReferenceSample {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            qddd: vec![0.0; n],
        };
        m.sample_into(so.time[k] - so.time[0], &mut r);
        let d = p.model.dynamics(&r.q, &r.qd);
        let tau = &d.mass_matrix * sinew::math::DVec::from_vec(r.qdd.clone()) + &d.coriolis + &d.gravity;
        let arms = p.model.moment_arms(&r.q);
        for j in 0..n {
            assert!((tau[j] - so.torque[k][j]).abs() < 1e-9 * (1.0 + tau[j].abs()), "frame {k}: inverse dynamics");
            let produced: f64 = (0..p.model.n_muscles()).map(|i| arms[(i, j)] * so.force[k][i]).sum();
            assert!((produced - tau[j]).abs() < 1e-6, "frame {k} coordinate {j}: {produced} vs {} N·m", tau[j]);
        }
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let a = so.activation[k][i];
            let a_min = mu.hill.minimum_activation();
            assert!(a >= a_min - 1e-7 && a <= 1.0 + 1e-7, "frame {k} {}: a = {a}", mu.name);
        }
    }
    // Holding the forearm against gravity needs the elbow flexors, more at 90° of flexion
    // (forearm horizontal) than with the arm hanging at 0°.
    let flexors: Vec<usize> = ["BIClong", "BICshort", "BRA"].iter().map(|n| p.model.muscle_index(n).unwrap()).collect();
    let total = |k: usize| flexors.iter().map(|&i| so.activation[k][i]).sum::<f64>();
    assert!(total(120) > total(0) + 0.05, "flexors {} → {}", total(0), total(120));
}

#[test]
fn simulate_tracks_the_filtered_arm26_motion_with_the_qp() {
    let p = arm26_on_ik();
    let mut o = p.sim_options();
    assert!((o.t_end_s - 1.0).abs() < 1e-6, "the run lasts the motion: {}", o.t_end_s);
    o.resolver = ResolverKind::Qp;
    let run = simulate(&p, &o).unwrap();
    // Starts on the motion's first frame, moving with it (Arm26's IK motion starts at ~8°/s).
    let r0 = p.reference.sample(0.0);
    for j in 0..2 {
        assert!((run.initial.q[j] - r0.q[j]).abs() < 1e-12 && (run.initial.qd[j] - r0.qd[j]).abs() < 1e-12);
    }
    assert!(r0.qd[1].to_degrees() > 3.0, "the filtered motion moves at its first frame: {}°/s", r0.qd[1].to_degrees());
    let s = sinew::report::summarise(&p, &run);
    assert!(s.tracking.rms_error_deg <= 0.5, "RMS tracking error {}°", s.tracking.rms_error_deg);
    // Independently of the summary: the last recorded posture against the motion's end.
    let last = run.trace.steps.last().unwrap();
    let end = p.reference.sample(last.t).q;
    for j in 0..2 {
        assert!((last.q[j] - end[j]).abs().to_degrees() < 1.0, "joint {j} at the end");
    }
}

// ---------------------------------------------------------------------------------------------
// The CLI.

#[test]
fn simulate_with_a_motion_writes_opensim_files_that_read_back() {
    let dir = tmp_dir("sim");
    let out = sinew(&[
        "simulate",
        problem_path("arm26.json").to_str().unwrap(),
        "--motion",
        ik_motion().to_str().unwrap(),
        "--lowpass-hz",
        "6",
        "--resolver",
        "qp",
        "--no-plots",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mot = read_table(&dir.join("motion.mot")).unwrap();
    assert_eq!(mot.in_degrees(), Some(true));
    assert_eq!(mot.labels, vec!["r_shoulder_elev", "r_elbow_flex"]);
    assert!((mot.duration() - 1.0).abs() < 1e-9);
    // The simulated elbow ends near the motion's 90°.
    let elbow_end = *mot.columns[1].last().unwrap();
    assert!((elbow_end - 90.17).abs() < 1.0, "{elbow_end}");
    // The motion file drives the same model again (reader ∘ writer).
    let arm = load("arm26.json");
    read_motion(&dir.join("motion.mot"), &arm.model, None).unwrap();
    let names: Vec<String> = arm.model.muscles.iter().map(|m| m.name.clone()).collect();
    for f in ["activation.sto", "force.sto"] {
        let t = read_table(&dir.join(f)).unwrap();
        assert_eq!(t.labels, names, "{f}");
        assert_eq!(t.in_degrees(), Some(false));
        assert_eq!(t.time.len(), mot.time.len());
    }
    // trajectory.csv and summary.json are still written.
    assert!(dir.join("trajectory.csv").exists() && dir.join("summary.json").exists());
}

#[test]
fn static_opt_cli_writes_the_sto_tables_the_summary_and_the_figure() {
    let dir = tmp_dir("so");
    let out = sinew(&[
        "static-opt",
        problem_path("arm26.json").to_str().unwrap(),
        "--motion",
        ik_motion().to_str().unwrap(),
        "--lowpass-hz",
        "6",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(v["frames"], 121);
    assert_eq!(v["failed_frames"], 0);
    assert!(v["wall_time_s"].as_f64().unwrap() > 0.0 && v["mean_us_per_frame"].as_f64().unwrap() > 0.0);
    assert!(v["failures"].as_array().unwrap().is_empty());
    assert!(v["max_torque_residual_nm"].as_f64().unwrap() < 1e-6);
    let a = read_table(&dir.join("static_optimization_activation.sto")).unwrap();
    let f = read_table(&dir.join("static_optimization_force.sto")).unwrap();
    assert_eq!(a.time.len(), 121);
    assert_eq!(a.labels, f.labels);
    let png = std::fs::read(dir.join("static_optimization_activation.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // The same run in the library gives the same activations (the CLI adds nothing).
    let p = arm26_on_ik();
    let so = static_opt_along(&p.model, p.reference.motion().unwrap(), &MotionStaticOptSettings::default());
    for (k, row) in so.activation.iter().enumerate() {
        for (i, x) in row.iter().enumerate() {
            assert_eq!(a.columns[i][k].to_bits(), x.to_bits());
        }
    }
}

#[test]
fn a_motion_missing_a_coordinate_fails_cleanly_on_the_command_line() {
    let dir = tmp_dir("bad");
    let bad = dir.join("elbow_only.mot");
    std::fs::write(
        &bad,
        format_table("x", TableKind::Motion, &["r_elbow_flex".to_string()], &[0.0, 0.1], &[vec![1.0], vec![2.0]]),
    )
    .unwrap();
    for cmd in ["simulate", "static-opt"] {
        let out = sinew(&[
            cmd,
            problem_path("arm26.json").to_str().unwrap(),
            "--motion",
            bad.to_str().unwrap(),
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("elbow_only.mot") && err.contains("r_shoulder_elev"), "{cmd}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let out = sinew(&["simulate", problem_path("arm26.json").to_str().unwrap(), "--lowpass-hz", "6"]);
    assert!(!out.status.success(), "--lowpass-hz needs --motion");
}

#[test]
fn a_problem_file_can_name_a_motion_relative_to_itself() {
    let dir = tmp_dir("file");
    std::fs::copy(ik_motion(), dir.join("ik.mot")).unwrap();
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(problem_path("arm26.json")).unwrap()).unwrap();
    v["reference"] = serde_json::json!({"type": "motion", "file": "ik.mot", "lowpass_hz": 6});
    let path = dir.join("arm26_ik.json");
    std::fs::write(&path, v.to_string()).unwrap();
    let p = Problem::from_file(&path).unwrap();
    assert_eq!(p.inputs, vec![path.clone(), dir.join("ik.mot")]);
    assert!(matches!(p.initial, sinew::sim::InitialPosture::OnReference {}));
    let m = p.reference.motion().unwrap();
    assert_eq!(m.lowpass.map(|f| f.cutoff_hz), Some(6.0));
    // The same as --motion on the command line.
    let q = arm26_on_ik();
    assert_eq!(q.reference.motion().unwrap().q, m.q);
    // A bad cut-off names the field.
    v["reference"]["lowpass_hz"] = serde_json::json!(-1);
    std::fs::write(&path, v.to_string()).unwrap();
    let e = Problem::from_file(&path).unwrap_err().to_string();
    assert!(e.contains("arm26_ik.json") && e.contains("reference.lowpass_hz"), "{e}");
}

// ---------------------------------------------------------------------------------------------
// Reserve actuators.

/// Reserve actuators on every coordinate of `p` (`--reserves optimal_force --reserve-weight
/// weight`): the static optimisation of `p` along its motion with them.
fn with_reserves(p: &Problem, optimal_force: f64, weight: f64) -> sinew::static_opt::along::MotionStaticOpt {
    let specs =
        sinew::io::actuators::reserve_specs(&p.model.tree.coordinate_names(), optimal_force, Some(weight)).unwrap();
    let actuators = sinew::io::actuators::validate(&specs, &p.model.tree, &[], &p.path).unwrap();
    sinew::static_opt::along::static_opt_along_until(
        &p.model,
        &actuators,
        &p.loads,
        p.reference.motion().unwrap(),
        &MotionStaticOptSettings::default(),
        &|| false,
    )
    .unwrap()
}

#[test]
fn reserves_fill_in_what_weak_muscles_cannot_and_the_solution_is_optimal() {
    // Arm26 with every muscle at 3 % of its strength cannot hold the forearm: without
    // reserves frames fail; with them every frame balances Σ R F + τ_r = τ.
    let mut p = arm26_on_ik();
    for mu in p.model.muscles.iter_mut() {
        mu.hill.f_max *= 0.03;
    }
    let m = p.reference.motion().unwrap();
    let n = p.model.dof();
    let bare = static_opt_along(&p.model, m, &MotionStaticOptSettings::default());
    let peak_a = bare.activation.iter().flatten().fold(0.0_f64, |a, b| a.max(*b));
    assert!(
        !bare.failures.is_empty(),
        "weak muscles should not meet the torque alone: peak a {peak_a}, residual {}",
        bare.max_torque_residual()
    );
    let so = with_reserves(&p, 1.0, 1.0);
    assert!(so.failures.is_empty(), "{:?}", so.failures);
    assert!(so.max_torque_residual() < 1e-6, "{}", so.max_torque_residual());
    let peak = so.actuator_torque.iter().fold(0.0_f64, |a, r| a.max(r.iter().fold(0.0_f64, |b, t| b.max(t.abs()))));
    assert!(peak > 0.1, "the reserves should carry torque, peak {peak} N·m");

    // KKT: a reserve's multiplier is λ_j = 2 w_r x_j / F_opt = 2 τ_r,j / F_opt² (w_r = 1,
    // F_opt = 1), and a muscle strictly inside its bounds has 2 a_i = Σ_j λ_j R_ij S_i.
    let p = arm26_on_ik();
    let m = p.reference.motion().unwrap();
    let so = with_reserves(&p, 1.0, 1.0);
    assert!(so.failures.is_empty(), "{:?}", so.failures);
    let mut checked = 0;
    for k in (0..so.time.len()).step_by(10) {
        let mut r = sinew::control::ReferenceSample {
            q: vec![0.0; n],
            qd: vec![0.0; n],
            qdd: vec![0.0; n],
            qddd: vec![0.0; n],
        };
        m.sample_into(so.time[k] - so.time[0], &mut r);
        let arms = p.model.moment_arms(&r.q);
        for (i, mu) in p.model.muscles.iter().enumerate() {
            let a = so.activation[k][i];
            if a < mu.hill.minimum_activation() + 1e-4 || a > 1.0 - 1e-4 {
                continue;
            }
            let strength = so.force[k][i] / a;
            let rhs: f64 = (0..n).map(|j| so.actuator_torque[k][j] * arms[(i, j)] * strength).sum();
            assert!((a - rhs).abs() < 1e-6 * (1.0 + a), "frame {k} {}: a = {a}, KKT gives {rhs}", mu.name);
            checked += 1;
        }
    }
    assert!(checked > 20, "only {checked} interior activations checked");
    // A dearer reserve carries less.
    let heavy = with_reserves(&p, 1.0, 100.0);
    let sum = |s: &sinew::static_opt::along::MotionStaticOpt| {
        s.actuator_torque.iter().map(|r| r.iter().map(|t| t * t).sum::<f64>()).sum::<f64>()
    };
    assert!(sum(&heavy) < 0.5 * sum(&so), "{} vs {}", sum(&heavy), sum(&so));
}

#[test]
fn static_opt_cli_writes_reserve_columns_and_rejects_bad_reserves() {
    let out = tmp_dir("reserves");
    let arm = problem_path("arm26.json");
    let o = sinew(&[
        "static-opt",
        arm.to_str().unwrap(),
        "--motion",
        ik_motion().to_str().unwrap(),
        "--reserves",
        "1",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for file in ["static_optimization_activation.sto", "static_optimization_force.sto"] {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        let t = parse_table(&text, &out.join(file)).unwrap();
        for c in ["r_shoulder_elev_reserve", "r_elbow_flex_reserve"] {
            assert!(t.labels.iter().any(|l| l == c), "{file} lacks {c}: {:?}", t.labels);
        }
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["peak_reserve_torque"].as_array().map(|a| a.len()), Some(2), "{summary}");
    let o = sinew(&[
        "static-opt",
        arm.to_str().unwrap(),
        "--motion",
        ik_motion().to_str().unwrap(),
        "--reserves=-1",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--reserves") && e.contains("≥ 0"), "{e}");
}

#[test]
fn a_resampled_motion_is_splined_at_its_files_rate_as_through_every_filtered_row() {
    // The RRA kinematics, low-passed at 6 Hz, are resampled at their smallest step (19 µs) as
    // OpenSim does: 50 times the file's rows. The spline through every row at the file's own
    // step is the spline through all of them in value to round-off; in acceleration they
    // differ by the filter's round-off at 52 kHz, which the spline through every row turns
    // into noise (and its jerk into more: the closed loop took 2.4 times the evaluations).
    let g = data("gait10dof18musc/subject_adjusted_Kinematics_q.sto");
    let osim = data("gait10dof18musc/subject01.osim");
    let p = ProblemSource::read(&osim).unwrap().with_motion(&g, Some(6.0)).validate().unwrap();
    let m = p.reference.motion().unwrap();
    let t = read_table(&g).unwrap();
    let columns: Vec<Vec<f64>> = m
        .coordinates
        .iter()
        .map(|c| {
            let k = t.labels.iter().position(|l| l == c).unwrap();
            let rotational = p.model.tree.motion_types()[m.coordinates.iter().position(|x| x == c).unwrap()]
                == MotionType::Rotational;
            t.columns[k].iter().map(|v| if rotational { v.to_radians() } else { *v }).collect()
        })
        .collect();
    let f = Lowpass::new(6.0).filter_table(&t.time, &columns);
    assert!(f.time.len() > 50 * t.time.len(), "resampled at the smallest step: {} rows", f.time.len());
    let n = p.model.dof();
    let mut s =
        sinew::control::ReferenceSample { q: vec![0.0; n], qd: vec![0.0; n], qdd: vec![0.0; n], qddd: vec![0.0; n] };
    let (mut dq, mut dqdd) = (0.0_f64, 0.0_f64);
    for (j, c) in f.columns.iter().enumerate() {
        let full = QuinticSpline::through(f.time.clone(), c);
        for k in 0..400 {
            let time = 0.5 + 1.5 * k as f64 / 400.0;
            m.sample_at(time, &mut s);
            let e = full.eval(time);
            dq = dq.max((s.q[j] - e[0]).abs());
            dqdd = dqdd.max((s.qdd[j] - e[2]).abs() / (1.0 + e[2].abs()));
        }
    }
    assert!(dq < 1e-12 && dqdd < 1e-4, "value {dq} rad, acceleration {dqdd} (relative)");
}
